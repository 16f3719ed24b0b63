#include "appl/policy/rollout.h"

#include <deque>
#include <memory>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/tasks/single_skill.h"

namespace appl::policy {

void CheckCompatible(const Policy& policy, const tasks::SingleSkillTask& task) {
  const Manifest& m = policy.manifest();
  APPL_CHECK(m.schema == task.info().schema, "policy was trained on task '", m.task, "' (schema '",
             m.schema.name(), "', D = ", m.schema.dim(), "); task '", task.name(),
             "' has schema '", task.info().schema.name(), "', D = ", task.info().schema.dim());
  APPL_CHECK(m.action_schema == tasks::SingleSkillActionSchema(), "policy predicts ", m.action_dim,
             "-dimensional actions of layout '", m.action_schema.name(),
             "'; the single-skill tasks take 4 (dx, dy, dz, g)");
}

std::vector<tasks::LayoutOutcome> RolloutLayouts(const Policy& policy, const tasks::SingleSkillTask& task,
                                                 const std::vector<tasks::Layout>& layouts,
                                                 const RolloutOptions& options, ProgressBar* progress) {
  CheckCompatible(policy, task);
  const int d = policy.obs_dim(), ta = policy.n_action_steps(), a = policy.action_dim();
  const int cap = task.info().max_steps;
  struct Slot {
    std::unique_ptr<tasks::SingleSkillEnv> env;
    std::vector<double> rows;  // every observation of the episode so far
    std::deque<std::vector<double>> queue;  // action coordinates z still to execute
    int chunk_t = 0;                        // row the queued chunk was predicted from
    Rng rng{0};
    bool done = false;
    prior::Timeline timeline(int dim) const {
      return prior::Timeline{rows.data(), static_cast<int>(rows.size() / dim), dim, nullptr};
    }
  };
  std::vector<Slot> slots(layouts.size());
  for (size_t i = 0; i < layouts.size(); ++i) {
    slots[i].env = std::make_unique<tasks::SingleSkillEnv>(task, layouts[i]);
    slots[i].rows = slots[i].env->observation();
    // each episode's sampling noise has its own stream, fixed by the seed and its layout
    slots[i].rng = Rng(DeriveSeed("rollout", options.seed, layouts[i].seed, layouts[i].index));
  }
  size_t remaining = slots.size();
  while (remaining > 0) {
    // Replan for every active environment whose queue ran out, in batches.
    std::vector<size_t> need;
    for (size_t i = 0; i < slots.size(); ++i)
      if (!slots[i].done && slots[i].queue.empty()) need.push_back(i);
    for (size_t first = 0; first < need.size(); first += options.max_batch) {
      const size_t n = std::min<size_t>(options.max_batch, need.size() - first);
      std::vector<prior::Timeline> timelines;
      std::vector<Rng*> rngs;
      for (size_t j = 0; j < n; ++j) {
        Slot& slot = slots[need[first + j]];
        timelines.push_back(slot.timeline(d));
        rngs.push_back(&slot.rng);
      }
      const std::vector<double> chunk = policy.PredictChunk(timelines, rngs);
      for (size_t j = 0; j < n; ++j) {
        Slot& slot = slots[need[first + j]];
        slot.chunk_t = timelines[j].length - 1;
        for (int k = 0; k < ta; ++k) {
          const double* z = &chunk[(j * ta + k) * a];
          slot.queue.emplace_back(z, z + a);
        }
      }
    }
    for (auto& s : slots) {
      if (s.done) continue;
      const prior::Timeline tl = s.timeline(d);
      double act[4];
      policy.Decode(tl, s.chunk_t, tl.length - 1, s.queue.front().data(), act);
      s.env->Step({act[0], act[1], act[2], act[3]});
      s.queue.pop_front();
      const auto& o = s.env->observation();
      s.rows.insert(s.rows.end(), o.begin(), o.end());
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
