// The development-set Evaluator: train on D_N through the program, roll out on "dev".
#include "appl/agent/training_evaluator.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "appl/agent/options.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/file_lock.h"
#include "appl/core/hash.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/policy/dataset.h"
#include "appl/policy/package.h"
#include "appl/policy/policy.h"
#include "appl/policy/rollout.h"
#include "appl/policy/trainer.h"
#include "appl/prior/program.h"
#include "appl/tasks/registry.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The only split this evaluator ever reads.
constexpr const char* kDevSplit = "dev";

double MedianLatencyMs(const policy::Policy& policy, const policy::TrainingSet& data, int calls) {
  // A call at the start of a demonstration: a timeline of its first observation.
  const policy::Episode& ep = data.episodes.at(0);
  const std::vector<double> row(ep.obs.begin(), ep.obs.begin() + data.obs_dim);
  const std::vector<prior::Timeline> timelines = {prior::Timeline{row.data(), 1, data.obs_dim, nullptr}};
  Rng rng(DeriveSeed("latency"));
  const std::vector<Rng*> rngs = {&rng};
  policy.PredictChunk(timelines, rngs);  // warm-up (allocations, lazy initialization)
  std::vector<double> ms;
  for (int i = 0; i < calls; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    policy.PredictChunk(timelines, rngs);
    const auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  const size_t k = ms.size();
  return k % 2 ? ms[k / 2] : 0.5 * (ms[k / 2 - 1] + ms[k / 2]);
}

}  // namespace

std::string TrainingCacheKey(const std::string& task, const std::string& program_sha256,
                             const json& program, const std::string& data_sha256, int n,
                             const policy::Recipe& recipe, uint64_t rollout_seed,
                             int dev_layouts_per_cell) {
  const json key = {{"task", task},
                    {"program_sha256", program_sha256},
                    {"program_json_sha256", Sha256Hex(program.dump())},
                    {"data_sha256", data_sha256},
                    {"n", n},
                    {"recipe", recipe.ToJson()},
                    {"rollout_seed", rollout_seed},
                    {"split", kDevSplit},
                    {"dev_layouts_per_cell", dev_layouts_per_cell},
                    {"engine", policy::kEngineVersion}};
  return Sha256Hex(key.dump());
}

json DevResultToJson(const DevResult& r) {
  json cells = json::object();
  for (const auto& [name, o] : r.cells) cells[name] = {{"successes", o.successes}, {"episodes", o.episodes}};
  return {{"cells", cells}, {"latency_ms", r.latency_ms}, {"parameters", r.parameters}};
}

DevResult DevResultFromJson(const json& j) {
  DevResult r;
  for (const auto& [name, o] : j.at("cells").items())
    r.cells[name] = {o.at("successes").get<int>(), o.at("episodes").get<int>()};
  r.latency_ms = j.at("latency_ms").get<double>();
  r.parameters = j.at("parameters").get<int64_t>();
  return r;
}

StoredDevResult ReadStoredDevResult(const fs::path& entry) {
  const fs::path path = entry / "result.json";
  std::error_code ec;
  APPL_CHECK(fs::is_regular_file(path, ec), "training evaluator: '", path.string(), "' does not exist");
  json j;
  try {
    j = json::parse(ReadFile(path));
  } catch (const json::exception& e) {
    throw Error("training evaluator: '" + path.string() + "' is not JSON (" + e.what() + ")");
  }
  StoredDevResult s;
  try {
    s.key = j.at("key").get<std::string>();
    s.model = j.value("model", "");
    s.result = DevResultFromJson(j.at("result"));
  } catch (const json::exception& e) {
    throw Error("training evaluator: '" + path.string() + "': " + e.what());
  }
  if (j.contains("machine")) s.machine = MachineInfo::FromJson(j.at("machine"));
  return s;
}

void TrainingEvaluatorOptions::Validate() const {
  const char* owner = "training evaluator";
  std::error_code ec;
  RequireOption(!cache_dir.empty(), owner, "cache_dir", "''", "is required");
  RequireOption(fs::is_regular_file(demos, ec), owner, "demos", "'" + demos.string() + "'", "is not a file");
  RequireOption(threads >= 0, owner, "threads", std::to_string(threads), "expected >= 0 (0 = all hardware threads)");
  RequireOption(dev_layouts_per_cell >= 0, owner, "dev_layouts_per_cell", std::to_string(dev_layouts_per_cell),
                "expected >= 0 (0 = every dev state)");
  RequireOption(latency_calls >= 1, owner, "latency_calls", std::to_string(latency_calls), "expected >= 1");
  recipe.Validate();
}

TrainingEvaluator::TrainingEvaluator(TrainingEvaluatorOptions options) : options_(std::move(options)) {
  options_.Validate();
}

namespace {
struct Prepared {
  policy::TrainingSet data;
  std::string key;
  fs::path dir;
};

Prepared Prepare(const TrainingEvaluatorOptions& o, const ModelRequest& m) {
  APPL_CHECK(m.n >= 1, "training evaluator: ", m.id, ": n = ", m.n, " must be >= 1");
  APPL_CHECK(!m.program_sha256.empty(), "training evaluator: ", m.id, ": the program hash is empty");
  tasks::FindSingleSkillTask(m.task);  // throws for an unknown task
  Prepared p;
  p.data = policy::LoadTrainingSet(o.demos, m.n);
  APPL_CHECK(p.data.task == m.task, "training evaluator: ", m.id, ": the request is for task '", m.task,
             "' but '", o.demos.string(), "' holds demonstrations of '", p.data.task, "'");
  p.key = TrainingCacheKey(m.task, m.program_sha256, m.program, p.data.data_sha256, m.n, o.recipe,
                           o.rollout_seed, o.dev_layouts_per_cell);
  p.dir = o.cache_dir / p.key;
  return p;
}
}  // namespace

fs::path TrainingEvaluator::CacheEntry(const ModelRequest& model) const { return Prepare(options_, model).dir; }

DevResult TrainingEvaluator::EvaluateDev(const ModelRequest& m) {
  Prepared p = Prepare(options_, m);
  const fs::path result_path = p.dir / "result.json";
  std::error_code ec;
  const auto stored_result = [&]() {
    const StoredDevResult stored = ReadStoredDevResult(p.dir);
    APPL_CHECK(stored.key == p.key, "training evaluator: '", result_path.string(), "' belongs to another key");
    return stored.result;
  };
  if (fs::exists(result_path, ec)) return stored_result();
  // Another process sharing the cache may be training this entry: wait for it, then use
  // what it stored.
  const FileLock lock(options_.cache_dir / (p.key + ".lock"));
  if (fs::exists(result_path, ec)) return stored_result();

  const json request = {{"key", p.key},
                        {"model", m.id},
                        {"task", m.task},
                        {"n", m.n},
                        {"program_sha256", m.program_sha256},
                        {"program", m.program},
                        {"demos", options_.demos.string()},
                        {"data_sha256", p.data.data_sha256},
                        {"recipe", options_.recipe.ToJson()},
                        {"rollout_seed", options_.rollout_seed},
                        {"split", kDevSplit},
                        {"dev_layouts_per_cell", options_.dev_layouts_per_cell}};
  WriteFileAtomic(p.dir / "request.json", request.dump(2) + "\n");

  // Training (skipped when the package is complete; resumed from its checkpoint otherwise).
  const fs::path package = p.dir / "package";
  if (!fs::exists(package / "manifest.json", ec)) {
    const prior::Program program =
        prior::Program::Compile(m.program, p.data.schema, p.data.action_schema, m.id);
    policy::TrainOptions to;
    to.out_dir = package;
    to.threads = options_.threads;
    to.progress = options_.progress;
    to.created_by = "agent::TrainingEvaluator (" + m.id + ")";
    const policy::TrainSummary s = policy::Train(p.data, program, options_.recipe, to);
    APPL_CHECK(s.complete, "training evaluator: ", m.id, ": training did not complete");
    ++trainings_;
  }

  // Development rollouts, latency, parameters.
  policy::ConfigureTorch(options_.threads);
  const policy::Policy policy = policy::Policy::Load(package);
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(m.task);
  const std::vector<tasks::Layout> layouts = tasks::FirstPerCell(task.Layouts(kDevSplit), options_.dev_layouts_per_cell);
  policy::RolloutOptions ro;
  ro.seed = options_.rollout_seed;
  std::unique_ptr<ProgressBar> bar;
  if (options_.progress)
    bar = std::make_unique<ProgressBar>(m.id + " dev", static_cast<int64_t>(layouts.size()));
  const std::vector<tasks::LayoutOutcome> outcomes = policy::RolloutLayouts(policy, task, layouts, ro, bar.get());
  DevResult r;
  for (const auto& o : outcomes) {
    CellOutcome& c = r.cells[std::string(tasks::CellName(o.layout.cell))];
    ++c.episodes;
    if (o.success) ++c.successes;
  }
  r.latency_ms = MedianLatencyMs(policy, p.data, options_.latency_calls);
  r.parameters = policy.manifest().parameters;
  ++evaluations_;

  WriteFileAtomic(result_path, json{{"key", p.key},
                                    {"model", m.id},
                                    {"result", DevResultToJson(r)},
                                    {"machine", CurrentMachine().ToJson()}}
                                    .dump(2) +
                                    "\n");
  return r;
}

}  // namespace appl::agent
