// The task registry: every task APPL knows, by name, and each suite's tasks.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "appl/tasks/panda/task.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/task.h"

namespace appl::tasks {

/// All tasks of both suites, in a fixed order (the single-skill suite first).
const std::vector<const Task*>& AllTasks();
/// Names of all tasks (of one suite), in AllTasks() order.
std::vector<std::string> TaskNames();
std::vector<std::string> TaskNames(Suite suite);
/// The task named `name`; throws appl::Error listing the known tasks.
const Task& FindTask(std::string_view name);

/// The single-skill suite (Exp. 1), in a fixed order.
const std::vector<const SingleSkillTask*>& SingleSkillTasks();
/// The single-skill task named `name`; throws appl::Error listing the suite's tasks.
const SingleSkillTask& FindSingleSkillTask(std::string_view name);

}  // namespace appl::tasks

namespace appl::tasks::panda {

/// The long-horizon suite (Exp. 2), in a fixed order.
const std::vector<const LongHorizonTask*>& LongHorizonTasks();
/// Names of the long-horizon tasks, in LongHorizonTasks() order.
std::vector<std::string> LongHorizonTaskNames();
/// The long-horizon task named `name`; throws appl::Error listing the suite's tasks.
const LongHorizonTask& FindLongHorizonTask(std::string_view name);

}  // namespace appl::tasks::panda
