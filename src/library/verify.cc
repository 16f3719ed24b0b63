#include "appl/library/verify.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/data/replay.h"
#include "appl/library/skill_data.h"

namespace appl::library {

using nlohmann::json;

namespace {

// Whether every criterion predicate holds in `env` now.
bool CriterionHolds(const tasks::Env& env, const std::vector<int>& indices) {
  for (int i : indices)
    if (env.predicates()[static_cast<size_t>(i)] == 0) return false;
  return true;
}

// The header of a verification trace (VerifyOptions::trace_dir).
std::string TraceHeader(const tasks::TaskSpec& spec) {
  std::ostringstream os;
  os << "step";
  for (const char* prefix : {"act_", "real_", "demo_"})
    for (const std::string& a : spec.action_names) os << ',' << prefix << a;
  os << ",exact";
  for (const auto& m : spec.metrics) os << ',' << m.name;
  os << ",predicates\n";
  return os.str();
}

// One trace row: the step after entry, the policy's action, the realized one, the
// demonstration's action at the same step after entry (empty past its end), the metrics
// and the predicates that hold, joined by '|'.
void TraceRow(std::ostringstream& os, int step, const std::vector<double>& action, const tasks::Env& env,
              const data::DemoEpisode& demo, int demo_row) {
  char buf[32];
  auto put = [&](double v) {
    std::snprintf(buf, sizeof buf, ",%.6g", v);
    os << buf;
  };
  os << step;
  for (double v : action) put(v);
  for (double v : env.last_realized()) put(v);
  for (int64_t j = 0; j < demo.actions.cols; ++j) {
    if (demo_row < demo.steps())
      put(demo.actions.Row(demo_row)[j]);
    else
      os << ',';
  }
  os << ',' << (env.last_step_exact() ? 1 : 0);
  for (double v : env.metrics()) put(v);
  os << ',';
  const tasks::TaskSpec& spec = env.spec();
  bool first = true;
  for (size_t k = 0; k < spec.predicates.size(); ++k)
    if (env.predicates()[k] != 0) {
      os << (first ? "" : "|") << spec.predicates[k].name;
      first = false;
    }
  os << '\n';
}

VerificationRun VerifyFromDemo(const tasks::Task& task, const data::DemoEpisode& demo, const json& range,
                               const std::vector<int>& criterion, const exec::CallablePolicy& policy,
                               const json& args, double duration_factor, const std::filesystem::path& trace_dir) {
  VerificationRun run;
  run.demo = demo.index;
  run.layout_id = demo.layout_id;
  run.entry_step = range.at("core").at(0).get<int>();
  run.core_steps = range.at("core").at(1).get<int>() - run.entry_step;
  run.budget = static_cast<int>(std::ceil(duration_factor * run.core_steps));

  // The entry state, reached the way the demonstration reached it.
  const std::unique_ptr<tasks::Env> env = data::ReplayToStep(task, demo, run.entry_step);
  const std::vector<double> state = env->GetState();
  run.entry_exact = static_cast<int64_t>(state.size()) == demo.states.cols &&
                    std::equal(state.begin(), state.end(), demo.states.Row(run.entry_step));

  std::unique_ptr<tasks::Controller> controller = policy.Bind(args, *env);
  APPL_CHECK(controller != nullptr, "policy '", policy.name(), "' gave no controller");
  std::ostringstream trace;
  if (!trace_dir.empty()) trace << TraceHeader(env->spec());
  try {
    controller->Reset(*env);
    for (run.steps = 0; run.steps < run.budget;) {
      const std::vector<double> action = controller->Act(*env);
      env->Step(action);
      if (!trace_dir.empty()) TraceRow(trace, run.steps, action, *env, demo, run.entry_step + run.steps);
      ++run.steps;
      if (run.first_hold < 0 && CriterionHolds(*env, criterion)) run.first_hold = run.steps;
    }
  } catch (const std::exception& e) {
    run.error = e.what();
  }
  if (!trace_dir.empty()) {
    char name[40];
    std::snprintf(name, sizeof name, "trace-demo%02d.csv", demo.index);
    std::filesystem::create_directories(trace_dir);
    WriteFileAtomic(trace_dir / name, trace.str());
  }
  const bool holds = CriterionHolds(*env, criterion);
  run.passed = run.error.empty() && holds;
  run.transient = run.first_hold >= 0 && !run.passed;
  const tasks::TaskSpec& spec = env->spec();
  for (size_t k = 0; k < spec.metrics.size(); ++k) run.end_metrics[spec.metrics[k].name] = env->metrics()[k];
  for (size_t k = 0; k < spec.predicates.size(); ++k)
    if (env->predicates()[k] != 0) run.end_predicates.push_back(spec.predicates[k].name);
  return run;
}

}  // namespace

int Verification::passed() const {
  int n = 0;
  for (const auto& r : runs) n += r.passed ? 1 : 0;
  return n;
}
int Verification::transient() const {
  int n = 0;
  for (const auto& r : runs) n += r.transient ? 1 : 0;
  return n;
}
int Verification::inexact_entries() const {
  int n = 0;
  for (const auto& r : runs) n += r.entry_exact ? 0 : 1;
  return n;
}
int Verification::errors() const {
  int n = 0;
  for (const auto& r : runs) n += r.error.empty() ? 0 : 1;
  return n;
}

json Verification::ToJson() const {
  json rs = json::array();
  for (const auto& r : runs)
    rs.push_back({{"demo", r.demo},
                  {"layout_id", r.layout_id},
                  {"entry_step", r.entry_step},
                  {"core_steps", r.core_steps},
                  {"budget", r.budget},
                  {"steps", r.steps},
                  {"entry_exact", r.entry_exact},
                  {"passed", r.passed},
                  {"first_hold", r.first_hold},
                  {"transient", r.transient},
                  {"error", r.error},
                  {"end_metrics", r.end_metrics},
                  {"end_predicates", r.end_predicates}});
  return {{"format", kVerificationFormat},
          {"version", kVerificationVersion},
          {"task", task},
          {"skill", skill},
          {"policy", policy},
          {"package_sha256", package_sha256},
          {"args", args},
          {"criterion", criterion},
          {"settings",
           {{"entry", "core start, reached by replaying the demonstration's stored commands"},
            {"duration_factor", options.duration_factor},
            {"scored", "criterion at the final state; a transient pass does not count"}}},
          {"summary",
           {{"runs", runs.size()},
            {"passed", passed()},
            {"transient", transient()},
            {"inexact_entries", inexact_entries()},
            {"errors", errors()}}},
          {"runs", rs}};
}

std::string Verification::Table() const {
  std::ostringstream os;
  os << skill << " (" << policy << "): " << passed() << "/" << runs.size() << " passed";
  if (transient() > 0) os << " (" << transient() << " transient)";
  if (errors() > 0) os << ", " << errors() << " errors";
  if (inexact_entries() > 0) os << ", " << inexact_entries() << " inexact entries";
  os << "\n  demo  entry  budget  first_hold  result\n";
  for (const auto& r : runs) {
    char line[160];
    std::snprintf(line, sizeof line, "  %4d  %5d  %6d  %10d  %s\n", r.demo, r.entry_step, r.budget, r.first_hold,
                  r.passed ? "pass" : r.transient ? "transient" : !r.error.empty() ? "error" : "fail");
    os << line;
  }
  return os.str();
}

Verification VerifySkill(const data::DemoReader& reader, const json& segmentation, const std::string& skill,
                         const exec::CallablePolicy& policy, const json& args, const VerifyOptions& options) {
  APPL_CHECK(std::isfinite(options.duration_factor) && options.duration_factor > 0 && options.duration_factor <= 10,
             "verification: duration_factor = ", options.duration_factor, ": must lie in (0, 10]");
  const int k = SkillIndex(segmentation, skill);
  const json& entry = segmentation.at("skills").at(k);
  const tasks::Task& task = reader.task();
  const tasks::TaskSpec& spec = task.spec();
  Verification v;
  v.task = spec.name;
  v.skill = skill;
  v.policy = policy.name();
  v.args = args;
  v.options = options;
  v.options.progress = nullptr;
  std::vector<int> indices;
  for (const auto& p : entry.at("criterion")) {
    v.criterion.push_back(p.get<std::string>());
    indices.push_back(spec.PredicateIndex(v.criterion.back()));
  }
  APPL_CHECK(!indices.empty(), "skill '", skill, "' has no exit criterion to verify against");
  const json& demos = segmentation.at("demos");
  const int n = options.n_demos < 0 ? static_cast<int>(demos.size()) : options.n_demos;
  APPL_CHECK(n >= 1 && n <= static_cast<int>(demos.size()), "verification: n_demos = ", options.n_demos,
             ": expected a count in [1, ", demos.size(), "] or -1 (all)");
  for (int i = 0; i < n; ++i) {
    const data::DemoEpisode demo = reader.Read(demos[i].at("index").get<int>());
    v.runs.push_back(VerifyFromDemo(task, demo, demos[i].at("ranges").at(k), indices, policy, args,
                                    options.duration_factor, options.trace_dir));
    if (options.progress != nullptr) {
      options.progress->SetStatus("passed " + std::to_string(v.passed()) + "/" + std::to_string(v.runs.size()));
      options.progress->Tick();
    }
  }
  return v;
}

Verification VerificationFromJson(const json& doc) {
  APPL_CHECK(doc.value("format", "") == kVerificationFormat && doc.value("version", 0) == kVerificationVersion,
             "verification: format = '", doc.value("format", ""), "', version = ", doc.value("version", 0),
             ": must be '", kVerificationFormat, "' version ", kVerificationVersion);
  try {
    Verification v;
    v.task = doc.at("task");
    v.skill = doc.at("skill");
    v.policy = doc.at("policy");
    v.package_sha256 = doc.value("package_sha256", "");
    v.args = doc.at("args");
    v.criterion = doc.at("criterion").get<std::vector<std::string>>();
    v.options.duration_factor = doc.at("settings").at("duration_factor");
    for (const auto& r : doc.at("runs")) {
      VerificationRun run;
      run.demo = r.at("demo");
      run.layout_id = r.at("layout_id");
      run.entry_step = r.at("entry_step");
      run.core_steps = r.at("core_steps");
      run.budget = r.at("budget");
      run.steps = r.at("steps");
      run.entry_exact = r.at("entry_exact");
      run.passed = r.at("passed");
      run.first_hold = r.at("first_hold");
      run.transient = r.at("transient");
      run.error = r.at("error");
      run.end_metrics = r.at("end_metrics").get<std::map<std::string, double>>();
      run.end_predicates = r.at("end_predicates").get<std::vector<std::string>>();
      v.runs.push_back(std::move(run));
    }
    return v;
  } catch (const json::exception& e) {
    throw Error(std::string("verification: not a VERIFICATION.json this build reads: ") + e.what());
  }
}

void WriteVerification(const std::filesystem::path& path, const Verification& v) {
  WriteFileAtomic(path, v.ToJson().dump(1) + "\n");
}

}  // namespace appl::library
