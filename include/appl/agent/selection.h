// The frozen selection rule of Exp. 1, as a pure function.
//
//   score = 0.5 · dev_C + 0.5 · dev_E     (each split's success weights its cells equally)
//   highest score wins; ties (scores within 1e-12) go to the lower inference latency,
//   then to fewer parameters, then to the smaller candidate id ("A1" < "A2").
//   Invalid candidates are ineligible; with none eligible the selection is null.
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
  double latency_ms = 0;     ///< inference latency of one policy call
  int64_t parameters = 0;    ///< learned parameters of the complete system

  double score() const { return 0.5 * dev_c + 0.5 * dev_e; }
};

/// Scores closer than this are a tie (they are means of small counts, so a real
/// difference is far larger).
inline constexpr double kScoreTieTolerance = 1e-12;

/// The selected id, or nullopt when no entry is eligible.  Entries that are invalid or
/// whose score, latency or parameter count is not finite / negative are ineligible.
std::optional<std::string> SelectCandidate(const std::vector<SelectionEntry>& entries);

/// Why the rule chose what it chose: every entry with its score and eligibility, and the
/// deciding criterion ("score", "latency", "parameters", "id", "only-eligible", "none").
nlohmann::json ExplainSelection(const std::vector<SelectionEntry>& entries);

}  // namespace appl::agent
