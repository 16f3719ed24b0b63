// Experiment 2 on one task (docs/exp2.md): a skill library's catalogue and policies
// composed on the task's cases by each method, every (method, case) episode cached by its
// inputs so an interrupted run resumes, then the per-suite table and the paired exact
// McNemar tests against APPL.
//
// Methods (those that need no extra training; the rest of the paper's are still to come):
//   appl             the embedded composer on the full interface
//   no-hl            the fixed-order rule instead of a runtime agent (w/o HL agent)
//   no-interface     the embedded composer on the no-interface view (runtime/views.h)
//   no-prior         ... on the no-prior view
//   no-verification  ... on the no-verification view
//   appl-llm         the LLM runtime agent (runtime/llm_agent.h) on the full interface; it
//                    needs a model (Exp2Options::llm) or an earlier run's transcripts to
//                    replay, so it is not among the default methods
//   dp               Diffusion Policy trained on the whole task (B0 on the complete
//                    demonstrations), no runtime agent: called from the start for the
//                    longest call again and again until the goal holds or the episode cap
//   single-prior     the same with one prior designed for the whole task (SinglePrior)
//   standin          the embedded composer calling the language-conditioned multi-task
//                    stand-in for Agent+VLA (one package trained on every skill's segments
//                    with the skill's instruction; runtime/views.h MakeStandInView)
// The last three need their trained package (Exp2Options::full_task), so they are not
// among the default methods either.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/llm.h"
#include "appl/exec/policy.h"
#include "appl/runtime/catalogue.h"
#include "appl/tasks/panda/cases.h"

namespace appl {
class ProgressBar;
}

namespace appl::eval {

inline constexpr const char* kExp2OutcomeFormat = "appl-exp2-outcome";
inline constexpr const char* kExp2ResultsFormat = "appl-exp2-results";
/// Bumped whenever a method's behaviour changes, so cached outcomes are recomputed.
inline constexpr int kExp2MethodsVersion = 1;

/// "appl", "no-hl", "no-interface", "no-prior", "no-verification", "appl-llm", "dp",
/// "single-prior", "standin".
const std::vector<std::string>& Exp2MethodNames();
/// The methods that need only the library: all but "appl-llm", "dp", "single-prior" and
/// "standin".
const std::vector<std::string>& Exp2DefaultMethods();
/// Whether `method` runs one full-task policy without a runtime agent (dp, single-prior).
bool IsFullTaskMethod(const std::string& method);
/// Whether `method` needs a package of its own in Exp2Options::full_task (dp,
/// single-prior, standin).
bool NeedsPackage(const std::string& method);
/// Throws appl::Error naming the value and the known methods.
void CheckExp2Method(const std::string& name);

/// One method on one case.
struct Exp2Outcome {
  std::string method, case_id, suite;
  bool goal_reached = false;
  int goal_step = -1;  ///< the episode step of the goal's first attainment, or -1
  int episode_steps = 0, calls = 0, switches = 0, regressions = 0, requests = 0;
  std::string finish_reason;
  std::vector<std::string> called;  ///< as the method named them (a view's labels)
  std::vector<std::string> ran;     ///< the library policy each call ran
  std::string input_sha256;         ///< what the cache keys on
  nlohmann::json agent;             ///< appl-llm: the agent's run (LlmAgentRun::ToJson); null otherwise
  nlohmann::json ToJson() const;
  static Exp2Outcome FromJson(const nlohmann::json& j);  ///< throws appl::Error naming the key
};

/// A case id as a file name stem: "task/open-drawer" -> "task_open-drawer" (the episode
/// files here, and appl compose's transcripts).
std::string CaseFileStem(const std::string& case_id);

/// The exact two-sided McNemar test of paired binary outcomes: `b` pairs where only the
/// first succeeded, `c` where only the second did; p = min(1, 2 P(X <= min(b, c))) with
/// X ~ Binomial(b + c, 1/2); 1 when b + c = 0.
double ExactMcNemarP(int b, int c);

struct PairedComparison {
  std::string method, against;  ///< `method` compared with `against` (APPL)
  int both = 0, only_method = 0, only_against = 0, neither = 0;
  double p = 1.0;
};

struct Exp2Options {
  std::vector<std::string> methods = Exp2DefaultMethods();
  uint64_t seed = 0;       ///< the views' labels (the policies' sampling seed is the caller's)
  /// What the callables are, for the cache key (e.g. the library's catalogue.json SHA-256
  /// and the policies' sampling seed): an outcome is reused only for the same policies.
  std::string policies_identity;
  int max_requests = 128;  ///< runtime tool requests per episode
  /// When set: <dir>/<method>/<case>.json per episode (reused when its inputs match),
  /// <dir>/<method>/<case>.transcript.jsonl and, for appl-llm, <case>.llm.jsonl.
  /// Required for appl-llm.
  std::filesystem::path cache_dir;
  /// appl-llm: the endpoint and model (the model may be left empty when replaying).
  agent::LlmOptions llm;
  int llm_context_turns = 6;
  /// appl-llm: answer every request from <llm_replay>/appl-llm/<case>.llm.jsonl (the
  /// episodes directory of an earlier run), offline.
  std::filesystem::path llm_replay;
  /// dp, single-prior: the full-task policy of each, by method name (a policy named like
  /// the method), and what it is for the cache key (e.g. its manifest's SHA-256 and seed).
  /// standin: its package is full_task's "standin"; the view shows its PRIOR.md and
  /// SUPPORT.json.
  const exec::PolicySet* full_task = nullptr;
  std::map<std::string, std::string> full_task_identity;
  std::string standin_description;
  nlohmann::json standin_support;
  ProgressBar* progress = nullptr;  ///< ticked once per (method, case)
};

struct Exp2TaskResult {
  std::string task;
  std::string library;          ///< where the policies came from (a directory, or a label)
  std::string catalogue_sha256;  ///< of the catalogue's JSON
  std::vector<std::string> methods;
  std::vector<tasks::panda::CaseSpec> cases;
  std::vector<Exp2Outcome> outcomes;  ///< method-major, in `methods` × `cases` order
  int reused = 0;                     ///< outcomes read from the cache

  const Exp2Outcome* Find(const std::string& method, const std::string& case_id) const;
  /// Successes of `method` among the cases of `suite` ("all": every case), and their count.
  std::pair<int, int> Successes(const std::string& method, const std::string& suite) const;
  /// Each other method against "appl" over every case (empty when appl did not run).
  std::vector<PairedComparison> PairedTests() const;
  nlohmann::json ToJson() const;
  /// The per-suite table (Markdown): one row per method, columns motion / task /
  /// composition / all as "k/n (pct%)".
  std::string TableMarkdown() const;
  /// The paired tests (Markdown).
  std::string PairedMarkdown() const;
  /// One row per case, one column per method (Markdown): "yes" / "no".
  std::string CasesMarkdown() const;
};

/// Runs every method of `options` on every case of `cases` (all of `task`) with the
/// library's `catalogue` and `policies`.  Throws appl::Error for an unknown method, a case
/// of another task or a catalogue that does not fit the task; an episode's own failures
/// are outcomes, not errors.
Exp2TaskResult RunExp2Task(const tasks::panda::LongHorizonTask& task, const runtime::Catalogue& catalogue,
                           const exec::PolicySet& policies, const std::string& library_label,
                           const std::vector<tasks::panda::CaseSpec>& cases, const Exp2Options& options);

/// Writes results.json, table.md, paired.md and cases.md to `dir` (atomically each).
void WriteExp2Report(const std::filesystem::path& dir, const Exp2TaskResult& result);

/// The tasks' results.json documents summed per method and suite (Table 2's layout):
/// Markdown, one row per method in first-seen order, columns motion / task / composition /
/// all as "k/n (pct%)", and the tasks it covers.  Throws appl::Error naming the document
/// and key when one is not an appl-exp2-results document.
std::string Exp2SummaryMarkdown(const std::vector<nlohmann::json>& task_results);

}  // namespace appl::eval
