// A trained policy acting in one environment, for either suite.  ActionStream is one
// episode's sampling state — the observations since the episode (or the policy call)
// started, the queued action coordinates of the last chunk and the noise stream — shared
// by the batched rollouts (rollout.h) and PolicyController, the tasks::Controller the
// executor and the verifier drive.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "appl/core/rng.h"
#include "appl/policy/policy.h"
#include "appl/tasks/env.h"
#include "appl/tasks/spec.h"

namespace appl::policy {

/// Throws appl::Error when `policy` cannot act in a task of `spec`: another observation
/// schema, or another action layout.
void CheckCompatible(const Policy& policy, const tasks::TaskSpec& spec);

class ActionStream {
 public:
  /// `args` binds the program's call arguments (Program::Bind; default: the defaults).
  ActionStream(const Policy& policy, uint64_t seed, prior::ArgBinding args = {});

  /// Starts afresh from `rows` (k ≥ 1 observations, oldest first, the current one last):
  /// the history, the queue and the noise stream (re-seeded).
  void Start(const std::vector<double>& rows);
  /// Appends the observation after a control step.
  void Observe(const std::vector<double>& obs);
  /// The queue is empty: the next action needs a new chunk.
  bool needs_chunk() const { return queue_.empty(); }
  /// Every observation since Start (the last row is the current one).
  prior::Timeline timeline() const;
  Rng* rng() { return &rng_; }
  /// Queues a chunk predicted from the current row: n_action_steps × action_dim
  /// coordinates z (one batch row of Policy::PredictChunk).
  void SetChunk(const double* chunk);
  /// The native action for the current row from the queue's front (Policy::Decode), which
  /// it pops.  Requires a non-empty queue.
  std::vector<double> NextAction();

 private:
  const Policy& policy_;
  uint64_t seed_;
  int dim_;
  std::vector<double> rows_;
  std::deque<std::vector<double>> queue_;
  int chunk_t_ = 0;
  Rng rng_;
  prior::ArgBinding args_;
};

/// A policy as a controller: Reset starts its history with the env's last n_obs_steps
/// observations (Env::RecentObservations: a policy called mid-episode sees the rows before
/// its call, as a skill policy was trained with its segment's context rows), Act samples a
/// chunk whenever the queue runs out (one network call for n_action_steps actions) and
/// returns the decoded action clamped to the action schema's bounds (TaskSpec::action_low
/// and action_high: the gripper command to [-1, 1]).
class PolicyController final : public tasks::Controller {
 public:
  /// `seed` fixes the sampling noise of every episode this controller runs; `args` binds
  /// the program's call arguments for all of them.
  PolicyController(const Policy& policy, uint64_t seed, prior::ArgBinding args = {});
  void Reset(const tasks::Env& env) override;
  std::vector<double> Act(const tasks::Env& env) override;
  /// Network calls since construction.
  int chunks() const { return chunks_; }

 private:
  const Policy& policy_;
  ActionStream stream_;
  int last_step_ = -1;  // the env's step count at the last Act
  int chunks_ = 0;
};

}  // namespace appl::policy
