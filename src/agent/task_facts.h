// Task facts the design session states to a designer, in one place.
//
// ============================================================================================
// TASK -> FACTS MAPPING (temporary).  tasks::TaskInfo does not carry the control rate, the
// action's description or the action schema yet, so this function derives them from the
// single-skill suite's gripper (tasks/gripper.h) and action schema (tasks/task.h).  When
// TaskInfo gains `control_hz`, `action_description` and `action_schema`, this function
// becomes three reads of task.info() and nothing else in the agent layer changes.
// ============================================================================================
#pragma once

#include <string>

#include "appl/core/schema.h"
#include "appl/tasks/task.h"

namespace appl::agent {

struct TaskFacts {
  double control_hz = 0;                         ///< control steps per second
  std::string action_description;                ///< what one action does, in words
  const ObservationSchema* action_schema = nullptr;  ///< the action as a schema (for programs)
};

/// The facts of `task` (a single-skill task: the only kind a design session runs on).
TaskFacts FactsOf(const tasks::SingleSkillTask& task);

}  // namespace appl::agent
