// Reading condition records of every version (see exp1_condition.h).
#include "appl/eval/exp1_condition.h"

#include <string>

#include "appl/agent/selection.h"
#include "appl/core/error.h"

namespace appl::eval {
using nlohmann::json;

json UpgradeConditionRecord(json record) {
  APPL_CHECK(record.is_object(), "condition record: expected an object");
  const std::string format = record.value("format", kConditionFormat);
  APPL_CHECK(format == kConditionFormat, "condition record: format '", format, "', expected '", kConditionFormat, "'");
  const int version = record.value("version", 1);
  APPL_CHECK(version >= 1 && version <= kConditionVersion, "condition record: version ", version,
             " (this build reads 1..", kConditionVersion, ")");
  if (version == kConditionVersion) return record;

  const std::string where = "condition " + record.value("task", std::string("?")) + " N=" +
                            std::to_string(record.value("n", 0));
  if (record.contains("selections") && record.at("selections").is_object()) {
    json& selections = record.at("selections");
    for (const char* slot : {"q3", "q4"}) {
      if (!selections.contains(slot) || !selections.at(slot).contains("rule")) continue;
      const json old = selections.at(slot);
      std::vector<agent::SelectionEntry> entries;
      try {
        entries = agent::EntriesFromExplanation(old.at("rule"));
      } catch (const Error& e) {
        throw Error(where + ", selections/" + slot + "/rule: " + e.what());
      }
      const json why = agent::ExplainSelection(entries);
      selections[slot] = {
          {"candidate", why.at("selected")},
          {"rationale", "re-derived from the recorded dev results under selection rule " +
                            std::to_string(agent::kSelectionRuleVersion) + " (decided by " +
                            why.at("decided_by").get<std::string>() + ")"},
          {"rule", why},
          {"previous",
           {{"rule_version", old.at("rule").value("version", 1)},
            {"candidate", old.value("candidate", json(nullptr))},
            {"decided_by", old.at("rule").value("decided_by", json(nullptr))},
            {"rationale", old.value("rationale", json(nullptr))}}}};
      if (record.contains("systems")) record["systems"][slot] = why.at("selected");
    }
  }
  if (!record.contains("machine")) record["machine"] = nullptr;  // not recorded before version 2
  record["version"] = kConditionVersion;
  return record;
}

}  // namespace appl::eval
