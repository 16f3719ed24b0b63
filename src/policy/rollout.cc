#include "appl/policy/rollout.h"

#include <deque>
#include <memory>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/tasks/env.h"

namespace appl::policy {

void CheckCompatible(const Policy& policy, const tasks::Task& task) {
  const Manifest& m = policy.manifest();
  APPL_CHECK(m.schema == task.info().schema, "policy was trained on task '", m.task, "' (schema '",
             m.schema.name(), "', D = ", m.schema.dim(), "); task '", task.name(),
             "' has schema '", task.info().schema.name(), "', D = ", task.info().schema.dim());
  APPL_CHECK(m.action_dim == 4, "policy predicts ", m.action_dim,
             "-dimensional actions; the single-skill tasks take 4 (dx, dy, dz, g)");
}

std::vector<tasks::LayoutOutcome> RolloutLayouts(const Policy& policy, const tasks::Task& task,
                                                 const std::vector<tasks::Layout>& layouts,
                                                 const RolloutOptions& options, ProgressBar* progress) {
  CheckCompatible(policy, task);
  const int to = policy.n_obs_steps(), d = policy.obs_dim(), ta = policy.n_action_steps();
  const int cap = task.info().max_steps;
  struct Slot {
    std::unique_ptr<tasks::Env> env;
    std::deque<std::vector<double>> history;
    std::deque<tasks::Action> queue;
    Rng rng{0};
    bool done = false;
  };
  std::vector<Slot> slots(layouts.size());
  for (size_t i = 0; i < layouts.size(); ++i) {
    slots[i].env = std::make_unique<tasks::Env>(task, layouts[i]);
    for (int k = 0; k < to; ++k) slots[i].history.push_back(slots[i].env->observation());
    // each episode's sampling noise has its own stream, fixed by the seed and its layout
    slots[i].rng = Rng(DeriveSeed("rollout", options.seed, layouts[i].seed, layouts[i].index));
  }
  size_t remaining = slots.size();
  std::vector<double> histories;
  while (remaining > 0) {
    // Replan for every active environment whose queue ran out, in batches.
    std::vector<size_t> need;
    for (size_t i = 0; i < slots.size(); ++i)
      if (!slots[i].done && slots[i].queue.empty()) need.push_back(i);
    for (size_t first = 0; first < need.size(); first += options.max_batch) {
      const size_t n = std::min<size_t>(options.max_batch, need.size() - first);
      histories.clear();
      std::vector<Rng*> rngs;
      for (size_t j = 0; j < n; ++j) {
        Slot& slot = slots[need[first + j]];
        for (const auto& o : slot.history) histories.insert(histories.end(), o.begin(), o.end());
        rngs.push_back(&slot.rng);
      }
      const std::vector<double> chunk = policy.PredictChunk(histories, rngs);
      for (size_t j = 0; j < n; ++j) {
        auto& q = slots[need[first + j]].queue;
        for (int k = 0; k < ta; ++k) {
          const double* a = &chunk[(j * ta + k) * 4];
          q.push_back({a[0], a[1], a[2], a[3]});
        }
      }
    }
    for (auto& s : slots) {
      if (s.done) continue;
      s.env->Step(s.queue.front());
      s.queue.pop_front();
      s.history.pop_front();
      s.history.push_back(s.env->observation());
      if (s.env->success() || s.env->step_count() >= cap) {
        s.done = true;
        --remaining;
        if (progress) progress->Tick();
      }
    }
  }
  std::vector<tasks::LayoutOutcome> out(layouts.size());
  for (size_t i = 0; i < slots.size(); ++i) {
    const tasks::Env& env = *slots[i].env;
    out[i].layout = layouts[i];
    out[i].success = env.success_step() >= 0;
    out[i].success_step = env.success_step();
    out[i].steps = env.step_count();
    out[i].warnings = env.warning_count();
    out[i].final_metrics = env.metrics();
  }
  (void)d;
  return out;
}

}  // namespace appl::policy
