// The frozen selection rule of Exp. 1, as a pure function.
//
//   score = 0.5 · dev_C + 0.5 · dev_E     (each split's success weights its cells equally)
//   highest score wins (scores within 1e-12 are a tie);
//   among the tied, the lower inference latency wins, where every latency within
//   kLatencyTolerance of the fastest tied candidate's counts as equal;
//   among those, fewer parameters win, then the smaller candidate id ("A1" < "A2").
//   Invalid candidates are ineligible; with none eligible the selection is null.
//
// Why a tolerance (docs/agent.md, "Development feedback and selection"): the candidates of
// one condition share the recipe, so their true inference costs differ by a few percent,
// while a measured latency moves by a factor of two with machine load and CPU.  Within the
// tolerance the parameter count, which is exact, decides.
//
// IID success is never part of the score and test results are never an input.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::agent {

/// Successes and episodes of one evaluation cell.
struct CellOutcome {
  int successes = 0;
  int episodes = 0;
  double rate() const { return episodes > 0 ? static_cast<double>(successes) / episodes : 0.0; }
};

/// Success of one group ("iid", "c" or "e") with equal cell weights: the mean over the
/// group's cells of each cell's rate.  Throws appl::Error naming the cell when one of the
/// group's cells is missing or has no episodes, or when a cell name is unknown.
double GroupSuccess(const std::map<std::string, CellOutcome>& cells, const std::string& group);

/// What the rule sees of one candidate.
struct SelectionEntry {
  std::string id;            ///< "A1" .. "A4"
  bool valid = true;         ///< false: submitted invalid (never trained)
  double dev_c = 0;          ///< development success on C cells, in [0, 1]
  double dev_e = 0;          ///< development success on E cells, in [0, 1]
  double latency_ms = 0;     ///< measured inference latency of one policy call
  int64_t parameters = 0;    ///< learned parameters of the complete system

  double score() const { return 0.5 * dev_c + 0.5 * dev_e; }
};

/// Scores closer than this are a tie (they are means of small counts, so a real
/// difference is far larger).
inline constexpr double kScoreTieTolerance = 1e-12;

/// Relative latency tolerance: among the candidates tied on score, a latency at most
/// (1 + kLatencyTolerance) × the fastest one's counts as equal to it.  2.0 (a factor of 3)
/// exceeds the largest spread measured between models of one architecture (a factor of
/// 2.12, the same two models on one loaded machine; docs/agent.md).
inline constexpr double kLatencyTolerance = 2.0;

/// The version of the rule recorded with every explanation.  1: exact latency comparison
/// (records written before the tolerance; they carry no version field); 2: the tolerance.
inline constexpr int kSelectionRuleVersion = 2;

/// One candidate as the rule judged it.
struct CandidateVerdict {
  SelectionEntry entry;
  bool eligible = false;
  bool score_tied = false;    ///< its score ties the best eligible score
  bool latency_tied = false;  ///< ... and its latency is within the tolerance of the fastest of those
};

/// The rule's outcome and its reasons.
struct SelectionDecision {
  int version = kSelectionRuleVersion;
  double latency_tolerance = kLatencyTolerance;
  std::optional<std::string> selected;  ///< nullopt: no candidate is eligible
  /// "score" (the only best score), "latency" (the only candidate within the tolerance of
  /// the fastest tied one), "parameters" (latencies tied within the tolerance, the fewest
  /// parameters), "id" (parameters tied too), "only-eligible" or "none".
  std::string decided_by = "none";
  std::string decision;                  ///< one sentence saying the same with the numbers
  std::vector<std::string> score_tied;   ///< ids, sorted
  std::vector<std::string> latency_tied; ///< ids, sorted
  std::vector<CandidateVerdict> candidates;  ///< in the order given

  /// {version, latency_tolerance, selected, decided_by, decision, score_tied, latency_tied,
  ///  candidates: [{id, eligible, valid, score (null when ineligible), dev_c, dev_e,
  ///  latency_ms, parameters, score_tied, latency_tied}]}
  nlohmann::json ToJson() const;
  /// Reads what ToJson writes (rule version 2).  Throws appl::Error naming the field.
  static SelectionDecision FromJson(const nlohmann::json& j);
};

/// Applies the rule.  Entries that are invalid or whose score, latency or parameter count
/// is not finite / negative are ineligible.  The result does not depend on the order of
/// the entries.
SelectionDecision DecideSelection(const std::vector<SelectionEntry>& entries);

/// The selected id, or nullopt when no entry is eligible (DecideSelection(...).selected).
std::optional<std::string> SelectCandidate(const std::vector<SelectionEntry>& entries);

/// DecideSelection(entries).ToJson().
nlohmann::json ExplainSelection(const std::vector<SelectionEntry>& entries);

/// The rule's inputs as recorded in an explanation's "candidates" (what ExplainSelection
/// writes, in any rule version), so that a recorded selection can be recomputed.
/// Throws appl::Error naming the entry and field when one is missing.
std::vector<SelectionEntry> EntriesFromExplanation(const nlohmann::json& explanation);

/// One line for people: the rule as the session states it to a designer.
std::string SelectionRuleText();

/// A selection recorded earlier under another rule version, kept when it is re-derived.
struct PreviousSelection {
  int rule_version = 1;
  std::optional<std::string> candidate;
  std::string decided_by;
  std::string rationale;
};

/// A recorded selection (session.json's and condition.json's `selections/<slot>`).
struct SelectionRecord {
  std::optional<std::string> candidate;  ///< the rule's choice (nullopt: null)
  std::string rationale;
  SelectionDecision rule;
  std::optional<PreviousSelection> previous;  ///< set when re-derived from an older record

  /// {candidate, rationale, rule[, previous {rule_version, candidate, decided_by, rationale}]}
  nlohmann::json ToJson() const;
  /// Reads a record of the current rule version; throws appl::Error naming the field.
  static SelectionRecord FromJson(const nlohmann::json& j);
};

}  // namespace appl::agent
