// PandaEnv: one long-horizon task in one layout — the mutable simulation, the shared IK,
// the observation, metrics and predicates after every 20 Hz control step, and the
// episode's success bookkeeping.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "appl/sim/model.h"
#include "appl/tasks/panda/arm.h"
#include "appl/tasks/panda/ik.h"
#include "appl/tasks/panda/task.h"

namespace appl::tasks::panda {

class PandaEnv {
 public:
  /// Validates the layout, builds and compiles the scene, places the robot at rest with
  /// the gripper open, lets the scene settle for kSettleSteps control steps (the clock is
  /// then set back to 0) and records that as the initial state.  `ik` is the IK every
  /// Step(PandaAction) goes through.  Throws appl::Error for a bad layout.
  PandaEnv(const LongHorizonTask& task, const PandaLayout& layout, PandaIk ik = PandaIk());
  ~PandaEnv();
  PandaEnv(const PandaEnv&) = delete;
  PandaEnv& operator=(const PandaEnv&) = delete;

  /// Control steps of settling before the initial state is recorded.
  static constexpr int kSettleSteps = 4;

  /// Back to the initial state (bit-identical every time).
  void Reset();

  /// One control step through the shared IK: validates the action (throws appl::Error
  /// naming the bad field), solves from the measured joints (last_ik()), then StepJoints
  /// with the IK's command.
  void Step(const PandaAction& action);
  /// One control step with native joint targets (rad; clipped to the limits) and gripper
  /// command in [-1, 1] (throws appl::Error outside): PandaSpec::kSubsteps physics steps
  /// with gravity compensation, then observation, metrics, predicates and success.
  /// Stepping after done() is allowed (the step counter keeps counting).
  void StepJoints(const JointVector& q_target, double gripper);

  /// Current observation, in schema order (task().info().schema).
  const std::vector<double>& observation() const { return obs_; }
  /// Value of one observation field (copied); throws appl::Error for an unknown name.
  std::vector<double> Field(std::string_view name) const;
  /// A 3-dimensional field as an Eigen vector; throws appl::Error when the field is
  /// unknown or not 3-dimensional.
  Eigen::Vector3d FieldVec3(std::string_view name) const;
  /// Current metric values, in LongHorizonInfo::metrics order.
  const std::vector<double>& metrics() const { return metrics_; }
  double Metric(std::string_view name) const;
  /// Current predicate values (1/0), in LongHorizonInfo::predicates order.
  const std::vector<uint8_t>& predicates() const { return predicates_; }
  bool Predicate(std::string_view name) const;

  /// Control steps taken since Reset or SetState.
  int step_count() const { return steps_; }
  /// Whether the success predicate holds now.
  bool success() const { return success_; }
  /// Step count at the first success after Reset/SetState (0: it held there), or -1.
  int success_step() const { return success_step_; }
  /// First success reached or step cap (LongHorizonInfo::max_steps) hit.
  bool done() const { return success_step_ >= 0 || steps_ >= task_.info().max_steps; }

  /// The last IK solve of Step (default-constructed before the first).
  const IkResult& last_ik() const { return last_ik_; }
  /// The IK used by Step; its posture set can be replaced (e.g. by demonstrated states).
  const PandaIk& ik() const { return ik_; }
  void set_postures(PostureSet postures) { ik_.set_postures(std::move(postures)); }

  /// Exact simulator state (sim/state.h) and its restoration.  SetState restores the
  /// simulator, re-reads observation, metrics and predicates, restarts the step counter
  /// and the episode memory (initial object heights are those of the restored state).
  std::vector<double> GetState() const;
  void SetState(const std::vector<double>& state);
  /// Edits the live simulation outside of stepping (case set-up: placing objects, setting
  /// articulations, sending the arm home).  `edit` gets the model, the data and the robot
  /// binding; afterwards positions and contacts are recomputed and the episode restarts
  /// as after SetState.  The edit must leave a consistent state (e.g. unit quaternions).
  void EditState(const std::function<void(const mjModel*, mjData*, const PandaArm&)>& edit);
  /// The initial state Reset restores.
  const std::vector<double>& initial_state() const { return initial_state_; }

  /// Warnings MuJoCo recorded since the last Reset or SetState.
  int warning_count() const;
  /// Warnings MuJoCo recorded while the scene settled at construction.
  int settle_warnings() const { return settle_warnings_; }
  std::string warning_summary() const;

  /// The task, the layout, the compiled model and its live data (read-only: change the
  /// simulation only through Step, StepJoints, Reset and SetState), the robot binding.
  const LongHorizonTask& task() const { return task_; }
  const PandaLayout& layout() const { return layout_; }
  const sim::Model& model() const { return *model_; }
  const mjModel* m() const { return model_->get(); }
  const mjData* d() const { return data_->get(); }
  const PandaArm& arm() const { return *arm_; }
  /// The MJCF document this env was compiled from, and its SHA-256.
  const std::string& scene_xml() const { return xml_; }
  const std::string& scene_hash() const { return xml_hash_; }

 private:
  void Observe();
  void StartEpisode();  // bookkeeping of a reset or restored state

  const LongHorizonTask& task_;
  PandaLayout layout_;
  PandaIk ik_;
  std::string xml_;
  std::string xml_hash_;
  std::unique_ptr<sim::Model> model_;
  std::unique_ptr<sim::Data> data_;
  std::unique_ptr<PandaArm> arm_;
  std::unique_ptr<LongHorizonInstance> instance_;
  std::vector<double> initial_state_;

  std::vector<double> obs_;
  std::vector<double> metrics_;
  std::vector<uint8_t> predicates_;
  IkResult last_ik_;
  int settle_warnings_ = 0;
  int steps_ = 0;
  bool success_ = false;
  int success_step_ = -1;
};

}  // namespace appl::tasks::panda
