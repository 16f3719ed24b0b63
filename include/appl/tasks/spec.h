// The immutable description every task of both suites shares (TaskSpec): its observation
// and action schemas, the named metrics and predicates written after every control step,
// the episode cap and the control rate.  Suite-specific descriptions extend it
// (single-skill: TaskInfo in single_skill.h; long-horizon: LongHorizonInfo in
// panda/task.h), so code that drives *a* task reads only this.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "appl/core/schema.h"

namespace appl::tasks {

/// The two task suites.
enum class Suite {
  kSingleSkill,  ///< Exp. 1: the mocap-driven gripper, (dx, dy, dz, g) actions
  kLongHorizon,  ///< Exp. 2: the Panda arm, TCP-pose actions through the shared IK
};
/// "single-skill" / "long-horizon" (the names demonstration files store).
std::string_view SuiteName(Suite suite);
/// Parses a suite name; throws appl::Error naming the value and the known names.
Suite ParseSuite(std::string_view name);

/// A named scalar measured after every control step (success sub-measures, progress).
struct MetricSpec {
  std::string name;     ///< e.g. "drawer_progress"
  std::string unit;     ///< "m", "1", "bool", ...
  std::string meaning;  ///< one sentence
};

/// A named boolean sub-goal evaluated after every control step (e.g. "drawer_open").
struct PredicateSpec {
  std::string name;     ///< lower_snake_case, unique within the task
  std::string meaning;  ///< one sentence, with the thresholds it uses
};

/// Everything fixed about a task that does not depend on its suite.
struct TaskSpec {
  std::string name;          ///< e.g. "drawer-open", "drawer-exchange"
  Suite suite = Suite::kSingleSkill;
  std::string summary;       ///< one paragraph: scene and goal
  std::string success_rule;  ///< the success predicate in words
  ObservationSchema schema;  ///< the observation, in order
  /// The action a controller returns (Controller::Act), as a schema.  Points to a schema
  /// with static storage (SingleSkillActionSchema, panda::PandaActionSchema).
  const ObservationSchema* action_schema = nullptr;
  /// The native command the simulator receives (Env::StepCommand).  Equal to
  /// action_schema where the suite applies actions directly (single-skill); the joint
  /// targets and gripper command the IK produces otherwise (long-horizon).
  const ObservationSchema* command_schema = nullptr;
  /// One name per action component (action_schema order), e.g. "dx" or "tcp_x".
  std::vector<std::string> action_names;
  /// One paragraph on what an action does (for agents and documentation).
  std::string action_description;
  /// Bounds of each action component (action_schema order), ±infinity where there are
  /// none.  Controllers that produce continuous actions (learned policies) clamp to them.
  std::vector<double> action_low, action_high;
  double control_hz = 0;  ///< control steps per second
  std::vector<MetricSpec> metrics;
  /// Named sub-goals; always ends with "success" (the task's success predicate).
  std::vector<PredicateSpec> predicates;
  int max_steps = 0;  ///< episode cap in control steps

  /// Index of a metric / predicate by name; throws appl::Error naming the task, the value
  /// and the known names.
  int MetricIndex(std::string_view name) const;
  int PredicateIndex(std::string_view name) const;
  /// Whether actions are applied as they are (action and command schemas are the same).
  bool actions_are_commands() const { return action_schema == command_schema; }
};

}  // namespace appl::tasks
