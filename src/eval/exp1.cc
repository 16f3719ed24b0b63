// The Exp. 1 protocol runner (see exp1.h).
#include "appl/eval/exp1.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

#include "appl/agent/designer.h"
#include "appl/agent/machine.h"
#include "appl/agent/options.h"
#include "appl/agent/training_evaluator.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/file_lock.h"
#include "appl/core/hash.h"
#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/core/strings.h"
#include "appl/data/demos.h"
#include "appl/policy/policy.h"
#include "appl/policy/rollout.h"
#include "appl/policy/trainer.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"

namespace appl::eval {
namespace fs = std::filesystem;
using agent::RequireOption;
using nlohmann::json;

namespace {
constexpr const char* kConfigFormat = "appl-exp1-config";
constexpr const char* kTestFormat = "appl-exp1-test";
constexpr const char* kTestSplit = "test";
constexpr const char* kModelIds[] = {"B0", "B1", "A1", "A2", "A3", "A4"};

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

std::string Duration(double s) {
  const long t = static_cast<long>(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t % 3600) / 60);
  else
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  return buf;
}

// Forwards to the training evaluator and remembers what the session asked for, so the
// runner knows every model's program and cache entry without re-deriving them.
class RecordingEvaluator : public agent::Evaluator {
 public:
  explicit RecordingEvaluator(agent::TrainingEvaluator* inner) : inner_(inner) {}
  agent::DevResult EvaluateDev(const agent::ModelRequest& model) override {
    agent::DevResult r = inner_->EvaluateDev(model);
    requests_[model.id] = model;
    return r;
  }
  const std::map<std::string, agent::ModelRequest>& requests() const { return requests_; }

 private:
  agent::TrainingEvaluator* inner_;
  std::map<std::string, agent::ModelRequest> requests_;
};

// A model's test rollouts and the machine that ran them (nullopt in older files).
struct TestResult {
  Exp1TestRecord record;
  std::optional<agent::MachineInfo> machine;
};

TestResult ReadTestFile(const fs::path& path, const std::string& key) {
  const json j = json::parse(ReadFile(path));
  APPL_CHECK(j.value("key", "") == key, "'", path.string(), "' belongs to another key");
  TestResult t;
  t.record = Exp1TestRecord::FromJson(j, path.string());
  if (j.contains("machine")) t.machine = agent::MachineInfo::FromJson(j.at("machine"));
  return t;
}

// Rolls one trained package out on the test states (cached under out/tests/).
TestResult TestEvaluation(const Exp1Options& o, const std::string& training_key, const fs::path& package,
                          const tasks::SingleSkillTask& task, const std::string& model_id, int* evaluations) {
  const json key_json = {{"training_key", training_key},
                         {"split", kTestSplit},
                         {"seed", o.seed},
                         {"test_layouts_per_cell", o.test_layouts_per_cell}};
  const std::string key = Sha256Hex(key_json.dump());
  const fs::path path = o.out / "tests" / (key + ".json");
  std::error_code ec;
  if (fs::exists(path, ec)) return ReadTestFile(path, key);
  const FileLock lock(o.out / "tests" / (key + ".lock"));
  if (fs::exists(path, ec)) return ReadTestFile(path, key);

  policy::ConfigureTorch(o.threads);
  const policy::Policy policy = policy::Policy::Load(package);
  const std::vector<tasks::Layout> layouts = tasks::FirstPerCell(task.Layouts(kTestSplit), o.test_layouts_per_cell);
  policy::RolloutOptions ro;
  ro.seed = o.seed;
  std::unique_ptr<ProgressBar> bar;
  if (o.progress)
    bar = std::make_unique<ProgressBar>(task.name() + " " + model_id + " test", static_cast<int64_t>(layouts.size()));
  const auto outcomes = policy::RolloutLayouts(policy, task, layouts, ro, bar.get());
  TestResult t;
  t.record.key = key;
  for (const auto& oc : outcomes) {
    const std::string cell(tasks::CellName(oc.layout.cell));
    t.record.episodes.push_back(
        {oc.layout.index, cell, oc.layout.seed, oc.success, oc.success_step, oc.steps, oc.warnings});
    agent::CellOutcome& c = t.record.cells[cell];
    ++c.episodes;
    if (oc.success) ++c.successes;
  }
  t.machine = agent::CurrentMachine();
  json file = t.record.ToJson();
  file["format"] = kTestFormat;
  file["version"] = 1;
  file["inputs"] = key_json;
  file["machine"] = t.machine->ToJson();
  WriteFileAtomic(path, file.dump(1) + "\n");
  ++*evaluations;
  return t;
}

json ReadJsonOr(const fs::path& path, json fallback) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return fallback;
  return json::parse(ReadFile(path));
}

// The demonstration file of a task: --demos DIR/<task>.h5 when it exists, else the
// run's own recording (made once, under a lock).
fs::path DemosFor(const Exp1Options& o, const std::string& task_name, int max_n) {
  std::error_code ec;
  fs::path path = o.demos_dir / (task_name + ".h5");
  if (o.demos_dir.empty() || !fs::is_regular_file(path, ec)) {
    path = o.out / "demos" / (task_name + ".h5");
    const FileLock lock(o.out / "demos" / (task_name + ".lock"));
    if (!fs::is_regular_file(path, ec)) {
      const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(task_name);
      const std::vector<tasks::Layout> layouts = task.Layouts("demo");
      const int n = std::min<int>(std::max(o.record_demos, max_n), static_cast<int>(layouts.size()));
      APPL_CHECK(n >= max_n, "exp1: task '", task_name, "': the demo split holds ", layouts.size(),
                 " layouts, fewer than N = ", max_n);
      std::vector<tasks::EpisodeRecord> episodes(n);
      std::unique_ptr<ProgressBar> bar;
      if (o.progress) bar = std::make_unique<ProgressBar>("demos " + task_name, n);
      ParallelFor(n, o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency()), [&](int i) {
        tasks::SingleSkillEnv env(task, layouts[i]);
        auto expert = task.MakeExpert();
        episodes[i] = tasks::RunEpisode(env, *expert, tasks::DemoRecording());
        if (bar) bar->Tick();
      });
      if (bar) bar->Finish();
      for (const auto& e : episodes)
        APPL_CHECK(e.success && e.warnings == 0, "exp1: the expert failed on demo layout ", e.layout_id,
                   " of '", task_name, "'; no demonstration file was written");
      data::WriteDemos(path, task, episodes,
                       "appl exp1 (appl demos --task " + task_name + " --n " + std::to_string(n) + ")");
    }
  }
  const data::DemoReader reader(path);
  APPL_CHECK(!reader.long_horizon() && reader.info().task == task_name, "exp1: '", path.string(),
             "' holds demonstrations of '", reader.info().task, "', not of '", task_name, "'");
  APPL_CHECK(reader.info().num_demos >= max_n, "exp1: '", path.string(), "' holds ", reader.info().num_demos,
             " demonstrations, fewer than N = ", max_n);
  return path;
}

std::string Title(const fs::path& session_dir, const std::string& id) {
  const json design = ReadJsonOr(session_dir / "candidates" / id / "design.json", json(nullptr));
  return design.is_object() ? design.value("title", "") : "";
}

Exp1Condition RunCondition(const Exp1Options& o, const std::string& task_name, int n, const fs::path& demos) {
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path dir = ConditionDir(o.out, task_name, n);
  const FileLock lock(dir / ".lock");
  Exp1Condition c;
  c.task = task_name;
  c.n = n;
  std::error_code ec;
  if (fs::exists(dir / "condition.json", ec)) {
    c.cached = true;
    c.condition = Exp1ConditionRecord::FromJson(json::parse(ReadFile(dir / "condition.json")));
    c.record = c.condition.ToJson();
    return c;
  }
  // A session that did not finish is started over; what it trained is in the cache.
  const fs::path session_dir = dir / "session";
  if (fs::exists(session_dir, ec)) fs::remove_all(session_dir);

  agent::TrainingEvaluatorOptions eo;
  eo.demos = demos;
  eo.cache_dir = o.cache_dir.empty() ? o.out / "cache" : o.cache_dir;
  eo.recipe = o.recipe;
  eo.threads = o.threads;
  eo.rollout_seed = o.seed;
  eo.dev_layouts_per_cell = o.dev_layouts_per_cell;
  eo.progress = o.progress;
  agent::TrainingEvaluator trainer(eo);
  RecordingEvaluator evaluator(&trainer);

  agent::SessionOptions so;
  so.task = task_name;
  so.n = n;
  so.demos = demos;
  so.priors = o.priors;
  so.out_dir = session_dir;
  so.evaluator = &evaluator;
  so.designer = o.agent;
  agent::DesignSession session(so);
  const DesignerReport report = o.designer(session);
  const agent::SessionSummary state = session.Summary();
  APPL_CHECK(state.complete(), "the design session ended in phase '", agent::PhaseName(state.phase),
             "', not 'complete' (see ", session.transcript_path().string(), ")");

  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(task_name);
  int test_evaluations = 0;
  Exp1ConditionRecord& r = c.condition;
  for (const char* id : kModelIds) {
    Exp1ModelRecord m;
    m.id = id;
    if (id[0] == 'B') {
      m.family = "baseline";
      m.title = (o.priors / task_name / (std::string(id) + ".json")).string();
    } else {
      if (report.family.count(id)) m.family = report.family.at(id);
      m.title = Title(session_dir, id);
      m.status = state.candidates.count(id) ? state.candidates.at(id).status : "missing";
    }
    const auto req = evaluator.requests().find(id);
    if (req != evaluator.requests().end()) {  // otherwise submitted invalid, or never written: never trained
      const fs::path entry = trainer.CacheEntry(req->second);
      const agent::StoredDevResult dev = agent::ReadStoredDevResult(entry);
      TestResult test = TestEvaluation(o, dev.key, entry / "package", task, id, &test_evaluations);
      m.valid = true;
      m.program_sha256 = req->second.program_sha256;
      m.training_key = dev.key;
      m.package = fs::relative(entry / "package", o.out).string();
      m.parameters = dev.result.parameters;
      m.latency_ms = dev.result.latency_ms;
      m.dev = dev.result.cells;
      m.test = std::move(test.record);
      m.dev_machine = dev.machine;  // entries and test files written before it was recorded have none
      m.test_machine = test.machine;
    }
    r.models[id] = std::move(m);
  }
  c.seconds = Seconds(t0);
  r.task = task_name;
  r.n = n;
  r.demos = demos.string();
  r.data_sha256 = state.data_sha256;
  r.designer = o.agent;
  r.session = fs::relative(session_dir, o.out).string();
  r.machine = agent::CurrentMachine();
  r.selections = state.selections;
  const auto picked = [&](const char* q) {
    const agent::SelectionRecord* s = state.selection(q);
    return s ? s->candidate : std::nullopt;
  };
  r.systems = {{"B0", "B0"}, {"B1", "B1"}, {"q1", "A1"}, {"q3", picked("q3")}, {"q4", picked("q4")}};
  r.refusals = report.refusals;
  r.designer_extra = report.extra;
  r.work = {c.seconds, trainer.trainings(), trainer.evaluations(), test_evaluations};
  c.record = r.ToJson();
  WriteFileAtomic(dir / "condition.json", c.record.dump(1) + "\n");
  return c;
}

}  // namespace

DesignerReport RunEmbeddedDesigner(agent::DesignSession& session) {
  const agent::DesignerRun run = agent::EmbeddedDesigner().Run(session);
  DesignerReport r;
  for (const auto& p : run.proposals) r.family[p.candidate] = p.family;
  r.refusals = run.refusals;
  return r;
}

const std::vector<Exp1Preset>& Exp1Presets() {
  static const std::vector<Exp1Preset> presets = {
      {"quick", "quick", "the quick recipe (U-Net 32-64-128, 3,000 updates at batch 64), sized for a 2-core CPU"},
      {"paper", "exp1", "Table 7's recipe (20,000 updates, batch 128): for a GPU or many machines"}};
  return presets;
}

const Exp1Preset& FindExp1Preset(const std::string& name) {
  std::vector<std::string> names;
  for (const auto& p : Exp1Presets()) {
    if (p.name == name) return p;
    names.push_back(p.name);
  }
  throw Error("exp1 preset '" + name + "': unknown (known: " + Join(names, ", ") + ")");
}

fs::path ConditionDir(const fs::path& out, const std::string& task, int n) {
  return out / task / ("n" + std::to_string(n));
}

std::vector<int> ParseExp1Ns(const std::string& text) {
  std::vector<int> ns;
  for (const std::string& part : Split(text, ',')) {
    const int64_t n = ParseInt(part, "N");
    APPL_CHECK(std::find(std::begin(agent::kSessionNs), std::end(agent::kSessionNs), n) != std::end(agent::kSessionNs),
               "N '", part, "': expected 2, 5, 10 or 20 (the nested demonstration sets of Exp. 1)");
    APPL_CHECK(std::find(ns.begin(), ns.end(), n) == ns.end(), "N '", part, "' is given twice");
    ns.push_back(static_cast<int>(n));
  }
  APPL_CHECK(!ns.empty(), "N list '", text, "' is empty");
  std::sort(ns.begin(), ns.end());
  return ns;
}

std::vector<std::string> ParseExp1Tasks(const std::string& text) {
  std::vector<std::string> out;
  for (const std::string& name : Split(text, ',')) {
    tasks::FindSingleSkillTask(name);  // throws naming the known single-skill tasks
    APPL_CHECK(std::find(out.begin(), out.end(), name) == out.end(), "task '", name, "' is given twice");
    out.push_back(name);
  }
  APPL_CHECK(!out.empty(), "task list '", text, "' is empty");
  return out;
}

json Exp1Config(const Exp1Options& o) {
  json baselines = json::object();
  for (const auto& t : o.tasks)
    for (const char* b : {"B0", "B1"}) {
      const fs::path p = o.priors / t / (std::string(b) + ".json");
      std::error_code ec;
      baselines[t][b] = fs::exists(p, ec) ? Sha256Hex(ReadFile(p)) : "";
    }
  return {{"format", kConfigFormat},
          {"version", 1},
          {"preset", o.preset},
          {"recipe", o.recipe.ToJson()},
          {"seed", o.seed},
          {"agent", o.agent},
          {"dev_layouts_per_cell", o.dev_layouts_per_cell},
          {"test_layouts_per_cell", o.test_layouts_per_cell},
          {"tasks", o.tasks},
          {"ns", o.ns},
          {"baselines", baselines}};
}

void Exp1Options::Validate() const {
  const char* owner = "exp1";
  RequireOption(!tasks.empty(), owner, "tasks", "[]", "expected at least one task");
  for (size_t i = 0; i < tasks.size(); ++i) {
    tasks::FindSingleSkillTask(tasks[i]);  // throws naming the known single-skill tasks
    RequireOption(std::find(tasks.begin(), tasks.begin() + i, tasks[i]) == tasks.begin() + i, owner, "tasks",
                  "'" + tasks[i] + "'", "is given twice");
  }
  RequireOption(!ns.empty(), owner, "ns", "[]", "expected at least one N");
  for (size_t i = 0; i < ns.size(); ++i) {
    RequireOption(std::find(std::begin(agent::kSessionNs), std::end(agent::kSessionNs), ns[i]) !=
                      std::end(agent::kSessionNs),
                  owner, "ns", std::to_string(ns[i]), "expected 2, 5, 10 or 20 (the nested demonstration sets of Exp. 1)");
    RequireOption(std::find(ns.begin(), ns.begin() + i, ns[i]) == ns.begin() + i, owner, "ns", std::to_string(ns[i]),
                  "is given twice");
  }
  FindExp1Preset(preset);
  recipe.Validate();
  RequireOption(!out.empty(), owner, "out", "''", "is required");
  RequireOption(jobs >= 1 && jobs <= 64, owner, "jobs", std::to_string(jobs), "expected an integer in [1, 64]");
  RequireOption(threads >= 0, owner, "threads", std::to_string(threads), "expected >= 0 (0 = all hardware threads)");
  RequireOption(record_demos >= 1, owner, "record_demos", std::to_string(record_demos), "expected >= 1");
  RequireOption(dev_layouts_per_cell >= 0 && dev_layouts_per_cell <= 1000, owner, "dev_layouts_per_cell",
                std::to_string(dev_layouts_per_cell), "expected an integer in [0, 1000] (0 = every state)");
  RequireOption(test_layouts_per_cell >= 0 && test_layouts_per_cell <= 1000, owner, "test_layouts_per_cell",
                std::to_string(test_layouts_per_cell), "expected an integer in [0, 1000] (0 = every state)");
  RequireOption(static_cast<bool>(designer), owner, "designer", "(none)", "a designer function is required");
  for (const auto& t : tasks)
    for (const char* b : {"B0", "B1"}) {
      const fs::path p = priors / t / (std::string(b) + ".json");
      std::error_code ec;
      RequireOption(fs::is_regular_file(p, ec), owner, "priors", "'" + priors.string() + "'",
                    p.string() + " is missing (the baselines B0 and B1)");
    }
}

Exp1Summary RunExp1(const Exp1Options& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.Validate();

  // The run's identity: everything but the task and N lists must match a previous run in
  // the same directory; those two are merged, so a rerun can add conditions.
  fs::create_directories(o.out);
  json config = Exp1Config(o);
  {
    const FileLock lock(o.out / "config.lock");
    const json old = ReadJsonOr(o.out / "config.json", json(nullptr));
    if (old.is_object()) {
      for (const char* k : {"preset", "recipe", "seed", "agent", "dev_layouts_per_cell", "test_layouts_per_cell"})
        APPL_CHECK(old.value(k, json(nullptr)) == config.at(k), "exp1: --out '", o.out.string(),
                   "' holds a run with another ", k, " (", old.value(k, json(nullptr)).dump(), ", now ",
                   config.at(k).dump(), "); use a fresh directory");
      for (const auto& [t, h] : config.at("baselines").items())
        if (old.at("baselines").contains(t))
          APPL_CHECK(old.at("baselines").at(t) == h, "exp1: --out '", o.out.string(), "': the baselines of '", t,
                     "' changed since that run; use a fresh directory");
      std::vector<std::string> tasks = old.at("tasks").get<std::vector<std::string>>();
      for (const auto& t : o.tasks)
        if (std::find(tasks.begin(), tasks.end(), t) == tasks.end()) tasks.push_back(t);
      std::set<int> ns(o.ns.begin(), o.ns.end());
      for (int n : old.at("ns").get<std::vector<int>>()) ns.insert(n);
      json baselines = old.at("baselines");
      baselines.update(config.at("baselines"));
      config["tasks"] = tasks;
      config["ns"] = std::vector<int>(ns.begin(), ns.end());
      config["baselines"] = baselines;
    }
    if (!o.command.empty()) config["command"] = o.command;
    WriteFileAtomic(o.out / "config.json", config.dump(2) + "\n");
  }

  const int max_n = *std::max_element(o.ns.begin(), o.ns.end());
  std::map<std::string, fs::path> demos;
  for (const auto& t : o.tasks) demos[t] = DemosFor(o, t, max_n);

  struct Job {
    std::string task;
    int n;
  };
  std::vector<Job> jobs;
  for (const auto& t : o.tasks)
    for (int n : o.ns) jobs.push_back({t, n});

  Exp1Summary summary;
  std::vector<std::optional<Exp1Condition>> done(jobs.size());
  std::vector<std::string> errors(jobs.size());
  std::atomic<size_t> next{0};
  std::mutex mu;
  int finished = 0, worked = 0;
  double work_seconds = 0;
  const auto worker = [&]() {
    for (size_t i = next++; i < jobs.size(); i = next++) {
      const Job& j = jobs[i];
      if (o.progress) LogInfo("exp1: ", j.task, " N=", j.n, ": started");
      try {
        Exp1Condition c = RunCondition(o, j.task, j.n, demos.at(j.task));
        std::lock_guard<std::mutex> g(mu);
        ++finished;
        if (!c.cached) {
          ++worked;
          work_seconds += c.seconds;
        }
        if (o.progress) {
          const size_t left = jobs.size() - finished;
          std::string eta = "-";
          if (worked > 0 && left > 0)
            eta = Duration(work_seconds / worked * static_cast<double>(left) / o.jobs);
          LogInfo("exp1: [", finished, "/", jobs.size(), "] ", j.task, " N=", j.n,
                  c.cached ? " already done" : " done in " + Duration(c.seconds), "; elapsed ", Duration(Seconds(t0)),
                  left > 0 ? ", eta " + eta : "");
        }
        done[i] = std::move(c);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> g(mu);
        ++finished;
        errors[i] = e.what();
        LogWarn("exp1: ", j.task, " N=", j.n, " failed: ", e.what());
      }
    }
  };
  std::vector<std::thread> pool;
  const int workers = std::min<int>(o.jobs, static_cast<int>(jobs.size()));
  for (int w = 0; w < workers; ++w) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  for (size_t i = 0; i < jobs.size(); ++i) {
    if (done[i]) summary.conditions.push_back(std::move(*done[i]));
    if (!errors[i].empty())
      summary.failures.push_back(jobs[i].task + " N=" + std::to_string(jobs[i].n) + ": " + errors[i]);
  }
  summary.seconds = Seconds(t0);
  return summary;
}

}  // namespace appl::eval
