// The single-skill suite (Exp. 1): its task description (TaskInfo, SingleSkillTask), the
// per-scene binding that reads observations and judges success (TaskInstance), its
// action, its env (SingleSkillEnv: one task in one Layout, the mocap-driven gripper) and
// the controller type of its scripted experts.
#pragma once

#include <array>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "appl/core/schema.h"
#include "appl/sim/model.h"
#include "appl/tasks/env.h"
#include "appl/tasks/gripper.h"
#include "appl/tasks/layout.h"
#include "appl/tasks/task.h"

namespace appl::tasks {

/// The action (gripper.h) as a flat vector, and back (appl::Error unless it has 4 values).
std::vector<double> ToVector(const Action& a);
Action ActionFromVector(const std::vector<double>& v);

/// Everything fixed about a single-skill task: the common TaskSpec (filled in by
/// SingleSkillInfo: the suite, the action as both action and command, the control rate,
/// predicates {"success"}) and the suite's layout model.  Its metrics always end with
/// "success".
struct TaskInfo : TaskSpec {
  std::string native_id;  ///< the Meta-World task it adapts, e.g. "drawer-open-v3"
  std::array<FactorSpec, 2> factors;
};

/// Per-scene binding of a task: ids resolved in the compiled model, episode memory
/// (hold counters, initial positions).  Owned by a SingleSkillEnv.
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

class SingleSkillEnv;
/// The controller type of the single-skill suite (its scripted experts).
using SingleSkillController = TypedController<SingleSkillEnv, Action, &ToVector>;
extern template class TypedController<SingleSkillEnv, Action, &ToVector>;

/// An immutable single-skill task; one static instance per task (see registry.h).
class SingleSkillTask : public Task {
 public:
  virtual const TaskInfo& info() const = 0;
  const TaskSpec& spec() const final { return info(); }

  /// MJCF of the scene for a layout (static geometry at the sampled positions).
  virtual std::string BuildScene(const Layout& layout) const = 0;
  /// Binds to a model compiled from BuildScene(layout).
  virtual std::unique_ptr<TaskInstance> Bind(const sim::Model& model,
                                             const Layout& layout) const = 0;
  /// The task's scripted expert.
  virtual std::unique_ptr<SingleSkillController> MakeExpert() const = 0;

  /// The layouts of a split (see layout.h).
  std::vector<Layout> Layouts(std::string_view split) const {
    return SplitLayouts(name(), info().factors, split);
  }

  // Task
  std::unique_ptr<Env> MakeEnv(const nlohmann::json& layout) const final;
  /// The expert; goal must be {"success"}.
  std::unique_ptr<Controller> MakeScripted(const std::vector<std::string>& goal) const final;
  std::vector<nlohmann::json> DemoLayoutJson(int n) const final;
  /// native_id and the gripper's frame skip.
  nlohmann::json SimulatorSettings() const final;
};

/// One single-skill task in one layout: the mocap gripper applies (dx, dy, dz, g), and
/// the observation carries a previous-step block.
class SingleSkillEnv final : public Env {
 public:
  /// The suite's name in errors (TypedController).
  static constexpr const char* kKind = "single-skill";

  /// Validates the layout against the task's factor intervals, builds and compiles the
  /// scene, and resets.  Throws appl::Error for a bad layout.
  SingleSkillEnv(const SingleSkillTask& task, const Layout& layout);
  ~SingleSkillEnv() override;

  const TaskSpec& spec() const override { return task_.info(); }
  const SingleSkillTask& task() const { return task_; }
  const Layout& layout() const { return layout_; }
  const GripperBinding& gripper() const { return *gripper_; }

  /// Back to the layout's initial state.  success() then describes the initial state;
  /// success_step() is -1 even where it holds (success counts from the first step).
  void Reset() override;
  /// One control step: the action is clipped to [-1, 1]^4, then kFrameSkip physics steps
  /// run, then observation, metrics and success are updated.
  void Step(const Action& action);
  void Step(const std::vector<double>& action) override { Step(ActionFromVector(action)); }
  /// A literal action, e.g. Step({0, 0, 1, -1}) (appl::Error unless it has 4 values).
  void Step(std::initializer_list<double> action) { Step(std::vector<double>(action)); }
  /// Actions are the native commands: the same as Step.
  void StepCommand(const std::vector<double>& command) override { Step(command); }
  /// SetState restores the simulator only: the episode bookkeeping (step count, hold
  /// counters) and the observation's previous-step block are re-initialized as at a
  /// reset.  Metrics and success() then describe the restored state (a hold rule counts
  /// from zero again).
  void SetState(const std::vector<double>& state) override;

  std::string layout_id() const override { return layout_.Id(); }
  nlohmann::json layout_json() const override { return layout_.ToJson(); }

 private:
  void RefreshDerived();    // positions + contacts of the current state
  void StartEpisode();      // bookkeeping of a reset or restored state
  void ObserveCurrent(double* block18) const;
  void AssembleObservation();
  void Judge();             // metrics, the success predicate

  const SingleSkillTask& task_;
  Layout layout_;
  std::unique_ptr<GripperBinding> gripper_;
  std::unique_ptr<TaskInstance> instance_;
  std::vector<double> initial_state_;
  std::vector<double> prev_block_;  // 18 values of the previous step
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

/// A TaskInfo with the suite's common settings filled in: suite, action and command
/// schemas (SingleSkillActionSchema), the action description, the gripper's 80 Hz control
/// rate, predicates {"success"} and the 500-step cap.  The task fills in
/// the rest.
TaskInfo SingleSkillInfo();

}  // namespace appl::tasks
