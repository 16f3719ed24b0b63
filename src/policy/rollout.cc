#include "appl/policy/rollout.h"

#include <memory>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/policy/controller.h"
#include "appl/tasks/single_skill.h"

namespace appl::policy {

void CheckCompatible(const Policy& policy, const tasks::SingleSkillTask& task) { CheckCompatible(policy, task.spec()); }

std::vector<tasks::LayoutOutcome> RolloutLayouts(const Policy& policy, const tasks::SingleSkillTask& task,
                                                 const std::vector<tasks::Layout>& layouts,
                                                 const RolloutOptions& options, ProgressBar* progress) {
  CheckCompatible(policy, task);
  const int ta = policy.n_action_steps(), a = policy.action_dim();
  const int cap = task.info().max_steps;
  struct Slot {
    std::unique_ptr<tasks::SingleSkillEnv> env;
    std::unique_ptr<ActionStream> stream;
    bool done = false;
  };
  std::vector<Slot> slots(layouts.size());
  for (size_t i = 0; i < layouts.size(); ++i) {
    slots[i].env = std::make_unique<tasks::SingleSkillEnv>(task, layouts[i]);
    // each episode's sampling noise has its own stream, fixed by the seed and its layout
    slots[i].stream = std::make_unique<ActionStream>(
        policy, DeriveSeed("rollout", options.seed, layouts[i].seed, layouts[i].index));
    slots[i].stream->Start(slots[i].env->observation());
  }
  size_t remaining = slots.size();
  while (remaining > 0) {
    // Replan for every active environment whose queue ran out, in batches.
    std::vector<size_t> need;
    for (size_t i = 0; i < slots.size(); ++i)
      if (!slots[i].done && slots[i].stream->needs_chunk()) need.push_back(i);
    for (size_t first = 0; first < need.size(); first += options.max_batch) {
      const size_t n = std::min<size_t>(options.max_batch, need.size() - first);
      std::vector<prior::Timeline> timelines;
      std::vector<Rng*> rngs;
      for (size_t j = 0; j < n; ++j) {
        ActionStream& stream = *slots[need[first + j]].stream;
        timelines.push_back(stream.timeline());
        rngs.push_back(stream.rng());
      }
      const std::vector<double> chunk = policy.PredictChunk(timelines, rngs);
      for (size_t j = 0; j < n; ++j) slots[need[first + j]].stream->SetChunk(&chunk[j * ta * a]);
    }
    for (auto& s : slots) {
      if (s.done) continue;
      s.env->Step(s.stream->NextAction());
      s.stream->Observe(s.env->observation());
      if (s.env->success() || s.env->step_count() >= cap) {
        s.done = true;
        --remaining;
        if (progress) progress->Tick();
      }
    }
  }
  std::vector<tasks::LayoutOutcome> out(layouts.size());
  for (size_t i = 0; i < slots.size(); ++i) {
    const tasks::SingleSkillEnv& env = *slots[i].env;
    out[i].layout = layouts[i];
    out[i].success = env.success_step() >= 0;
    out[i].success_step = env.success_step();
    out[i].steps = env.step_count();
    out[i].warnings = env.warning_count();
    out[i].final_metrics = env.metrics();
  }
  return out;
}

}  // namespace appl::policy
