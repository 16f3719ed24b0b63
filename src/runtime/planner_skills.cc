#include "appl/runtime/planner_skills.h"

#include <algorithm>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::runtime {

using nlohmann::json;

namespace {

class FixedGoalPlanner final : public exec::CallablePolicy {
 public:
  FixedGoalPlanner(const tasks::Task& task, std::string name, std::vector<std::string> goal)
      : task_(task), name_(std::move(name)), goal_(std::move(goal)) {
    (void)task_.MakeScripted(goal_);  // refuse a goal the planner cannot pursue now, not at the first call
  }
  const std::string& name() const override { return name_; }
  const json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const json&, const tasks::Env&) const override {
    return task_.MakeScripted(goal_);
  }

 private:
  const tasks::Task& task_;
  std::string name_;
  std::vector<std::string> goal_;
  json schema_ = {{"type", "object"},
                  {"additionalProperties", false},
                  {"description", "the reference planner policy takes no call arguments"}};
};

bool Pursued(const tasks::Task& task, const std::string& p) {
  try {
    (void)task.MakeScripted({p});
    return true;
  } catch (const Error&) {
    return false;
  }
}

}  // namespace

std::vector<std::string> PlannerGoalOf(const tasks::Task& task, const CatalogueSkill& skill) {
  std::vector<std::string> goal;
  for (const auto& p : skill.criterion)
    if (p != "success" && Pursued(task, p)) goal.push_back(p);
  if (goal.empty() && std::find(skill.criterion.begin(), skill.criterion.end(), "success") != skill.criterion.end())
    goal.push_back("success");
  APPL_CHECK(!goal.empty(), "skill '", skill.name, "': the ", task.name(), " planner pursues none of its criterion {",
             Join(skill.criterion, ", "), "}");
  return goal;
}

std::unique_ptr<exec::CallablePolicy> MakeFixedGoalPlanner(const tasks::Task& task, std::string name,
                                                           std::vector<std::string> goal) {
  return std::make_unique<FixedGoalPlanner>(task, std::move(name), std::move(goal));
}

PlannerSkills MakePlannerSkills(const tasks::Task& task, Catalogue skills) {
  PlannerSkills out;
  for (auto& s : skills.skills) {
    CataloguePolicy p;
    p.name = s.name + ".planner";
    p.prior = "planner";
    p.description = "the task's scripted planner pursuing {" + Join(PlannerGoalOf(task, s), ", ") + "} (a reference, not a trained policy)";
    p.args_schema = {{"type", "object"}, {"additionalProperties", false}};
    out.policies.Add(MakeFixedGoalPlanner(task, p.name, PlannerGoalOf(task, s)));
    s.policies = {p};
  }
  out.catalogue = std::move(skills);
  return out;
}

}  // namespace appl::runtime
