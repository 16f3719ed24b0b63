// The scaffold of the long-horizon tasks' scripted planners (internal).
//
// A planner works off a queue of steps (a phase, plus whatever a task attaches to it),
// one control step at a time, on a moving TCP target (a TcpCarrot or a PoseCarrot).  When
// the queue runs dry it asks the task to Decide the next sub-task from the goal and the
// current state, so every planner also solves episodes that start mid-task.  The scaffold
// owns what the five planners share:
//   * the queue, the current step and its step count, the carrot, the move target and the
//     gripper command;
//   * the goal: optionally, while it holds the planner holds its target still, and once it
//     is lost again either carries on or decides afresh (AtGoal);
//   * the lost-grasp check: a phase that needs a grasp (GraspNeeded) decides afresh after
//     kLostSteps steps without it;
//   * the timeout: a phase still running after kTimeout steps is ended (PhaseEnd::kNext) or
//     its sub-task dropped (PhaseEnd::kReplan), as the planner's style says; open-ended
//     phases (PhaseEnd::kWaiting) never time out;
//   * the standard phase behaviours: a move to the target (Move), the same with stall
//     detection (MoveUnlessStalled) and a gripper phase (Gripper).
// A task supplies Decide (fill the queue with Plan), Enter (start step_: set the target
// with Go, the gripper command) and Tick (one control step of step_, returning how the
// phase goes on).  Deterministic: the same states give the same actions.
#pragma once

#include <deque>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "appl/core/error.h"
#include "appl/tasks/panda/cases.h"
#include "long_horizon.h"

namespace appl::tasks::panda {

/// How a phase goes on after one control step.
enum class PhaseEnd {
  kRunning,  ///< on with this phase (it times out after kTimeout steps)
  kWaiting,  ///< on with this phase, which never times out (an open-ended hold)
  kNext,     ///< the phase is over: the next one in the queue, or a new decision
  kReplan,   ///< drop the rest of the sub-task and decide again
};

/// What a planner does while its goal holds.
enum class AtGoal {
  kPursue,              ///< nothing special: it goes on with its phases
  kHoldStill,           ///< it holds its target; once the goal is lost it carries on
  kHoldStillThenDecide, ///< it holds its target; once the goal is lost it decides afresh
};

/// The choices a planner makes about the scaffold.
struct PlannerStyle {
  AtGoal at_goal = AtGoal::kPursue;
  PhaseEnd on_timeout = PhaseEnd::kNext;  ///< kNext or kReplan
  double turn_speed = 1.0;  ///< rad/s the target turns at, unless Go names another speed
};

template <typename Carrot, typename Step>
class PhasePlanner : public PandaController {
 public:
  using Orientation = typename Carrot::Orientation;

  static constexpr int kGripperSteps = 8;   // a gripper phase: steps to close or open
  static constexpr int kTimeout = 300;      // steps after which a running phase ends
  static constexpr int kLostSteps = 3;      // steps without a needed grasp
  static constexpr int kStallSteps = 10;    // steps the TCP may stall short of its target
  static constexpr double kStallMove = 2e-4;  // m per step below which the TCP is stalled

  void Reset(const PandaEnv& env) final {
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    carrot_.ResetToTcp(tcp, env.arm().TcpRot(env.d()));
    last_tcp_ = tcp;
    gripper_ = env.arm().GripperCommand(env.d()) > 0 ? 1.0 : -1.0;
    goal_held_ = false;
    Replan(env);
  }

  PandaAction Act(const PandaEnv& env) final {
    if (style_.at_goal != AtGoal::kPursue && GoalHolds(env, goal_)) {
      goal_held_ = true;
      return carrot_.Action(gripper_);
    }
    if (goal_held_) {
      goal_held_ = false;
      if (style_.at_goal == AtGoal::kHoldStillThenDecide) Replan(env);
    }
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    const char* needs = GraspNeeded();
    lost_steps_ = needs && !env.Predicate(needs) ? lost_steps_ + 1 : 0;
    if (lost_steps_ >= kLostSteps) {
      Replan(env);
      return carrot_.Action(gripper_);
    }
    PhaseEnd end = Tick(env, tcp);
    if ((end == PhaseEnd::kRunning || end == PhaseEnd::kNext) && phase_steps_ >= kTimeout)
      end = style_.on_timeout;
    last_tcp_ = tcp;
    if (end == PhaseEnd::kNext) NextPhase(env);
    if (end == PhaseEnd::kReplan) Replan(env);
    return carrot_.Action(gripper_);
  }

 protected:
  /// Where the target goes and how fast.
  struct Target {
    Eigen::Vector3d pos = Eigen::Vector3d::Zero();
    Orientation orient = Carrot().orientation();
    double speed = 0, turn_speed = 0, tol = 0;
  };

  PhasePlanner(std::vector<std::string> goal, PlannerStyle style)
      : goal_(std::move(goal)), style_(style) {}

  /// Appends the next sub-task's steps to the (empty) queue; called whenever the queue
  /// runs dry and at Reset.  Must plan at least one step.
  virtual void Decide(const PandaEnv& env) = 0;
  /// Starts step_ (its step count is 0): sets the target and the gripper command.
  virtual void Enter(const PandaEnv& env) = 0;
  /// One control step of step_ (its step count already advanced); `tcp` is the TCP now.
  virtual PhaseEnd Tick(const PandaEnv& env, const Eigen::Vector3d& tcp) = 0;
  /// The predicate step_ needs to keep holding (a grasp), or nullptr.
  virtual const char* GraspNeeded() const { return nullptr; }

  void Plan(const Step& s) { queue_.push_back(s); }
  void Plan(std::initializer_list<Step> steps) {
    for (const Step& s : steps) queue_.push_back(s);
  }

  void Go(const Eigen::Vector3d& pos, const Orientation& orient, double speed, double tol) {
    Go(pos, orient, speed, style_.turn_speed, tol);
  }
  void Go(const Eigen::Vector3d& pos, const Orientation& orient, double speed, double turn_speed,
          double tol) {
    target_.pos = pos;
    target_.orient = orient;
    target_.speed = speed;
    target_.turn_speed = turn_speed;
    target_.tol = tol;
  }

  /// Advances the carrot toward the target; whether it has arrived.
  bool Advance() { return carrot_.Advance(target_.pos, target_.orient, target_.speed, target_.turn_speed); }
  /// Whether the TCP is within the target's tolerance of its position.
  bool Reached(const Eigen::Vector3d& tcp) const { return (tcp - target_.pos).norm() <= target_.tol; }
  /// A move: over once the carrot has arrived and the TCP reached the target.
  PhaseEnd Move(const Eigen::Vector3d& tcp) {
    const bool at = Advance();
    return at && Reached(tcp) ? PhaseEnd::kNext : PhaseEnd::kRunning;
  }
  /// A move that is also over when the TCP has stalled short of the arrived carrot for
  /// kStallSteps steps (e.g. a block held off-centre touching the table first).
  PhaseEnd MoveUnlessStalled(const Eigen::Vector3d& tcp) {
    const bool at = Advance();
    stall_steps_ = at && (tcp - last_tcp_).norm() < kStallMove ? stall_steps_ + 1 : 0;
    return (at && Reached(tcp)) || stall_steps_ >= kStallSteps ? PhaseEnd::kNext : PhaseEnd::kRunning;
  }
  /// A gripper phase: over after kGripperSteps steps.
  PhaseEnd Gripper() const { return phase_steps_ >= kGripperSteps ? PhaseEnd::kNext : PhaseEnd::kRunning; }

  const std::vector<std::string>& goal() const { return goal_; }

  Carrot carrot_;
  Target target_;
  Step step_{};
  int phase_steps_ = 0;  // control steps of step_ so far
  double gripper_ = -1;  // +1 closed, -1 open

 private:
  void NextPhase(const PandaEnv& env) {
    if (queue_.empty()) Decide(env);
    APPL_DEMAND(!queue_.empty(), "a planner decided on no step");
    step_ = queue_.front();
    queue_.pop_front();
    phase_steps_ = 0;
    lost_steps_ = 0;
    stall_steps_ = 0;
    Enter(env);
  }
  void Replan(const PandaEnv& env) {
    queue_.clear();
    NextPhase(env);
  }

  std::vector<std::string> goal_;
  PlannerStyle style_;
  std::deque<Step> queue_;
  int lost_steps_ = 0, stall_steps_ = 0;
  Eigen::Vector3d last_tcp_ = Eigen::Vector3d::Zero();
  bool goal_held_ = false;
};

}  // namespace appl::tasks::panda
