// The task registry: every task APPL knows, by name.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "appl/tasks/task.h"

namespace appl::tasks {

/// All registered tasks, in a fixed order (the single-skill suite first).
const std::vector<const Task*>& AllTasks();
/// Names of all tasks, in AllTasks() order.
std::vector<std::string> TaskNames();
/// The task named `name`; throws appl::Error listing the known tasks.
const Task& FindTask(std::string_view name);

}  // namespace appl::tasks
