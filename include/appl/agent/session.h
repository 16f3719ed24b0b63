// The Exp. 1 design session (docs/agent.md): one task × N condition in which a designer
// proposes prior programs for a skill from the first N demonstrations (the nested set
// D_N).  The designer acts only through the session's typed tools; the session enforces
// the protocol, so no rule depends on the designer's good behaviour:
//
//   initial     write, check (at most 3 interface checks per candidate) and submit A1,
//               A2, A3 in that order, each valid or explicitly invalid; no performance
//               feedback exists yet and a fourth candidate is refused
//   feedback    once A1-A3 are frozen, get_dev_feedback returns development success per
//               cell of B0, B1 and A1-A3 (through the injected Evaluator)
//   revision    record_selection q3 (A1-A3 or null, as the frozen rule selects), then
//               exactly one A4 whose design names its parents among A1-A3
//   final       get_dev_feedback adds A4; record_selection q4 (A1-A4 or null)
//   complete    nothing more can be written
//
// Every call goes to transcript.jsonl (one JSON object per line, flushed per line) with
// its arguments, result, wall time and cost; ReplayTranscript re-executes a transcript
// against a fresh session and compares every result.  Artifacts are written atomically
// under the output directory: candidates/<id>/{prior.json, design.json, check.json},
// session.json (SessionSummary::ToJson).
//
// Inside, the session is three parts: the tool handlers and the state they keep
// (session_tools.h, private), the phase machine (session_phase.h) and the transcript
// (session_transcript.h, private).
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/evaluator.h"
#include "appl/agent/selection.h"
#include "appl/agent/session_phase.h"
#include "appl/agent/tools.h"
#include "appl/policy/recipe.h"

namespace appl::agent {

/// The demonstration counts of Exp. 1.
inline constexpr int kSessionNs[] = {2, 5, 10, 20};
/// Candidate slots, in their fixed order.
inline constexpr const char* kCandidateIds[] = {"A1", "A2", "A3", "A4"};

/// The recipe check_candidate uses by default: `quick` with a narrow U-Net, so that a
/// check takes about a second on a laptop core.  The parameter budget (3 × B0) is
/// measured under this recipe.
policy::Recipe DefaultCheckRecipe();

struct SessionOptions {
  std::string task;                   ///< a single-skill task name
  int n = 2;                          ///< 2, 5, 10 or 20
  std::filesystem::path demos;        ///< demonstration file with at least n episodes
  std::filesystem::path priors;       ///< directory holding <task>/B0.json and B1.json
  std::filesystem::path out_dir;      ///< must not hold a session yet
  policy::Recipe check_recipe = DefaultCheckRecipe();
  Evaluator* evaluator = nullptr;     ///< required by get_dev_feedback (not owned)
  std::string designer = "external";  ///< who acts: "embedded", a model name, ...
  int max_rows_per_call = 100;        ///< read_demo_steps limit
  int max_checks_per_candidate = 3;   ///< a first check and two repairs

  /// Throws OptionError (options.h, owner "session") naming the field, the value and the
  /// constraint: an unknown task (appl::Error from the registry), n not in {2, 5, 10, 20},
  /// a demos file that is missing, holds another task's or fewer than n demonstrations,
  /// missing baselines, an empty out_dir or one that already holds a session, limits < 1,
  /// an invalid check recipe.  The evaluator is not required here (only by feedback).
  void Validate() const;
};

/// One model's development feedback as the session delivered it.
struct ModelFeedback {
  std::string id;
  bool valid = false;
  std::string reason;                        ///< invalid slots: why they were frozen invalid
  std::map<std::string, CellOutcome> cells;  ///< valid: every dev cell
  double iid = 0, c = 0, e = 0, ood = 0;     ///< group successes (equal cell weights), ood = (c + e) / 2
  double latency_ms = 0;
  int64_t parameters = 0;

  /// From an evaluator's result; throws appl::Error when a dev cell is missing.
  static ModelFeedback FromDev(const std::string& id, const DevResult& r);
  static ModelFeedback Invalid(const std::string& id, const std::string& reason);
  /// {id, valid, cells {cell: {successes, episodes, rate}}, iid, c, e, ood, latency_ms,
  /// parameters}, or {id, valid: false, reason}.
  nlohmann::json ToJson() const;
};

/// One candidate slot in the session's summary.
struct CandidateSummary {
  std::string status;  ///< "draft", "submitted" or "invalid"
  int version = 0;
  bool compiled = false;
  int checks_used = 0, checks_left = 0;
  std::optional<std::string> prior_sha256, design_sha256;  ///< once files are written
  std::optional<std::string> program_sha256;                ///< once a version compiled
  std::string reason;                                       ///< invalid: why
  bool frozen = false;
  nlohmann::json ToJson() const;
};

/// The session's outcome and state (what session.json holds).
struct SessionSummary {
  std::string task;
  int n = 0;
  std::string designer;
  std::string data_sha256;
  std::vector<std::string> demos;                      ///< the ids of D_N
  SessionPhase phase = SessionPhase::kInitial;
  std::map<std::string, CandidateSummary> candidates;  ///< written slots only
  std::map<std::string, ModelFeedback> feedback;       ///< B0, B1, A1..A4 as delivered
  std::map<std::string, SelectionRecord> selections;   ///< "q3", "q4"
  int calls = 0;

  bool complete() const { return phase == SessionPhase::kComplete; }
  /// The selection recorded for `slot`, or nullptr.
  const SelectionRecord* selection(const std::string& slot) const;
  nlohmann::json ToJson() const;
};

/// Token and money cost of one call (zero for designers that are not language models).
struct CallCost {
  int64_t input_tokens = 0;
  int64_t output_tokens = 0;
  double usd = 0;
  nlohmann::json ToJson() const;
  static CallCost FromJson(const nlohmann::json& j);
};

class DesignSession {
 public:
  /// Loads D_N (the first n episodes of the file) and the baselines, creates out_dir and
  /// writes the transcript header.  Throws appl::Error naming the option at fault (unknown
  /// task, n not in {2, 5, 10, 20}, a file holding fewer than n demonstrations or another
  /// task's, missing baselines, an existing session in out_dir).
  explicit DesignSession(SessionOptions options);
  ~DesignSession();
  DesignSession(const DesignSession&) = delete;
  DesignSession& operator=(const DesignSession&) = delete;

  /// Runs one tool call, appends it to the transcript and rewrites session.json.  Never
  /// throws for a bad call: refusals are results (ToolResult::error names field, value
  /// and rule) and leave the session's state unchanged.
  ToolResult Call(const std::string& tool, const nlohmann::json& args, const CallCost& cost = {});

  /// The tools a designer is shown: [{name, description, schema}, ...].
  nlohmann::json DescribeTools() const;
  const Toolbox& toolbox() const;

  /// PhaseName(current_phase()): "initial", "awaiting-feedback", "revision",
  /// "awaiting-a4-feedback", "final" or "complete" (docs/agent.md).
  std::string phase() const;
  SessionPhase current_phase() const;
  /// The session's state and outcome.
  SessionSummary Summary() const;
  /// Summary().ToJson(): the session's state as written to session.json.
  nlohmann::json StateJson() const;
  const SessionOptions& options() const;
  std::filesystem::path transcript_path() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

/// One result that differed on replay.
struct ReplayMismatch {
  int seq = 0;
  std::string tool;
  nlohmann::json recorded, replayed;
};

struct ReplayReport {
  int calls = 0;
  std::vector<ReplayMismatch> mismatches;
  bool ok() const { return mismatches.empty(); }
};

/// Re-executes every call of `transcript` against `fresh` (a new session over the same
/// task, n, data and evaluator) and compares each result with the recorded one.  Throws
/// appl::Error when the transcript is unreadable or its header names another task, n or
/// data hash.
ReplayReport ReplayTranscript(const std::filesystem::path& transcript, DesignSession& fresh);

}  // namespace appl::agent
