// Reference skill policies: every skill of a catalogue implemented by the task's scripted
// planner pursuing that skill's exit criterion.  With them the embedded composer can be
// run and checked before any trained policy solves its skill (a composition upper bound:
// what the composer reaches when every skill policy does its part), and they are the
// runtime tests' doubles.  Not a method of Exp. 2.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "appl/exec/policy.h"
#include "appl/runtime/catalogue.h"
#include "appl/tasks/task.h"

namespace appl::runtime {

/// The criterion predicates `task`'s planner pursues as a goal, `success` left out unless
/// it is the only one (a skill's policy does its own part, not the rest of the task).
/// Throws appl::Error when the planner pursues none of them.
std::vector<std::string> PlannerGoalOf(const tasks::Task& task, const CatalogueSkill& skill);

/// The planner pursuing `goal`, called with args {} like a library policy.
std::unique_ptr<exec::CallablePolicy> MakeFixedGoalPlanner(const tasks::Task& task, std::string name,
                                                           std::vector<std::string> goal);

struct PlannerSkills {
  Catalogue catalogue;       ///< the skills, each with one policy "<skill>.planner" (never verified: 0/0)
  exec::PolicySet policies;  ///< those policies
};
/// `skills` (e.g. CatalogueFromSegmentation) with their policies replaced by the planner's.
PlannerSkills MakePlannerSkills(const tasks::Task& task, Catalogue skills);

}  // namespace appl::runtime
