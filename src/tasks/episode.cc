#include "appl/tasks/episode.h"

#include <algorithm>

#include "appl/core/error.h"

namespace appl::tasks {

EpisodeRecord RunEpisode(Env& env, Controller& controller, const RunOptions& options) {
  EpisodeRecord rec;
  rec.layout_id = env.layout_id();
  rec.layout = env.layout_json();
  rec.scene_hash = env.scene_hash();
  if (options.reset) env.Reset();
  controller.Reset(env);
  const int cap = options.max_steps > 0 ? options.max_steps : env.spec().max_steps;
  while (env.step_count() < cap && !(options.stop_on_success && env.success())) {
    if (options.record) rec.obs.push_back(env.observation());
    if (options.record_states) rec.states.push_back(env.GetState());
    std::vector<double> a = controller.Act(env);
    env.Step(a);
    if (!env.last_step_exact()) ++rec.inexact_steps;
    if (options.record) {
      rec.actions.push_back(std::move(a));
      rec.commands.push_back(env.last_command());
      rec.realized.push_back(env.last_realized());
      rec.metrics.push_back(env.metrics());
      rec.predicates.push_back(env.predicates());
    }
  }
  if (options.record) rec.final_state = env.GetState();
  rec.success = env.success_step() >= 0;
  rec.success_step = env.success_step();
  rec.warnings = env.warning_count();
  rec.steps = env.step_count();
  return rec;
}

std::vector<double> ActionReplay::Act(const Env& env) {
  APPL_CHECK(!actions_.empty(), "action replay: no actions to replay");
  const std::vector<double>& a = actions_[std::min(next_, actions_.size() - 1)];
  ++next_;
  return a;
}

}  // namespace appl::tasks
