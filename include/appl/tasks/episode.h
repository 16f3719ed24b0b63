// Running and recording episodes.
#pragma once

#include <string>
#include <vector>

#include "appl/tasks/env.h"

namespace appl::tasks {

/// Everything needed to store, replay and inspect one episode.
struct EpisodeRecord {
  Layout layout;
  std::string scene_hash;                  ///< SHA-256 of the scene MJCF
  std::vector<std::vector<double>> obs;     ///< N rows: the observation before each action
  std::vector<Action> actions;             ///< N native actions
  std::vector<std::vector<double>> states;  ///< N rows: simulator state before each action
  std::vector<double> final_state;          ///< state after the last action
  std::vector<std::vector<double>> metrics; ///< N rows: metrics after each action
  bool success = false;
  int success_step = -1;  ///< control steps until first success (= N when successful), or -1
  int warnings = 0;       ///< simulator warnings during the episode
  int steps = 0;          ///< control steps taken
};

struct RunOptions {
  bool record = true;      ///< keep per-step rows (obs, actions, states, metrics)
  bool stop_on_success = true;
  int max_steps = -1;      ///< -1: the task's cap (500)
};

/// Resets `env`, then lets `controller` act until success (when stop_on_success) or the
/// step cap.
EpisodeRecord RunEpisode(Env& env, Controller& controller, const RunOptions& options = {});

}  // namespace appl::tasks
