// PandaEnv: one long-horizon task in one layout — a tasks::Env whose actions go through
// the shared IK to the arm's joint PD at 20 Hz.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "appl/sim/model.h"
#include "appl/tasks/env.h"
#include "appl/tasks/panda/arm.h"
#include "appl/tasks/panda/ik.h"
#include "appl/tasks/panda/task.h"

namespace appl::tasks::panda {

class PandaEnv final : public Env {
 public:
  /// The suite's name in errors (TypedController).
  static constexpr const char* kKind = "long-horizon";

  /// Validates the layout, builds and compiles the scene, places the robot at rest with
  /// the gripper open, lets the scene settle for kSettleSteps control steps (the clock is
  /// then set back to 0) and records that as the initial state.  `ik` is the IK every
  /// Step(PandaAction) goes through.  Throws appl::Error for a bad layout.
  PandaEnv(const LongHorizonTask& task, const PandaLayout& layout, PandaIk ik = PandaIk());
  ~PandaEnv() override;

  /// Control steps of settling before the initial state is recorded.
  static constexpr int kSettleSteps = 4;

  const TaskSpec& spec() const override { return task_.info(); }

  /// Back to the initial state (bit-identical every time).
  void Reset() override;

  /// One control step through the shared IK: validates the action (throws appl::Error
  /// naming the bad field), solves from the measured joints (last_ik()), then StepJoints
  /// with the IK's command.  last_realized() is the TCP pose the command reaches.
  void Step(const PandaAction& action);
  void Step(const std::vector<double>& action) override { Step(PandaActionFromVector(action)); }
  /// One control step with native joint targets (rad; clipped to the limits) and gripper
  /// command in [-1, 1] (throws appl::Error outside): PandaSpec::kSubsteps physics steps
  /// with gravity compensation, then observation, metrics, predicates and success.
  void StepJoints(const JointVector& q_target, double gripper);
  /// StepJoints with a command in PandaCommandSchema order (8 values).
  void StepCommand(const std::vector<double>& command) override;

  /// Success at the start counts: success_step() is 0 when the success predicate holds
  /// at Reset or SetState.

  /// The last IK solve of Step (default-constructed before the first).
  const IkResult& last_ik() const { return last_ik_; }
  /// The IK used by Step; its posture set can be replaced (e.g. by demonstrated states).
  const PandaIk& ik() const { return ik_; }
  void set_postures(PostureSet postures) { ik_.set_postures(std::move(postures)); }

  /// SetState restores the simulator, re-reads observation, metrics and predicates,
  /// restarts the step counter and the episode memory (initial object heights are those
  /// of the restored state).
  void SetState(const std::vector<double>& state) override;
  /// Edits the live simulation outside of stepping (case set-up: placing objects, setting
  /// articulations, sending the arm home).  `edit` gets the model, the data and the robot
  /// binding; afterwards positions and contacts are recomputed and the episode restarts
  /// as after SetState.  The edit must leave a consistent state (e.g. unit quaternions).
  void EditState(const std::function<void(const mjModel*, mjData*, const PandaArm&)>& edit);
  /// The initial state Reset restores.
  const std::vector<double>& initial_state() const { return initial_state_; }

  /// Warnings MuJoCo recorded while the scene settled at construction.
  int settle_warnings() const { return settle_warnings_; }

  std::string layout_id() const override { return layout_.id; }
  nlohmann::json layout_json() const override { return layout_.ToJson(); }

  /// The task, the layout and the robot binding.
  const LongHorizonTask& task() const { return task_; }
  const PandaLayout& layout() const { return layout_; }
  const PandaArm& arm() const { return *arm_; }

 private:
  void Observe();
  void StartEpisode();  // bookkeeping of a reset or restored state
  void AfterControlStep(const JointVector& q_target, double gripper);

  const LongHorizonTask& task_;
  PandaLayout layout_;
  PandaIk ik_;
  std::unique_ptr<PandaArm> arm_;
  std::unique_ptr<LongHorizonInstance> instance_;
  std::vector<double> initial_state_;
  IkResult last_ik_;
  int settle_warnings_ = 0;
};

/// The joint targets of recorded native commands (EpisodeRecord::commands of a
/// long-horizon episode: 7 joint targets and the gripper command per row).
std::vector<JointVector> JointTargets(const std::vector<std::vector<double>>& commands);

}  // namespace appl::tasks::panda
