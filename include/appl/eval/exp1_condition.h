// An Exp. 1 condition's record (condition.json) as a typed struct, across its versions.
//
//   version 1   selections made with the exact latency comparison (selection rule 1); no
//               machine recorded
//   version 2   selections made with selection rule 2 (the latency tolerance,
//               agent/selection.h); `machine` of the process that wrote the record, and
//               per model `machine` {dev, test} of the processes that measured it
//
// A version-1 record is read by re-deriving its q3 and q4 from the rule inputs it
// recorded (every candidate's dev C and E, latency and parameters), so no model is
// retrained.  For the embedded designer this is what a rerun would record: its A4 is
// derived from the dev scores alone, never from q3.  A language-model designer saw the
// old q3 before writing A4; the re-derived selection is then the new rule over the same
// candidates, which a rerun might not have produced.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/machine.h"
#include "appl/agent/selection.h"

namespace appl::eval {

inline constexpr const char* kConditionFormat = "appl-exp1-condition";
inline constexpr int kConditionVersion = 2;

/// One test episode of a model (tests/<key>.json's episodes).
struct Exp1TestEpisode {
  int index = 0;             ///< within the split
  std::string cell;
  uint64_t seed = 0;         ///< the layout's
  bool success = false;
  int success_step = -1;
  int steps = 0;
  int warnings = 0;
};

/// A model's test rollouts: the `test` of a condition's model, and the core of
/// tests/<key>.json.
struct Exp1TestRecord {
  std::string key;
  std::map<std::string, agent::CellOutcome> cells;
  std::vector<Exp1TestEpisode> episodes;  ///< in the split's order

  /// {key, cells {cell: {successes, episodes}}, episodes [{index, cell, seed, success,
  /// success_step, steps, warnings}]}
  nlohmann::json ToJson() const;
  /// Reads what ToJson writes; key, cells, seeds and warnings may be absent (hand-made
  /// records).  Throws appl::Error naming `where` and the field.
  static Exp1TestRecord FromJson(const nlohmann::json& j, const std::string& where);
};

/// One model of a condition (B0, B1, A1..A4).
struct Exp1ModelRecord {
  std::string id;
  std::optional<std::string> family;  ///< "baseline" for B0/B1; nullopt when the designer did not say
  std::string title;
  std::optional<std::string> status;  ///< candidates only: the slot's status in the session
  bool valid = false;                 ///< trained (false: submitted invalid or never written)
  // Trained models only.
  std::string program_sha256, training_key, package;
  int64_t parameters = 0;
  double latency_ms = 0;
  std::map<std::string, agent::CellOutcome> dev;
  Exp1TestRecord test;
  std::optional<agent::MachineInfo> dev_machine, test_machine;  ///< nullopt where not recorded
};

struct Exp1Work {
  double seconds = 0;  ///< wall time of the run that did the condition's work
  int trainings = 0, dev_evaluations = 0, test_evaluations = 0;
};

struct Exp1ConditionRecord {
  std::string task;
  int n = 0;
  std::string demos, data_sha256, designer, session;
  std::optional<agent::MachineInfo> machine;                  ///< the process that wrote the record
  std::map<std::string, std::optional<std::string>> systems;  ///< B0, B1, q1, q3, q4 -> model id or null
  std::map<std::string, agent::SelectionRecord> selections;   ///< q3, q4 (absent in hand-made records)
  std::map<std::string, Exp1ModelRecord> models;
  int refusals = 0;                                           ///< designer_report.refusals
  nlohmann::json designer_extra = nlohmann::json::object();   ///< designer_report.extra (backend-specific)
  Exp1Work work;

  /// The trained model a system points to, or nullptr (a null selection, or an invalid model).
  const Exp1ModelRecord* SystemModel(const std::string& system) const;
  /// The distinct machines that measured the condition (the record's, every model's dev and
  /// test), in that order.
  std::vector<agent::MachineInfo> Machines() const;

  /// condition.json, version 2.
  nlohmann::json ToJson() const;
  /// Reads version 1 (re-deriving q3 and q4, keeping the recorded choice under
  /// `previous`) and version 2.  Fields a hand-made record may omit (demos, hashes,
  /// machines, selections, designer_report, per-episode seeds and warnings) default to
  /// empty.  Throws appl::Error naming the condition and the field for another format, a
  /// newer version, or a missing or mistyped required field.
  static Exp1ConditionRecord FromJson(const nlohmann::json& j);
};

}  // namespace appl::eval
