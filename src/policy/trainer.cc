#include "appl/policy/trainer.h"

#include <chrono>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>
#include <thread>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/core/strings.h"
#include "appl/policy/network.h"
#include "appl/policy/normalizer.h"
#include "appl/policy/optimizer.h"
#include "appl/policy/package.h"
#include "appl/policy/prior_data.h"
#include "appl/prior/describe.h"
#include "appl/prior/support.h"
#include "appl/policy/scheduler.h"
#include "appl/policy/serialize.h"

namespace appl::policy {
namespace fs = std::filesystem;

int ConfigureTorch(int threads) {
  const int n = threads > 0 ? threads : std::max(1u, std::thread::hardware_concurrency());
  at::set_num_threads(n);
  at::globalContext().setDeterministicAlgorithms(true, /*warn_only=*/false);
  return at::get_num_threads();
}

namespace {

// Learning rate at update `step` (0-based): constant, or cosine decay to 0 after a linear
// warm-up (the schedule of the seed's Table 8).
double LearningRate(const Recipe& r, int step) {
  if (r.lr_schedule == LrSchedule::kConstant) return r.lr;
  if (step < r.warmup_updates) return r.lr * step / std::max(1, r.warmup_updates);
  const double progress = static_cast<double>(step - r.warmup_updates) /
                          std::max(1, r.updates - r.warmup_updates);
  return r.lr * 0.5 * (1.0 + std::cos(M_PI * progress));
}

// EMA decay for update `step` (0-based): fixed, or the reference's power schedule
// 1 - (1 + k/inv_gamma)^-power clamped to [0, max], with k = step - 1 (0 for the first two).
double EmaDecay(const Recipe& r, int step) {
  if (r.ema == EmaSchedule::kFixed) return r.ema_decay;
  const int k = std::max(0, step - 1);
  if (k <= 0) return 0.0;
  const double v = 1.0 - std::pow(1.0 + k / r.ema_inv_gamma, -r.ema_power);
  return std::clamp(v, 0.0, r.ema_max_decay);
}

nlohmann::json RunDescription(const TrainingSet& data, const prior::Program& program, const Recipe& recipe) {
  nlohmann::json run = {{"task", data.task},         {"data_sha256", data.data_sha256},
                        {"obs_dim", data.obs_dim},   {"action_dim", data.action_dim},
                        {"recipe", recipe.ToJson()}, {"network_kind", "prior"},
                        {"prior", {{"id", program.id()}, {"sha256", program.Sha256()}}}};
  // What each episode's call arguments were bound to (only programs with arguments read
  // the episodes' roles, so only their runs depend on them).
  if (!program.args().empty()) {
    nlohmann::json bound = nlohmann::json::array();
    for (const Episode& e : data.episodes) bound.push_back(program.Bind(program.TrainingArgs(e.roles)).values());
    run["training_args"] = bound;
  }
  return run;
}

torch::Tensor RngTensor(const Rng& rng) {
  const auto s = rng.State();
  auto t = torch::empty({6}, torch::kInt64);
  std::memcpy(t.data_ptr<int64_t>(), s.data(), sizeof(uint64_t) * 6);
  return t;
}

void RestoreRng(Rng& rng, const torch::Tensor& t) {
  APPL_CHECK(t.numel() == 6 && t.scalar_type() == torch::kInt64, "checkpoint: RNG state has ",
             t.numel(), " values; expected 6");
  std::array<uint64_t, 6> s;
  std::memcpy(s.data(), t.data_ptr<int64_t>(), sizeof(uint64_t) * 6);
  rng.SetState(s);
}

// Everything needed to continue a run bit-exactly.
struct Checkpoint {
  static void Save(const fs::path& path, PriorNetworkImpl& net, const torch::Tensor& ema,
                   const FlatAdamW& opt, const Rng& loader, const Rng& noise, int update) {
    torch::serialize::OutputArchive archive;
    torch::serialize::OutputArchive model;
    net.save(model);
    archive.write("model", model);
    archive.write("ema", ema);
    torch::serialize::OutputArchive optim;
    opt.Save(optim);
    archive.write("optimizer", optim);
    archive.write("loader_rng", RngTensor(loader));
    archive.write("noise_rng", RngTensor(noise));
    archive.write("update", torch::tensor(static_cast<int64_t>(update)));
    AtomicOutput out(path);
    archive.save_to(out.temp_path().string());
    out.Commit();
  }

  static int Load(const fs::path& path, PriorNetworkImpl& net, torch::Tensor& ema, FlatAdamW& opt,
                  Rng& loader, Rng& noise) {
    torch::serialize::InputArchive archive;
    try {
      archive.load_from(path.string());
    } catch (const c10::Error& e) {
      throw Error("checkpoint '" + path.string() + "' is corrupt or not a checkpoint: " +
                  e.what_without_backtrace());
    }
    try {
      torch::serialize::InputArchive model;
      archive.read("model", model);
      LoadChecked(net, model, "checkpoint '" + path.string() + "'");
      torch::NoGradGuard no_grad;
      torch::Tensor e;
      archive.read("ema", e);
      APPL_CHECK(e.sizes() == ema.sizes(), "checkpoint '", path.string(), "': the EMA holds ",
                 e.numel(), " values; this network has ", ema.numel(), " parameters");
      ema.copy_(e);
      torch::serialize::InputArchive optim;
      archive.read("optimizer", optim);
      opt.Load(optim, "checkpoint '" + path.string() + "'");
      torch::Tensor l, n, u;
      archive.read("loader_rng", l);
      archive.read("noise_rng", n);
      archive.read("update", u);
      RestoreRng(loader, l);
      RestoreRng(noise, n);
      return static_cast<int>(u.item<int64_t>());
    } catch (const c10::Error& e) {
      throw Error("checkpoint '" + path.string() + "' does not match this network and recipe: " +
                  e.what_without_backtrace());
    }
  }
};

std::string FirstDifference(const nlohmann::json& a, const nlohmann::json& b, const std::string& path = "") {
  if (a.is_object() && b.is_object()) {
    for (const auto& [k, v] : a.items()) {
      if (!b.contains(k)) return path + k + " (missing)";
      const std::string d = FirstDifference(v, b.at(k), path + k + ".");
      if (!d.empty()) return d;
    }
    return "";
  }
  if (a != b) return path.substr(0, path.size() - 1) + ": " + a.dump() + " vs " + b.dump();
  return "";
}

}  // namespace

prior::Program StateHistoryPrior(const TrainingSet& data, int n_obs_steps) {
  return prior::Program::Compile(prior::StateHistoryProgram(data.schema.name(), n_obs_steps), data.schema,
                                 data.action_schema);
}

void CheckBudget(const prior::Program& program, const TrainingSet& data, const Recipe& recipe) {
  const int64_t n = NetworkParameterCount(program, data.action_dim, recipe.network);
  const int64_t b0 = NetworkParameterCount(StateHistoryPrior(data, recipe.n_obs_steps), data.action_dim, recipe.network);
  if (n > 3 * b0) {
    throw prior::ProgramError({prior::Diagnostic{
        program.id(), "/encoders", std::to_string(n), "budget-exceeded",
        "the network has " + std::to_string(n) + " parameters; the budget is 3 x B0 = " + std::to_string(3 * b0) +
            " for this task and recipe (the U-Net's condition width is " + std::to_string(program.cond_dim()) + ")"}});
  }
}

TrainSummary Train(const TrainingSet& data, const Recipe& recipe, const TrainOptions& options) {
  return Train(data, StateHistoryPrior(data, recipe.n_obs_steps), recipe, options);
}

TrainSummary Train(const TrainingSet& data, const prior::Program& program_in, const Recipe& recipe,
                   const TrainOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  recipe.Validate();
  APPL_CHECK(!data.episodes.empty() && data.total_steps() > 0,
             "training set is empty: no demonstration steps to learn from");
  APPL_CHECK(data.obs_dim == data.schema.dim(), "training set: observation dimension ",
             data.obs_dim, " differs from its schema's ", data.schema.dim());
  APPL_CHECK(data.action_dim > 0, "training set: action dimension is ", data.action_dim);
  const fs::path dir = options.out_dir;
  APPL_CHECK(!dir.empty(), "--out: an output directory is required");
  const fs::path ckpt_path = dir / "checkpoints" / "latest.pt";
  // The program as trained: gains fitted on this data.
  const std::vector<prior::Trajectory> trajectories = ToTrajectories(data, program_in);
  prior::Program program = program_in;
  if (program.needs_fit()) program.FitGains(trajectories);
  CheckBudget(program, data, recipe);
  const nlohmann::json run = RunDescription(data, program, recipe);

  // What is already in the directory decides between a fresh start and a resume.
  std::error_code ec;
  if (fs::exists(dir / "manifest.json", ec)) {
    APPL_CHECK(options.force, "'", dir.string(),
               "' already holds a trained policy; use --force to train it again");
    // Only the frozen flag matters here, so the manifest is not validated: --force also
    // replaces a policy of an older format version, which ReadManifest refuses.
    bool frozen = false;
    try {
      frozen = nlohmann::json::parse(ReadFile(dir / "manifest.json")).value("frozen", false);
    } catch (const std::exception&) {
      // unreadable: not a frozen package this build could have written
    }
    APPL_CHECK(!frozen, "'", dir.string(), "' holds a frozen policy package; it cannot be retrained");
    fs::remove(dir / "manifest.json", ec);
    for (const auto& f : PackageFiles()) fs::remove(dir / f, ec);
    for (const char* f : {"train_log.csv", "run.json"}) fs::remove(dir / f, ec);
    fs::remove_all(dir / "checkpoints", ec);
  }
  bool resume = false;
  if (fs::exists(ckpt_path, ec)) {
    nlohmann::json old;
    try {
      old = nlohmann::json::parse(ReadFile(dir / "run.json"));
    } catch (const std::exception& e) {
      throw Error("'" + dir.string() + "' holds a checkpoint but no readable run.json: " + e.what());
    }
    const std::string diff = FirstDifference(run, old);
    APPL_CHECK(diff.empty(), "'", dir.string(), "' holds a checkpoint of a different run (",
               diff, "); choose another --out or use --force");
    resume = true;
  } else {
    fs::create_directories(dir / "checkpoints", ec);
    APPL_CHECK(!ec, "cannot create '", (dir / "checkpoints").string(), "': ", ec.message());
    WriteFileAtomic(dir / "run.json", run.dump(2) + "\n");
  }

  const int threads = ConfigureTorch(options.threads);
  LogInfo("training '", dir.string(), "' on ", data.episodes.size(), " demonstrations of ", data.task,
          " (", data.total_steps(), " steps), prior ", program.id(), ", recipe ", recipe.name, ", ", recipe.updates,
          " updates, ", threads, " thread(s)");
  const int h = recipe.horizon, a = data.action_dim;
  const PriorSampler windows(data, trajectories, program, recipe.n_obs_steps, h, recipe.n_action_steps);
  const int d = windows.input_dim(), heads = windows.aux_heads();

  const PriorNormalizers norms = PriorNormalizers::Fit(windows, program, recipe);

  torch::manual_seed(recipe.train_seed);
  PriorNetwork net(program, a, recipe.network);
  FlatAdamW optimizer(net->parameters(), {recipe.beta1, recipe.beta2, recipe.adam_eps, recipe.weight_decay});
  torch::Tensor ema = optimizer.params().clone();
  Rng loader(recipe.loader_seed), noise(recipe.diffusion_seed);
  const NoiseSchedule schedule(recipe.train_diffusion_steps, recipe.beta_schedule);

  int start = 0;
  if (resume) {
    start = Checkpoint::Load(ckpt_path, *net, ema, optimizer, loader, noise);
    APPL_CHECK(start >= 0 && start <= recipe.updates, "checkpoint '", ckpt_path.string(),
               "' is at update ", start, ", beyond recipe.updates = ", recipe.updates);
    LogInfo("resuming '", dir.string(), "' from update ", start);
  }

  // The log keeps the rows up to the resumed update (a killed run may have logged more).
  {
    std::string kept = "update,loss,lr,updates_per_s\n";
    if (start > 0 && fs::exists(dir / "train_log.csv", ec)) {
      std::istringstream rows(ReadFile(dir / "train_log.csv"));
      std::string row;
      std::getline(rows, row);  // header
      while (std::getline(rows, row)) {
        if (!row.empty() && std::stoll(row.substr(0, row.find(','))) <= start) kept += row + "\n";
      }
    }
    WriteFileAtomic(dir / "train_log.csv", kept);
  }
  std::ofstream log(dir / "train_log.csv", std::ios::app);
  std::optional<ProgressBar> bar;
  if (options.progress) {
    bar.emplace("train " + data.task, recipe.updates);
    bar->Tick(start);
  }

  net->train();
  PriorBatcher batcher(windows, norms, program, recipe.batch_size);
  std::vector<double> shift;
  double loss_sum = 0, last_mean = 0;
  int loss_count = 0, last_ckpt = start;
  auto interval_start = std::chrono::steady_clock::now();
  int step = start;
  for (; step < recipe.updates; ++step) {
    if (options.stop_after >= 0 && step - start >= options.stop_after) break;
    // Batch: windows drawn uniformly with replacement, each with its own augmentation.
    for (int b = 0; b < recipe.batch_size; ++b) {
      const size_t w = loader.UniformInt(windows.size());
      const bool shifted = windows.DrawShift(loader, shift);
      batcher.Set(b, w, shifted ? shift.data() : nullptr);
    }
    const PriorBatch batch = batcher.Finish();
    auto t = torch::empty({recipe.batch_size}, torch::kInt64);
    for (int b = 0; b < recipe.batch_size; ++b)
      t.data_ptr<int64_t>()[b] = static_cast<int64_t>(noise.UniformInt(recipe.train_diffusion_steps));
    auto eps = NormalTensor({recipe.batch_size, h, a}, noise);

    optimizer.ZeroGrad();
    auto noisy = schedule.AddNoise(batch.trajectory, eps, t);
    const Encoded enc = net->Encode(batch.phi);
    auto pred = net->unet()->forward(noisy, t, enc.cond);
    auto loss = (pred - eps).pow(2).mean();
    if (heads > 0) loss = loss + net->AuxiliaryLoss(enc, batch.aux, batch.aux_mask);
    const double loss_value = loss.item<double>();
    if (!std::isfinite(loss_value)) {
      throw Error(internal::Concat("update ", step, ": the loss is ", loss_value,
                                   "; training stopped. The last good checkpoint (update ",
                                   last_ckpt, ") is kept in ", ckpt_path.string(),
                                   " — lower recipe.lr or check the data"));
    }
    loss.backward();
    if (recipe.grad_clip > 0) optimizer.ClipGradNorm(recipe.grad_clip);
    optimizer.Step(LearningRate(recipe, step), &ema, EmaDecay(recipe, step));
    loss_sum += loss_value;
    ++loss_count;
    const int done = step + 1;
    if (done % recipe.log_every == 0 || done == recipe.updates) {
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - interval_start).count();
      last_mean = loss_sum / loss_count;
      log << done << "," << last_mean << "," << LearningRate(recipe, step) << ","
          << (secs > 0 ? loss_count / secs : 0.0) << "\n";
      log.flush();
      if (bar) bar->SetStatus("loss " + FormatFixed(last_mean, 4));
      loss_sum = 0;
      loss_count = 0;
      interval_start = std::chrono::steady_clock::now();
    }
    if (done % recipe.checkpoint_every == 0 || done == recipe.updates) {
      Checkpoint::Save(ckpt_path, *net, ema, optimizer, loader, noise, done);
      last_ckpt = done;
    }
    if (bar) bar->Tick();
  }
  TrainSummary summary;
  summary.updates = step;
  summary.resumed_from = start;
  summary.final_loss = last_mean;
  if (step < recipe.updates) {  // stopped as if killed: only the periodic checkpoints remain
    summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return summary;
  }
  if (bar) bar->Finish();

  // Export: the final EMA weights in a fresh network, then the normalizers, then the
  // manifest (written last: its presence marks a complete package).
  {
    torch::NoGradGuard no_grad;
    optimizer.params().copy_(ema);
    optimizer.MarkParamsChanged();
  }
  {
    torch::serialize::OutputArchive archive;
    net->save(archive);
    AtomicOutput out(dir / "weights.pt");
    archive.save_to(out.temp_path().string());
    out.Commit();
  }
  WriteFileAtomic(dir / "normalizer.json", norms.ToJson(program).dump(2) + "\n");
  WriteFileAtomic(dir / "prior.json", program.json().dump(2) + "\n");
  // The interface: support, description and call arguments.
  const prior::Support support = prior::Support::Fit(program, trajectories);
  WriteFileAtomic(dir / "SUPPORT.json", support.ToJson().dump(2) + "\n");
  const auto invariances = prior::MeasureInvariances(program, trajectories);
  const std::string provenance = "Trained on " + std::to_string(data.episodes.size()) + " demonstrations (" +
                                 std::to_string(data.total_steps()) + " steps) of " + data.source + ".";
  WriteFileAtomic(dir / "PRIOR.md", prior::DescribeMarkdown(program, support, invariances, provenance));
  WriteFileAtomic(dir / "args.schema.json", program.ArgsSchema().dump(2) + "\n");
  Manifest m;
  m.task = data.task;
  m.schema = data.schema;
  m.action_schema = data.action_schema;
  m.obs_dim = data.obs_dim;
  m.action_dim = a;
  m.unet_parameters = net->unet()->ParameterCount();
  m.parameters = m.unet_parameters + net->PriorParameterCount();
  m.macs_per_sample = net->unet()->MacsPerSample(h);
  m.prior_id = program.id();
  m.prior_sha256 = program.Sha256();
  m.input_dim = d;
  m.cond_dim = net->cond_dim();
  m.recipe = recipe;
  m.data_source = data.source;
  m.data_sha256 = data.data_sha256;
  m.demo_indices = data.demo_indices;
  m.data_steps = data.total_steps();
  m.updates = step;
  m.final_loss = last_mean;
  m.train_threads = threads;
  for (const auto& f : PackageFiles()) m.files[f] = Sha256Hex(ReadFile(dir / f));
  m.created_by = options.created_by;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  m.train_seconds = summary.seconds;
  WriteFileAtomic(dir / "manifest.json", m.ToJson().dump(2) + "\n");
  summary.complete = true;
  return summary;
}

}  // namespace appl::policy
