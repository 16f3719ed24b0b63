// The temporary task -> facts mapping (see task_facts.h).
#include "task_facts.h"

#include "appl/core/strings.h"
#include "appl/tasks/gripper.h"

namespace appl::agent {

TaskFacts FactsOf(const tasks::SingleSkillTask& task) {
  (void)task;  // every single-skill task drives the same gripper (tasks/gripper.h)
  using G = tasks::GripperSpec;
  TaskFacts f;
  f.control_hz = 1.0 / G::kControlDt;
  f.action_description = "(dx, dy, dz, g) in [-1, 1]^4: the gripper's mocap target moves by up to " +
                         FormatFixed(100.0 * G::kStepScale, 0) +
                         " cm per axis per step with fixed orientation; g > 0 closes the fingers, g < 0 opens them";
  f.action_schema = &tasks::SingleSkillActionSchema();
  return f;
}

}  // namespace appl::agent
