// An Exp. 1 condition's record (condition.json) across its versions.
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

#include <nlohmann/json.hpp>

namespace appl::eval {

inline constexpr const char* kConditionFormat = "appl-exp1-condition";
inline constexpr int kConditionVersion = 2;

/// Returns `record` as a current-version record: a version-2 record unchanged; a version-1
/// record (or one without a version) with q3 and q4 re-derived under the current rule
/// where its selections hold the rule's inputs.  Each re-derived selection keeps the
/// recorded one under `previous` {rule_version, candidate, decided_by, rationale}.  Throws
/// appl::Error for a record of another format or a newer version.
nlohmann::json UpgradeConditionRecord(nlohmann::json record);

}  // namespace appl::eval
