// Tasks: the immutable description of a manipulation task (Task) and the per-scene
// binding that reads observations and judges success (TaskInstance).  An Env (env.h)
// combines one Task with one Layout.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "appl/core/schema.h"
#include "appl/sim/model.h"
#include "appl/tasks/layout.h"

namespace appl::tasks {

/// A native command of the single-skill suite: (dx, dy, dz, g) in [-1, 1]^4.
/// dx..dz move the gripper by up to 1 cm per control step; g > 0 closes, g < 0 opens.
using Action = std::array<double, 4>;

/// A named scalar measured after every control step (success sub-measures, progress).
struct MetricSpec {
  std::string name;     ///< e.g. "drawer_progress"
  std::string unit;     ///< "m", "1", "bool", ...
  std::string meaning;  ///< one sentence
};

/// Everything fixed about a task.
struct TaskInfo {
  std::string name;          ///< e.g. "drawer-open"
  std::string native_id;     ///< the Meta-World task it adapts, e.g. "drawer-open-v3"
  std::string summary;       ///< one paragraph: scene, goal
  std::string success_rule;  ///< the success predicate in words
  std::array<FactorSpec, 2> factors;
  ObservationSchema schema;
  std::vector<MetricSpec> metrics;  ///< always ends with "success"
  int max_steps = 500;              ///< episode cap in control steps
  /// Index of a metric by name; throws appl::Error listing the known metrics.
  int MetricIndex(const std::string& name) const;
};

/// Per-scene binding of a task: ids resolved in the compiled model, episode memory
/// (hold counters, initial positions).  Owned by an Env.
class TaskInstance {
 public:
  virtual ~TaskInstance() = default;

  /// The 14 object values of the current observation block:
  /// object-1 position (3), quaternion (4), object-2 position (3), quaternion (4).
  virtual void ObjectSlots(const mjData* d, double* out) const = 0;
  /// Goal position, world frame (3).
  virtual Eigen::Vector3d Goal() const = 0;
  /// Task-specific fields after the goal (schema order); may be empty.
  virtual void Extras(const mjData* d, double* out) const = 0;

  /// Adjusts the initial state after mj_resetData (e.g. joint positions that differ from
  /// the model's qpos0).  Default: nothing.
  virtual void Initialize(const mjModel* m, mjData* d) const {}

  /// Called after the initial state is set (positions computed): records initial values.
  virtual void ResetEpisode(const mjData* d) = 0;
  /// Called after every control step (positions and contacts computed).  Updates episode
  /// memory, writes the metric values in TaskInfo::metrics order (the last one is
  /// "success") and returns whether the success predicate holds now.
  virtual bool Evaluate(const mjData* d, double* metrics) = 0;
};

/// A controller chooses the next action from an environment: scripted experts (which may
/// read privileged simulator state) and, later, learned policies.
class Env;
class Controller {
 public:
  virtual ~Controller() = default;
  /// Called once after Env::Reset, before the first Act.
  virtual void Reset(const Env& env) = 0;
  virtual Action Act(const Env& env) = 0;
};

/// An immutable task description; one instance per task (see registry.h).
class Task {
 public:
  virtual ~Task() = default;
  virtual const TaskInfo& info() const = 0;
  const std::string& name() const { return info().name; }

  /// MJCF of the scene for a layout (static geometry at the sampled positions).
  virtual std::string BuildScene(const Layout& layout) const = 0;
  /// Binds to a model compiled from BuildScene(layout).
  virtual std::unique_ptr<TaskInstance> Bind(const sim::Model& model,
                                             const Layout& layout) const = 0;
  /// The task's scripted expert.
  virtual std::unique_ptr<Controller> MakeExpert() const = 0;

  /// The layouts of a split (see layout.h).
  std::vector<Layout> Layouts(std::string_view split) const {
    return SplitLayouts(name(), info().factors, split);
  }
};

/// Builds the single-skill observation schema shared by the six tasks (Meta-World's
/// layout with names):
///   hand_pos, gripper_aperture, <obj1>_pos, <obj1>_quat, <obj2>_pos, <obj2>_quat,
///   prev_ + each of those, goal_pos, then `extras`.
/// `obj1`/`obj2` give the slot names and meanings.
struct ObjectSlot {
  std::string name;
  std::string meaning;
};
ObservationSchema SingleSkillSchema(const std::string& task, const ObjectSlot& obj1,
                                    const ObjectSlot& obj2, const std::string& goal_meaning,
                                    std::vector<FieldSpec> extras);

/// The single-skill action (dx, dy, dz, g) described as a schema, so prior programs can
/// name and transform its parts: `move` (3, a world-frame displacement of the mocap
/// target, 0.01 m per unit) and `grip` (1).
const ObservationSchema& SingleSkillActionSchema();

}  // namespace appl::tasks
