#include "appl/data/replay.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "appl/core/error.h"
#include "appl/sim/state.h"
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
  const std::unique_ptr<tasks::Env> env = task.MakeEnv(episode.layout);
  r.scene_matches = env->scene_hash() == episode.scene_sha256;
  env->Reset();
  r.initial_state_dev = RowDev(env->GetState(), episode.states.Row(0));
  // Start from the stored initial state even if the rebuilt one differs, so the replay
  // measures the dynamics, not only the reset.
  env->SetState(std::vector<double>(episode.states.Row(0),
                                    episode.states.Row(0) + episode.states.cols));
  const h5::Matrix& commands = episode.commands;
  for (int t = 0; t < r.steps; ++t) {
    r.max_obs_dev = std::max(r.max_obs_dev, RowDev(env->observation(), episode.obs.Row(t)));
    env->StepCommand(std::vector<double>(commands.Row(t), commands.Row(t) + commands.cols));
    const double* want = t + 1 < r.steps ? episode.states.Row(t + 1) : episode.final_state.data();
    const double dev = RowDev(env->GetState(), want);
    if (dev > 0 && r.first_deviating_step < 0) r.first_deviating_step = t + 1;
    r.max_state_dev = std::max(r.max_state_dev, dev);
  }
  r.success_step = env->success_step();
  return r;
}

std::unique_ptr<tasks::Env> ReplayToStep(const tasks::Task& task, const DemoEpisode& episode, int step) {
  APPL_CHECK(step >= 0 && step <= episode.steps(), "replay of demo_", episode.index, " to step ", step,
             ": must lie in [0, ", episode.steps(), "]");
  std::unique_ptr<tasks::Env> env = task.MakeEnv(episode.layout);
  env->Reset();
  const h5::Matrix& commands = episode.commands;
  for (int t = 0; t < step; ++t)
    env->StepCommand(std::vector<double>(commands.Row(t), commands.Row(t) + commands.cols));
  return env;
}

IkReplayResult ReplayThroughIk(const tasks::panda::LongHorizonTask& task, const DemoEpisode& episode,
                               const tasks::panda::PostureSet& postures, int extra_steps) {
  APPL_CHECK(extra_steps >= 0, "IK replay: extra_steps ", extra_steps, " must be >= 0");
  APPL_CHECK(episode.extra.count(kCommandsDataset), "IK replay of demo_", episode.index,
             ": the episode has no joint_commands (not a long-horizon demonstration)");
  const h5::Matrix& joints = episode.extra.at(kCommandsDataset);
  APPL_CHECK(episode.actions.cols == tasks::panda::PandaAction::kDim, "IK replay of demo_", episode.index,
             ": actions have ", episode.actions.cols, " columns, expected ", tasks::panda::PandaAction::kDim);
  IkReplayResult r;
  r.episode = episode.index;
  r.steps = episode.steps();
  r.stored_success_step = episode.success_step;
  tasks::panda::PandaEnv env(task, tasks::panda::PandaLayout::FromJson(episode.layout));
  env.set_postures(postures);
  env.Reset();
  env.SetState(std::vector<double>(episode.states.Row(0), episode.states.Row(0) + episode.states.cols));
  std::array<double, tasks::panda::PandaAction::kDim> a{};
  for (int t = 0; t < r.steps + extra_steps && !env.done(); ++t) {
    const int row = std::min(t, r.steps - 1);
    std::copy(episode.actions.Row(row), episode.actions.Row(row) + a.size(), a.begin());
    env.Step(tasks::panda::PandaAction::FromArray(a));
    if (!env.last_ik().converged) ++r.ik_not_converged;
    if (t < r.steps) {
      const double* c = joints.Row(t);
      for (int i = 0; i < 7; ++i)
        r.max_joint_dev = std::max(r.max_joint_dev, std::fabs(env.last_ik().command[i] - c[i]));
    }
  }
  r.success_step = env.success_step();
  r.warnings = env.warning_count();
  return r;
}

tasks::panda::PostureSet DemoPostures(const std::vector<DemoEpisode>& episodes, int stride) {
  APPL_CHECK(stride >= 1, "posture stride ", stride, " must be >= 1");
  std::vector<tasks::panda::JointVector> postures;
  for (const DemoEpisode& e : episodes) {
    APPL_CHECK(e.extra.count(kCommandsDataset), "demo_", e.index, " has no joint_commands");
    const h5::Matrix& joints = e.extra.at(kCommandsDataset);
    for (int t = 0; t < joints.rows; t += stride) {
      tasks::panda::JointVector q;
      for (int i = 0; i < 7; ++i) q[i] = joints.Row(t)[i];
      postures.push_back(q);
    }
  }
  return tasks::panda::PostureSet(std::move(postures));
}

ReplayResult Replay(const DemoReader& reader, const DemoEpisode& episode) {
  return Replay(reader.task(), episode);
}

}  // namespace appl::data
