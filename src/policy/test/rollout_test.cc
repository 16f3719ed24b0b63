#include "appl/policy/rollout.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "appl/data/demos.h"
#include "appl/policy/trainer.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {
namespace fs = std::filesystem;

// A small policy trained briefly on two pick-place-wall demonstrations.
const fs::path& TinyPolicy() {
  static const fs::path dir = [] {
    const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask("pick-place-wall");
    std::vector<tasks::EpisodeRecord> eps;
    for (int i = 0; i < 2; ++i) {
      tasks::SingleSkillEnv env(task, task.Layouts("demo")[i]);
      auto expert = task.MakeExpert();
      eps.push_back(tasks::RunEpisode(env, *expert, tasks::DemoRecording()));
    }
    const fs::path root = fs::temp_directory_path() / "appl_rollout_test";
    fs::remove_all(root);
    data::WriteDemos(root / "demos.h5", task, eps, "rollout_test");
    Recipe r = Recipe::Preset("quick");
    r.network.down_dims = {16, 32};
    r.network.step_embed_dim = 16;
    r.updates = 20;
    r.batch_size = 16;
    r.checkpoint_every = 20;
    r.log_every = 10;
    r.sampling_steps = 4;
    TrainOptions o;
    o.out_dir = root / "policy";
    o.threads = 1;
    o.progress = false;
    Train(LoadTrainingSet(root / "demos.h5", 2), r, o);
    return o.out_dir;
  }();
  return dir;
}

TEST(RolloutTest, BatchedRolloutsAreDeterministicAndComplete) {
  const Policy policy = Policy::Load(TinyPolicy());
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask("pick-place-wall");
  std::vector<tasks::Layout> layouts;
  for (int i = 0; i < 3; ++i) layouts.push_back(task.Layouts("dev")[i * 7]);
  RolloutOptions opt;
  opt.seed = 4;
  const auto a = RolloutLayouts(policy, task, layouts, opt);
  const auto b = RolloutLayouts(policy, task, layouts, opt);
  ASSERT_EQ(a.size(), 3u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].layout.Id(), layouts[i].Id());
    EXPECT_EQ(a[i].steps, b[i].steps);
    EXPECT_EQ(a[i].final_metrics, b[i].final_metrics);
    EXPECT_TRUE(a[i].success || a[i].steps == task.info().max_steps);
    EXPECT_EQ(a[i].warnings, 0);
  }
  // another noise seed gives other trajectories
  opt.seed = 5;
  const auto c = RolloutLayouts(policy, task, layouts, opt);
  EXPECT_NE(a[0].final_metrics, c[0].final_metrics);
}

TEST(RolloutTest, PolicyOfAnotherTaskIsRejected) {
  const Policy policy = Policy::Load(TinyPolicy());
  APPL_EXPECT_THROWS_MESSAGE(CheckCompatible(policy, tasks::FindSingleSkillTask("drawer-open")), Error,
                             "policy was trained on task 'pick-place-wall'");
}

TEST(RolloutTest, DamagedPackagesAreClearErrors) {
  const fs::path copy = fs::temp_directory_path() / "appl_rollout_test_damaged";
  fs::remove_all(copy);
  fs::copy(TinyPolicy(), copy, fs::copy_options::recursive);
  {
    std::FILE* f = std::fopen((copy / "weights.pt").c_str(), "ab");
    std::fputs("x", f);
    std::fclose(f);
  }
  APPL_EXPECT_THROWS_MESSAGE(Policy::Load(copy), Error, "weights.pt' does not match its SHA-256 in manifest.json");
  fs::remove(copy / "manifest.json");
  APPL_EXPECT_THROWS_MESSAGE(Policy::Load(copy), Error, "is not a complete policy package");
}

}  // namespace
}  // namespace appl::policy
