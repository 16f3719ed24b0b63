// Running and recording episodes of either suite, and replaying a fixed action list.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/tasks/env.h"

namespace appl::tasks {

/// Everything needed to store, replay and inspect one episode.  Per-step rows are filled
/// only when RunOptions::record is set (states only with record_states); row t belongs to
/// control step t (0-based).
struct EpisodeRecord {
  std::string layout_id;     ///< Env::layout_id()
  nlohmann::json layout;     ///< Env::layout_json()
  std::string scene_hash;    ///< SHA-256 of the scene MJCF
  /// The actions the controller chose (action-schema order).
  std::vector<std::vector<double>> actions;
  /// The native commands the simulator received (command-schema order; Env::last_command).
  std::vector<std::vector<double>> commands;
  /// The actions the commands realized (Env::last_realized): what a policy learns.
  std::vector<std::vector<double>> realized;
  std::vector<std::vector<double>> obs;         ///< observation before each action
  std::vector<std::vector<double>> metrics;     ///< metrics after each action
  std::vector<std::vector<uint8_t>> predicates; ///< predicates after each action
  std::vector<std::vector<double>> states;      ///< simulator state before each action
  std::vector<double> final_state;              ///< state after the last action
  bool success = false;
  int success_step = -1;  ///< control steps until first success, or -1
  int warnings = 0;       ///< simulator warnings during the episode
  int steps = 0;          ///< control steps taken
  int inexact_steps = 0;  ///< steps whose action was not realized exactly (IK unconverged)
};

struct RunOptions {
  bool record = true;          ///< keep actions, commands, observations, metrics, predicates
  bool record_states = false;  ///< also keep the simulator state before every action
  bool stop_on_success = true;
  int max_steps = -1;  ///< -1: the task's cap
  bool reset = true;   ///< Reset the env first (false: start from its current state)
};

/// The options that record everything a demonstration file stores (states included).
inline RunOptions DemoRecording() {
  RunOptions o;
  o.record_states = true;
  return o;
}

/// Lets `controller` act on `env` until success (when stop_on_success; a success that
/// holds before the first step ends the episode at once) or the step cap.
EpisodeRecord RunEpisode(Env& env, Controller& controller, const RunOptions& options = {});

/// Replays a fixed list of actions, then holds the last one.
class ActionReplay : public Controller {
 public:
  /// `actions` must not be empty when Act is called (appl::Error).
  explicit ActionReplay(std::vector<std::vector<double>> actions) : actions_(std::move(actions)) {}
  /// Starts again from the first action.
  void Reset(const Env& env) override { next_ = 0; }
  /// The next recorded action (the last one once all are used).
  std::vector<double> Act(const Env& env) override;

 private:
  std::vector<std::vector<double>> actions_;
  size_t next_ = 0;
};

}  // namespace appl::tasks
