// Batched rollouts: one policy drives many environments of a task at once.  Every control
// step, the environments whose action queue is empty are batched into one network call;
// finished episodes (first success or the step cap) drop out.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "appl/policy/policy.h"
#include "appl/tasks/evaluate.h"
#include "appl/tasks/task.h"

namespace appl {
class ProgressBar;
}

namespace appl::policy {

struct RolloutOptions {
  uint64_t seed = 0;    ///< with each layout's seed and index, seeds that episode's noise
  int max_batch = 256;  ///< at most this many environments per network call
  /// When set, one CSV per episode, trace-<split>_<cell>_<index>.csv (docs/formats.md,
  /// "Rollout traces"): per control step the observation the action was chosen from, the
  /// action, whether it began a new chunk, and the metrics after the step.
  std::filesystem::path trace_dir;
};

/// Runs one episode per layout; every action is decoded through the policy's prior
/// program with the episode's observations so far.  Throws appl::Error when the policy was trained for another task
/// or schema, or predicts actions of another dimension.
std::vector<tasks::LayoutOutcome> RolloutLayouts(const Policy& policy, const tasks::SingleSkillTask& task,
                                                 const std::vector<tasks::Layout>& layouts,
                                                 const RolloutOptions& options = {},
                                                 ProgressBar* progress = nullptr);

/// Checks that `policy` can act in `task` (controller.h's CheckCompatible on its spec).
void CheckCompatible(const Policy& policy, const tasks::SingleSkillTask& task);

}  // namespace appl::policy
