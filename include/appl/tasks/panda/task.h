// The long-horizon suite (Exp. 2): the immutable description of a task
// (LongHorizonInfo, LongHorizonTask: a tasks::Task), its per-scene binding
// (LongHorizonInstance), the layouts it is built from (PandaLayout) and the controller
// type of its planners (PandaController).  A PandaEnv (env.h) combines one task with one
// layout.
//
// Observations start with the robot block (RobotFields: joint positions and velocities,
// finger positions, TCP pose), followed by the task's fields (object poses, articulated
// states, goal positions).  After every control step a task writes named metrics
// (numbers) and named predicates (sub-goals; the last one is "success").
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <mujoco/mujoco.h>
#include <nlohmann/json.hpp>

#include "appl/core/schema.h"
#include "appl/sim/model.h"
#include "appl/tasks/panda/action.h"
#include "appl/tasks/panda/arm.h"
#include "appl/tasks/spec.h"
#include "appl/tasks/task.h"

namespace appl::tasks::panda {

/// One layout variable: an offset (m or rad) of an object from its nominal placement.
/// Demonstrations draw it uniformly from [-half_width, half_width].
struct LayoutVarSpec {
  std::string name;     ///< e.g. "red_dx"
  std::string unit;     ///< "m" or "rad"
  std::string meaning;  ///< one sentence, naming the axis and frame
  double half_width = 0;  ///< b: the demonstrated range is [-b, b]
  /// The manipulated object this variable moves (e.g. "red"); the motion-OOD sampler
  /// pushes one coordinate of every such object out of its range.  "" for variables of
  /// fixtures, which stay in range.
  std::string object;
};

/// Everything fixed about a long-horizon task: the common TaskSpec (its schema is
/// RobotFields() then the task's fields; suite, action and command schemas, control rate
/// and the 5,000-step cap are the suite's, set by the constructor) and the suite's layout
/// model.
struct LongHorizonInfo : TaskSpec {
  LongHorizonInfo();
  std::vector<LayoutVarSpec> layout_vars;
};

/// The robot block every long-horizon observation starts with (23 values):
///   joint_pos (7, rad), joint_vel (7, rad/s), finger_pos (2, m),
///   tcp_pos (3, world point, m), tcp_quat (4, world, w x y z).
std::vector<FieldSpec> RobotFields();
/// Number of values of RobotFields().
inline constexpr int kRobotObsDim = 23;
/// The schema "<task>": RobotFields() followed by `task_fields`.
ObservationSchema LongHorizonSchema(const std::string& task, std::vector<FieldSpec> task_fields);

/// The long-horizon action (the TCP pose a joint command reaches, 10 values) described as
/// a schema for prior programs: tcp_pos (3, world point), tcp_rot (6: the first two
/// columns of the rotation matrix), gripper (1).
const ObservationSchema& PandaActionSchema();
/// The native command (8 values): joint_targets (7, rad, clipped to the joint limits) and
/// gripper (1, in [-1, 1]).
const ObservationSchema& PandaCommandSchema();

/// One initial arrangement of a task: offsets of its objects from the nominal layout, in
/// LongHorizonInfo::layout_vars order.
struct PandaLayout {
  std::string task;             ///< task name
  std::string id;               ///< "nominal", "demo/03", ... (unique within a task)
  uint64_t seed = 0;            ///< seed the offsets were drawn from (0: not drawn)
  std::vector<double> offsets;  ///< one per layout variable (m or rad)

  nlohmann::json ToJson() const;
  /// Throws appl::Error naming a missing or mistyped key.
  static PandaLayout FromJson(const nlohmann::json& j);
};

/// Per-scene binding of a task: ids resolved in the compiled model and episode memory
/// (initial object positions).  Owned by a PandaEnv.
class LongHorizonInstance {
 public:
  virtual ~LongHorizonInstance() = default;

  /// Adjusts the initial state after the robot is placed at rest (e.g. articulations that
  /// start away from qpos0).  Default: nothing.
  virtual void Initialize(const mjModel* m, mjData* d) const {}
  /// Called with the initial (or a restored) state, positions and contacts computed:
  /// records episode memory such as initial object heights.
  virtual void ResetEpisode(const mjData* d) = 0;
  /// Writes the task's observation fields (schema order after the robot block).
  virtual void Observe(const mjData* d, double* out) const = 0;
  /// After every control step (positions and contacts computed): writes the metrics and
  /// the predicates (1 true, 0 false) in LongHorizonInfo order and returns success.
  virtual bool Evaluate(const mjData* d, double* metrics, uint8_t* predicates) = 0;
};

class PandaEnv;
struct CaseSpec;

/// The controller type of the long-horizon suite: planners and policies written against
/// PandaEnv act through PandaAction (TCP pose target + gripper).  Reset is called once
/// after PandaEnv::Reset or SetState, before the first Act; Act once per control step.
using PandaController = TypedController<PandaEnv, PandaAction, &ToVector>;
}  // namespace appl::tasks::panda
namespace appl::tasks {
extern template class TypedController<panda::PandaEnv, panda::PandaAction, &panda::ToVector>;
}  // namespace appl::tasks
namespace appl::tasks::panda {

/// An immutable long-horizon task; one static instance per task (see registry.h).
class LongHorizonTask : public Task {
 public:
  /// The task's fixed description.
  virtual const LongHorizonInfo& info() const = 0;
  const TaskSpec& spec() const final { return info(); }

  /// MJCF of the scene for a layout (objects at their offset positions).
  virtual std::string BuildScene(const PandaLayout& layout) const = 0;
  /// Binds to a model compiled from BuildScene(layout).
  virtual std::unique_ptr<LongHorizonInstance> Bind(const sim::Model& model,
                                                    const PandaLayout& layout) const = 0;
  /// The task's scripted planner for `goal`: predicates (of info().predicates) that must
  /// all hold.  Planners decide the next sub-task from the current state, so they also
  /// solve episodes that start mid-task (see cases.h).  Throws appl::Error for a goal the
  /// planner cannot pursue.
  virtual std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const = 0;
  /// The planner for the full task (goal {"success"}).
  std::unique_ptr<PandaController> MakePlanner() const { return MakePlanner({"success"}); }

  // Task
  std::unique_ptr<Env> MakeEnv(const nlohmann::json& layout) const final;
  std::unique_ptr<Controller> MakeScripted(const std::vector<std::string>& goal) const final;
  using Task::MakeScripted;
  std::vector<nlohmann::json> DemoLayoutJson(int n) const final;

  /// The task's task-level-OOD and composition cases (cases.h); the motion suite is
  /// generated from info().layout_vars for every task.  Default: none.
  virtual std::vector<CaseSpec> TaskLevelCases() const;
  virtual std::vector<CaseSpec> CompositionCases() const;

  /// All offsets zero, id "nominal".
  PandaLayout NominalLayout() const;
  /// Offsets drawn uniformly from the demonstrated ranges with APPL's Rng seeded by
  /// `seed` (deterministic), id `id`.
  PandaLayout SampleLayout(uint64_t seed, const std::string& id) const;
  /// The demonstration layouts: SampleLayout with seeds derived from the task name and
  /// the index, ids "demo/00", "demo/01", ... (deterministic; D_n is the first n).
  std::vector<PandaLayout> DemoLayouts(int n) const;
  /// Throws appl::Error when the layout belongs to another task, has the wrong number of
  /// offsets or a non-finite one.  Offsets outside the demonstrated range are allowed
  /// (out-of-distribution layouts).
  void ValidateLayout(const PandaLayout& layout) const;
};

}  // namespace appl::tasks::panda
