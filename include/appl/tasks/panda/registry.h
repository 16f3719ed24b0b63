// The long-horizon task registry: every task of the Panda suite, by name.  Separate from
// the single-skill registry (registry.h), whose tasks have a different action and layout.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "appl/tasks/panda/task.h"

namespace appl::tasks::panda {

/// All long-horizon tasks, in a fixed order.
const std::vector<const LongHorizonTask*>& LongHorizonTasks();
/// Names of all long-horizon tasks, in LongHorizonTasks() order.
std::vector<std::string> LongHorizonTaskNames();
/// The task named `name`; throws appl::Error listing the known tasks.
const LongHorizonTask& FindLongHorizonTask(std::string_view name);

}  // namespace appl::tasks::panda
