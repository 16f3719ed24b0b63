#include "appl/tasks/panda/episode.h"

#include "appl/core/error.h"

namespace appl::tasks::panda {

PandaEpisodeRecord RunPandaEpisode(PandaEnv& env, PandaController& controller,
                                   const PandaRunOptions& options) {
  PandaEpisodeRecord rec;
  rec.layout = env.layout();
  rec.scene_hash = env.scene_hash();
  if (options.reset) env.Reset();
  controller.Reset(env);
  const int cap = options.max_steps > 0 ? options.max_steps : env.task().info().max_steps;
  const PandaKinematics& kin = env.ik().kinematics();
  while (env.step_count() < cap && !(options.stop_on_success && env.success())) {
    if (options.record) rec.obs.push_back(env.observation());
    if (options.record_states) rec.states.push_back(env.GetState());
    const PandaAction a = controller.Act(env);
    env.Step(a);
    if (!env.last_ik().converged) ++rec.ik_unconverged;
    if (options.record) {
      rec.actions.push_back(a);
      const JointVector& q = env.last_ik().command;
      rec.joint_commands.push_back(q);
      const Eigen::Isometry3d tcp = kin.Tcp(q);
      rec.reached.push_back(PandaAction::FromPose(tcp.translation(), tcp.linear(), a.gripper));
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

PandaAction ActionReplay::Act(const PandaEnv& env) {
  APPL_CHECK(!actions_.empty(), "action replay: no actions to replay");
  const PandaAction& a = actions_[std::min(next_, actions_.size() - 1)];
  ++next_;
  return a;
}

}  // namespace appl::tasks::panda
