#include "appl/tasks/episode.h"

namespace appl::tasks {

EpisodeRecord RunEpisode(Env& env, Controller& controller, const RunOptions& options) {
  EpisodeRecord rec;
  rec.layout = env.layout();
  rec.scene_hash = env.scene_hash();
  env.Reset();
  controller.Reset(env);
  const int cap = options.max_steps > 0 ? options.max_steps : env.task().info().max_steps;
  while (env.step_count() < cap) {
    if (options.record) {
      rec.obs.push_back(env.observation());
      rec.states.push_back(env.GetState());
    }
    const Action a = controller.Act(env);
    env.Step(a);
    if (options.record) {
      rec.actions.push_back(a);
      rec.metrics.push_back(env.metrics());
    }
    if (options.stop_on_success && env.success()) break;
  }
  if (options.record) rec.final_state = env.GetState();
  rec.success = env.success_step() >= 0;
  rec.success_step = env.success_step();
  rec.warnings = env.warning_count();
  rec.steps = env.step_count();
  return rec;
}

}  // namespace appl::tasks
