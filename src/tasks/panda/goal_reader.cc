#include "goal_reader.h"

namespace appl::tasks::panda {

GoalReader::GoalReader(const LongHorizonInfo& info, const std::vector<std::string>& goal)
    : task_(info.name), goal_(goal) {
  for (const auto& g : goal_) joined_ += (joined_.empty() ? "" : ", ") + g;
  joined_ = "{" + joined_ + "}";
  APPL_CHECK(!goal_.empty(), task_, " planner: the goal needs at least one predicate");
  for (const auto& g : goal_) {
    try {
      info.PredicateIndex(g);
    } catch (const Error& e) {
      throw Error(task_ + " planner: unknown goal predicate '" + g + "': " + e.what());
    }
  }
}

void GoalReader::Apply(const std::vector<Rule>& rules) const {
  for (const auto& g : goal_) {
    const Rule* rule = nullptr;
    for (const auto& r : rules)
      if (r.predicate == g) rule = &r;
    if (!rule) {
      std::string pursued;
      for (const auto& r : rules) pursued += (pursued.empty() ? "" : ", ") + r.predicate;
      throw Error(task_ + " planner: cannot pursue goal predicate '" + g +
                  "': it is not pursued as a goal (the planner pursues " + pursued + ")");
    }
    rule->apply(g);
  }
}

}  // namespace appl::tasks::panda
