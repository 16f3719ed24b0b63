#include "appl/data/replay.h"

#include <cmath>

#include "appl/sim/state.h"
#include "appl/tasks/env.h"
#include "appl/tasks/panda/env.h"

namespace appl::data {
namespace {
double RowDev(const std::vector<double>& a, const double* b) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = std::fabs(a[i] - b[i]);
    if (std::isnan(d)) return INFINITY;
    worst = std::max(worst, d);
  }
  return worst;
}
}  // namespace

ReplayResult Replay(const tasks::Task& task, const DemoEpisode& episode) {
  ReplayResult r;
  r.episode = episode.index;
  r.steps = episode.steps();
  r.stored_success_step = episode.success_step;
  tasks::Env env(task, episode.layout);
  r.scene_matches = env.scene_hash() == episode.scene_sha256;
  env.Reset();
  r.initial_state_dev = RowDev(env.GetState(), episode.states.Row(0));
  // Start from the stored initial state even if the rebuilt one differs, so the replay
  // measures the dynamics, not only the reset.
  env.SetState(std::vector<double>(episode.states.Row(0),
                                   episode.states.Row(0) + episode.states.cols));
  for (int t = 0; t < r.steps; ++t) {
    r.max_obs_dev = std::max(r.max_obs_dev, RowDev(env.observation(), episode.obs.Row(t)));
    const double* a = episode.actions.Row(t);
    env.Step({a[0], a[1], a[2], a[3]});
    const double* want = t + 1 < r.steps ? episode.states.Row(t + 1) : episode.final_state.data();
    const double dev = RowDev(env.GetState(), want);
    if (dev > 0 && r.first_deviating_step < 0) r.first_deviating_step = t + 1;
    r.max_state_dev = std::max(r.max_state_dev, dev);
  }
  r.success_step = env.success_step();
  return r;
}

ReplayResult Replay(const tasks::panda::LongHorizonTask& task, const DemoEpisode& episode) {
  ReplayResult r;
  r.episode = episode.index;
  r.steps = episode.steps();
  r.stored_success_step = episode.success_step;
  tasks::panda::PandaEnv env(task, episode.panda_layout);
  r.scene_matches = env.scene_hash() == episode.scene_sha256;
  env.Reset();
  r.initial_state_dev = RowDev(env.GetState(), episode.states.Row(0));
  env.SetState(std::vector<double>(episode.states.Row(0), episode.states.Row(0) + episode.states.cols));
  const h5::Matrix& joints = episode.extra.at("joint_commands");
  for (int t = 0; t < r.steps; ++t) {
    r.max_obs_dev = std::max(r.max_obs_dev, RowDev(env.observation(), episode.obs.Row(t)));
    const double* c = joints.Row(t);
    tasks::panda::JointVector q;
    for (int i = 0; i < 7; ++i) q[i] = c[i];
    env.StepJoints(q, c[7]);
    const double* want = t + 1 < r.steps ? episode.states.Row(t + 1) : episode.final_state.data();
    const double dev = RowDev(env.GetState(), want);
    if (dev > 0 && r.first_deviating_step < 0) r.first_deviating_step = t + 1;
    r.max_state_dev = std::max(r.max_state_dev, dev);
  }
  r.success_step = env.success_step();
  return r;
}

ReplayResult Replay(const DemoReader& reader, const DemoEpisode& episode) {
  return reader.long_horizon() ? Replay(reader.long_horizon_task(), episode) : Replay(reader.task(), episode);
}

}  // namespace appl::data
