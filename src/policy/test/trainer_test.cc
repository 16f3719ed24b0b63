#include "appl/policy/trainer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "appl/core/atomic_file.h"
#include "appl/core/hash.h"
#include "appl/core/rng.h"
#include "appl/policy/fit.h"
#include "appl/policy/package.h"
#include "appl/policy/policy.h"
#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {
namespace fs = std::filesystem;

// Smooth synthetic demonstrations: the action is a fixed function of the observation.
TrainingSet Synthetic(int episodes, int length) {
  TrainingSet set;
  set.task = "synthetic";
  set.schema = ObservationSchema("synthetic", {{"p", 3, FieldKind::kPoint, "world", "m", "a point"}});
  set.action_schema = ObservationSchema("synthetic-action", {{"u", 2, FieldKind::kScalar, "", "1", "an action"}});
  set.obs_dim = 3;
  set.action_dim = 2;
  Rng rng(5);
  for (int e = 0; e < episodes; ++e) {
    Episode ep;
    ep.length = length;
    const double phase = rng.Uniform(0, 6.28);
    for (int t = 0; t < length; ++t) {
      const double s = 0.1 * t + phase;
      ep.obs.insert(ep.obs.end(), {float(std::sin(s)), float(std::cos(s)), float(0.01 * t)});
      ep.actions.insert(ep.actions.end(), {float(std::cos(s)), float(-std::sin(s))});
    }
    set.episodes.push_back(ep);
    set.demo_indices.push_back(e);
  }
  set.source = "synthetic";
  HashTrainingSet(set);
  return set;
}

// An 8-16 U-Net runs on LibTorch's convolutions; a 16-32 one (widths multiples of 16) on
// oneDNN's blocked layout where this machine has its kernels.
Recipe Tiny(std::vector<int> down_dims = {8, 16}) {
  Recipe r = Recipe::Preset("quick");
  r.network.down_dims = std::move(down_dims);
  r.network.step_embed_dim = 8;
  r.horizon = 8;
  r.batch_size = 8;
  r.updates = 20;
  r.checkpoint_every = 5;
  r.log_every = 5;
  r.sampling_steps = 4;
  return r;
}

fs::path Dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("appl_trainer_test_" + name);
  fs::remove_all(d);
  return d;
}

TrainOptions Options(const fs::path& dir) {
  TrainOptions o;
  o.out_dir = dir;
  o.threads = 1;
  o.progress = false;
  return o;
}

// "update,loss" of every log row (the timing column differs between runs).
std::vector<std::string> LossColumns(const fs::path& log) {
  std::vector<std::string> rows;
  std::ifstream f(log);
  for (std::string line; std::getline(f, line);) {
    const auto second = line.find(',', line.find(',') + 1);
    rows.push_back(line.substr(0, second));
  }
  return rows;
}

std::string WeightsHash(const fs::path& dir) { return Sha256Hex(ReadFile(dir / "weights.pt")); }

TEST(TrainerTest, SameSeedsGiveBitwiseIdenticalWeights) {
  const TrainingSet data = Synthetic(3, 40);
  const fs::path a = Dir("same_a"), b = Dir("same_b"), c = Dir("same_c");
  {
    const fs::path d = Dir("same_blocked_a"), e = Dir("same_blocked_b");
    ASSERT_TRUE(Train(data, Tiny({16, 32}), Options(d)).complete);
    ASSERT_TRUE(Train(data, Tiny({16, 32}), Options(e)).complete);
    EXPECT_EQ(WeightsHash(d), WeightsHash(e)) << "the blocked layout";
  }
  ASSERT_TRUE(Train(data, Tiny(), Options(a)).complete);
  ASSERT_TRUE(Train(data, Tiny(), Options(b)).complete);
  EXPECT_EQ(WeightsHash(a), WeightsHash(b));
  Recipe other = Tiny();
  other.diffusion_seed = 201;
  Train(data, other, Options(c));
  EXPECT_NE(WeightsHash(a), WeightsHash(c));
  const Manifest m = ReadManifest(a);
  EXPECT_EQ(m.updates, 20);
  EXPECT_EQ(m.data_sha256, data.data_sha256);
  EXPECT_EQ(m.files.at("weights.pt"), WeightsHash(a));
  EXPECT_EQ(m.prior_id, "synthetic.B0");
  EXPECT_EQ(m.input_dim, 6);
}

TEST(TrainerTest, KilledAndResumedRunEndsBitwiseEqual) {
  const TrainingSet data = Synthetic(3, 40);
  for (const std::vector<int>& dims : {std::vector<int>{8, 16}, std::vector<int>{16, 32}}) {
    SCOPED_TRACE("down dims " + std::to_string(dims[0]) + "-" + std::to_string(dims[1]));
    const fs::path full = Dir("resume_full"), killed = Dir("resume_killed");
    Train(data, Tiny(dims), Options(full));
    TrainOptions kill = Options(killed);
    kill.stop_after = 13;  // killed after update 13; the last checkpoint is at 10
    const TrainSummary first = Train(data, Tiny(dims), kill);
    EXPECT_FALSE(first.complete);
    EXPECT_FALSE(fs::exists(killed / "manifest.json"));
    const TrainSummary second = Train(data, Tiny(dims), Options(killed));
    EXPECT_TRUE(second.complete);
    EXPECT_EQ(second.resumed_from, 10);
    EXPECT_EQ(WeightsHash(killed), WeightsHash(full));
    // the log holds each row once, with the losses of the uninterrupted run
    EXPECT_EQ(LossColumns(killed / "train_log.csv"), LossColumns(full / "train_log.csv"));
    EXPECT_EQ(LossColumns(killed / "train_log.csv").size(), 1u + 20 / 5);
  }
}

TEST(TrainerTest, ExistingRunsAreProtected) {
  const TrainingSet data = Synthetic(2, 30);
  const fs::path dir = Dir("protect");
  Train(data, Tiny(), Options(dir));
  APPL_EXPECT_THROWS_MESSAGE(Train(data, Tiny(), Options(dir)), Error,
                             "already holds a trained policy; use --force");
  // a different unfinished run in the same directory
  const fs::path half = Dir("protect_half");
  TrainOptions kill = Options(half);
  kill.stop_after = 6;
  Train(data, Tiny(), kill);
  Recipe other = Tiny();
  other.lr = 5e-4;
  APPL_EXPECT_THROWS_MESSAGE(Train(data, other, Options(half)), Error,
                             "holds a checkpoint of a different run (recipe.lr: 0.0005 vs 0.0003)");
  // --force replaces a policy of another format version, never a frozen package
  TrainOptions force = Options(dir);
  force.force = true;
  auto manifest = nlohmann::json::parse(ReadFile(dir / "manifest.json"));
  manifest["version"] = 1;
  WriteFileAtomic(dir / "manifest.json", manifest.dump());
  EXPECT_THROW(ReadManifest(dir), Error);
  Train(data, Tiny(), force);
  EXPECT_FALSE(ReadManifest(dir).frozen);
  manifest = nlohmann::json::parse(ReadFile(dir / "manifest.json"));
  manifest["frozen"] = true;
  WriteFileAtomic(dir / "manifest.json", manifest.dump());
  APPL_EXPECT_THROWS_MESSAGE(Train(data, Tiny(), force), Error, "holds a frozen policy package");
}

TEST(TrainerTest, CorruptOrMismatchedCheckpointsAreClearErrors) {
  const TrainingSet data = Synthetic(2, 30);
  const fs::path dir = Dir("corrupt");
  TrainOptions kill = Options(dir);
  kill.stop_after = 6;
  Train(data, Tiny(), kill);
  const fs::path ckpt = dir / "checkpoints" / "latest.pt";
  const std::string good = ReadFile(ckpt);
  WriteFileAtomic(ckpt, "garbage");
  APPL_EXPECT_THROWS_MESSAGE(Train(data, Tiny(), Options(dir)), Error, "is corrupt or not a checkpoint");
  // a checkpoint of another network shape, with a run.json claiming this recipe
  const fs::path wide = Dir("corrupt_wide");
  Recipe w = Tiny();
  w.network.down_dims = {16, 32};
  TrainOptions kw = Options(wide);
  kw.stop_after = 6;
  Train(data, w, kw);
  fs::copy_file(wide / "checkpoints" / "latest.pt", ckpt, fs::copy_options::overwrite_existing);
  APPL_EXPECT_THROWS_MESSAGE(Train(data, Tiny(), Options(dir)), Error,
                             "tensor 'unet.down0_a.block0.conv.bias' has shape [16]; this network "
                             "needs [8]");
}

TEST(TrainerTest, DivergingLossStopsAndKeepsTheCheckpoint) {
  const TrainingSet data = Synthetic(2, 30);
  const fs::path dir = Dir("nan");
  Recipe r = Tiny();
  r.lr = 1e30;
  r.grad_clip = 0;
  try {
    Train(data, r, Options(dir));
    FAIL() << "training with lr 1e30 should diverge";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the loss is"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("last good checkpoint"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "manifest.json"));
}

TEST(TrainerTest, EmptyDataIsRejected) {
  TrainingSet empty = Synthetic(0, 10);
  APPL_EXPECT_THROWS_MESSAGE(Train(empty, Tiny(), Options(Dir("empty"))), Error,
                             "training set is empty");
}

TEST(TrainerTest, LossFallsAndThePolicyPredictsDemonstratedActions) {
  const TrainingSet data = Synthetic(4, 60);
  const fs::path dir = Dir("learn");
  Recipe r = Tiny();
  r.network.down_dims = {16, 32};
  r.network.step_embed_dim = 16;
  r.lr = 1e-3;
  r.updates = 1200;
  r.batch_size = 32;
  r.log_every = 100;
  r.checkpoint_every = 1200;
  Train(data, r, Options(dir));
  std::ifstream log(dir / "train_log.csv");
  std::string line;
  std::getline(log, line);
  std::vector<double> losses;
  while (std::getline(log, line)) losses.push_back(std::stod(line.substr(line.find(',') + 1)));
  ASSERT_GE(losses.size(), 4u);
  EXPECT_LT(losses.back(), 0.5 * losses.front());
  // The trained policy's executed actions are close to the demonstrated ones.
  const Policy policy = Policy::Load(dir);
  const Episode& e = data.episodes[1];
  const int t = 20;
  const std::vector<double> rows(e.obs.begin(), e.obs.begin() + (t + 1) * 3);  // the call so far
  const prior::Timeline tl{rows.data(), t + 1, 3, nullptr};
  Rng rng(3);
  const std::vector<double> chunk = policy.PredictChunk({tl}, {&rng});
  ASSERT_EQ(chunk.size(), static_cast<size_t>(r.n_action_steps * 2));
  for (int k = 0; k < r.n_action_steps; ++k) {
    double act[2];
    policy.Decode(tl, t, t, &chunk[2 * k], act);  // native codec: z is the action
    EXPECT_NEAR(act[0], e.actions[(t + k) * 2], 0.15) << k;
    EXPECT_NEAR(act[1], e.actions[(t + k) * 2 + 1], 0.15) << k;
  }
  // The open-loop fit over the whole set agrees, and it sees actions the policy was not
  // trained on: the same observations with the actions turned by 90 degrees.
  FitOptions fo;
  fo.every = 5;
  const FitReport fit = OpenLoopFit(policy, data, fo);
  ASSERT_EQ(fit.fields.size(), 1u);
  EXPECT_EQ(fit.fields[0].name, "u");
  EXPECT_EQ(fit.chunks, 4 * 12);
  EXPECT_EQ(fit.fields[0].samples, 4 * 12 * r.n_action_steps);
  EXPECT_LT(fit.fields[0].mean, 0.15);
  EXPECT_LE(fit.fields[0].mean, fit.fields[0].p95);
  EXPECT_LE(fit.fields[0].p95, fit.fields[0].max);
  ASSERT_EQ(fit.first_field_by_row.size(), 4u);
  EXPECT_EQ(fit.first_field_by_row[0].front().first, 0);
  EXPECT_EQ(fit.first_field_by_row[0].back().first, 55);
  TrainingSet turned = data;
  for (auto& ep : turned.episodes)
    for (size_t i = 0; i + 1 < ep.actions.size(); i += 2) {
      const float u = ep.actions[i];
      ep.actions[i] = -ep.actions[i + 1];
      ep.actions[i + 1] = u;
    }
  const FitReport off = OpenLoopFit(policy, turned, fo);
  EXPECT_GT(off.fields[0].mean, 1.0);  // |a - R90 a| = sqrt(2) for unit vectors
  turned.schema = ObservationSchema("other", {{"q", 3, FieldKind::kPoint, "world", "m", "a point"}});
  APPL_EXPECT_THROWS_MESSAGE(OpenLoopFit(policy, turned, fo), Error, "observation schema 'other'");
}

}  // namespace
}  // namespace appl::policy
