// Running and recording long-horizon episodes, and replaying recorded actions.
#pragma once

#include <string>
#include <vector>

#include "appl/tasks/panda/env.h"

namespace appl::tasks::panda {

/// Everything needed to store, replay and inspect one episode.  Per-step rows are filled
/// only when RunOptions::record is set; row t belongs to the control step t (0-based).
struct PandaEpisodeRecord {
  PandaLayout layout;
  std::string scene_hash;                    ///< SHA-256 of the scene MJCF
  /// TCP targets and gripper commands the controller chose.
  std::vector<PandaAction> actions;
  /// rad: the IK's command sent to the joint PD at each step.
  std::vector<JointVector> joint_commands;
  /// The TCP pose each joint command reaches (forward kinematics), with its gripper command.
  std::vector<PandaAction> reached;
  std::vector<std::vector<double>> obs;      ///< observation before each action
  std::vector<std::vector<double>> metrics;  ///< metrics after each action
  std::vector<std::vector<uint8_t>> predicates;  ///< predicates after each action
  std::vector<std::vector<double>> states;   ///< simulator state before each action (record_states)
  std::vector<double> final_state;           ///< state after the last action
  bool success = false;
  int success_step = -1;  ///< control steps until first success, or -1
  int warnings = 0;       ///< simulator warnings during the episode
  int steps = 0;          ///< control steps taken
  int ik_unconverged = 0;  ///< steps whose IK solve did not reach its tolerance
};

struct PandaRunOptions {
  bool record = true;          ///< keep actions, joint commands, reached poses, observations
  bool record_states = false;  ///< also keep the simulator state before every action
  bool stop_on_success = true;
  int max_steps = -1;  ///< -1: the task's cap (5,000)
  bool reset = true;   ///< Reset the env first (false: start from its current state)
};

/// Lets `controller` act on `env` until success (when stop_on_success) or the step cap.
PandaEpisodeRecord RunPandaEpisode(PandaEnv& env, PandaController& controller,
                                   const PandaRunOptions& options = {});

/// Replays a fixed list of actions, then holds the last one.
class ActionReplay : public PandaController {
 public:
  /// `actions` must not be empty when Act is called (appl::Error).
  explicit ActionReplay(std::vector<PandaAction> actions) : actions_(std::move(actions)) {}
  /// Starts again from the first action.
  void Reset(const PandaEnv& env) override { next_ = 0; }
  /// The next recorded action (the last one once all are used).
  PandaAction Act(const PandaEnv& env) override;

 private:
  std::vector<PandaAction> actions_;
  size_t next_ = 0;
};

}  // namespace appl::tasks::panda
