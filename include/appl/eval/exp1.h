// The Exp. 1 protocol runner (docs/exp1.md): for every task × N condition, one design
// session (the embedded designer by default) whose development feedback comes from an
// agent::TrainingEvaluator; then, outside the session, every trained model (B0, B1,
// A1-A4) is rolled out on the task's 100 test states.  Results of all conditions are
// gathered into results.json and turned into tables, intervals and a plot by
// WriteExp1Report (exp1_report.h).
//
// Directory layout under `out`:
//
//   config.json                    the options the run was started with (a rerun must match)
//   demos/<task>.h5                demonstrations recorded when --demos has none for a task
//   cache/<key>/                   trained packages and dev results (agent::TrainingEvaluator)
//   tests/<key>.json               test-split rollouts of one trained model, every episode
//   <task>/n<N>/session/           the design session (candidates/, session.json, transcript.jsonl)
//   <task>/n<N>/condition.json     that condition's models, selections and test outcomes (last)
//   results.json, tables, plot     written by the report
//
// Every step is cached by the hash of its inputs, so an interrupted run resumes and a
// rerun skips finished work: a condition with a condition.json is done; a session that
// did not finish is started again (its trainings and dev results come from the cache);
// concurrent processes sharing `out` serialize per condition and per cache entry
// (FileLock).  Conditions run on a pool of `jobs` worker threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/session.h"
#include "appl/eval/exp1_condition.h"
#include "appl/policy/recipe.h"

namespace appl::eval {

/// What the designer of one session reports back to the runner.
struct DesignerReport {
  std::map<std::string, std::string> family;  ///< candidate id -> family, where the designer knows it
  int refusals = 0;                           ///< tool calls the session refused
  nlohmann::json extra = nlohmann::json::object();  ///< backend-specific (requests, tokens, ...)
};

/// Runs a designer on a fresh session until it completes (or throws).
using DesignerFn = std::function<DesignerReport(agent::DesignSession&)>;

/// The embedded, deterministic designer (agent::EmbeddedDesigner).
DesignerReport RunEmbeddedDesigner(agent::DesignSession& session);

/// A named bundle of recipe and evaluation sizes.
struct Exp1Preset {
  std::string name;         ///< "quick" or "paper"
  std::string recipe;       ///< policy::Recipe preset name
  std::string description;  ///< one sentence for --help
};
/// quick: the `quick` recipe (CPU, minutes per model); paper: Table 7 (`exp1`: 20,000
/// updates, batch 128).  Both evaluate on all 50 dev and 100 test states.
const std::vector<Exp1Preset>& Exp1Presets();
/// Throws appl::Error naming the value and the known presets.
const Exp1Preset& FindExp1Preset(const std::string& name);

struct Exp1Options {
  std::vector<std::string> tasks;          ///< single-skill task names
  std::vector<int> ns = {2, 5, 10, 20};    ///< each one of 2, 5, 10, 20
  std::string preset = "quick";
  policy::Recipe recipe;                   ///< the preset's recipe with any overrides applied
  std::filesystem::path out;
  /// Trained packages and dev results (default: out/cache).  Runs may share one: a replay
  /// of a language-model run needs the live run's cache, because its feedback includes
  /// measured latencies, which a retraining would measure anew.
  std::filesystem::path cache_dir;
  std::filesystem::path demos_dir;         ///< holds <task>.h5; missing files are recorded under out/demos
  int record_demos = 20;                   ///< demonstrations recorded for a task without a file
  std::filesystem::path priors = "priors"; ///< <task>/B0.json and B1.json
  int jobs = 1;                            ///< conditions run at once
  int threads = 0;                         ///< LibTorch intra-op threads (0 = all hardware threads)
  uint64_t seed = 0;                       ///< rollout seed of dev and test evaluations
  /// For tests: evaluate only the first k layouts of every dev / test cell (0 = all).
  int dev_layouts_per_cell = 0;
  int test_layouts_per_cell = 0;
  std::string agent = "embedded";          ///< recorded in config.json and results.json
  DesignerFn designer = RunEmbeddedDesigner;
  bool progress = true;                    ///< progress bars and per-job lines on stderr
  std::string command;                     ///< the invoking command line, kept in config.json

  /// Throws OptionError (agent/options.h, owner "exp1") naming the field, the value and the
  /// constraint: no tasks or an unknown or repeated one, N outside {2, 5, 10, 20} or
  /// repeated, an empty out, jobs outside [1, 64], threads < 0, record_demos < 1, layouts
  /// per cell outside [0, 1000], no designer, missing baselines under priors; and
  /// appl::Error for an unknown preset or an invalid recipe.
  void Validate() const;
};

/// One finished condition.
struct Exp1Condition {
  std::string task;
  int n = 0;
  double seconds = 0;            ///< wall time of this run's work on it (0 when it was already done)
  bool cached = false;           ///< condition.json existed
  Exp1ConditionRecord condition; ///< what condition.json holds
  nlohmann::json record;         ///< condition.ToJson(), as written to condition.json
};

struct Exp1Summary {
  std::vector<Exp1Condition> conditions;  ///< in (task, N) order; failed ones are absent
  std::vector<std::string> failures;      ///< "<task> N=<n>: <error>"
  double seconds = 0;
};

/// Validates the options (options.Validate(); refuses an `out` whose config.json was
/// written by a run with other options), records missing demonstrations, runs every
/// condition not done yet and returns.  A failing condition does not stop the others: it
/// is listed in failures.  Throws appl::Error for bad options.
Exp1Summary RunExp1(const Exp1Options& options);

/// The configuration a run is identified by (what config.json holds).
nlohmann::json Exp1Config(const Exp1Options& options);

/// "<task>/n<N>" — a condition's directory under `out`.
std::filesystem::path ConditionDir(const std::filesystem::path& out, const std::string& task, int n);

/// Parses "2,5" into {2, 5}; throws appl::Error naming the value when an entry is not one
/// of 2, 5, 10, 20 or is repeated.
std::vector<int> ParseExp1Ns(const std::string& text);
/// Parses "a,b" into task names; throws appl::Error for an unknown, long-horizon or
/// repeated task.
std::vector<std::string> ParseExp1Tasks(const std::string& text);

}  // namespace appl::eval
