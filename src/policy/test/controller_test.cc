// PolicyController: a trained policy as the one Controller interface, on both suites.
#include "appl/policy/controller.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "appl/core/rng.h"
#include "appl/policy/rollout.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/registry.h"
#include "appl/tasks/single_skill.h"
#include "appl/testing/expect_throws.h"
#include "appl/testing/tiny_policy.h"

namespace appl::policy {
namespace {
TEST(PolicyControllerTest, DrivesASingleSkillEpisodeExactlyAsTheBatchedRollout) {
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask("drawer-open");
  const Policy policy = Policy::Load(testing::TrainTinyPolicy(task, "controller_single"));
  const tasks::Layout layout = task.Layouts("dev")[3];
  RolloutOptions opt;
  opt.seed = 9;
  const auto batched = RolloutLayouts(policy, task, {layout}, opt);

  PolicyController controller(policy, DeriveSeed("rollout", opt.seed, layout.seed, layout.index));
  tasks::SingleSkillEnv env(task, layout);
  tasks::RunOptions run;
  run.record = false;
  tasks::RunEpisode(env, controller, run);
  EXPECT_EQ(env.step_count(), batched[0].steps);
  EXPECT_EQ(env.metrics(), batched[0].final_metrics);  // bit for bit
  EXPECT_EQ(controller.chunks(), (env.step_count() + policy.n_action_steps() - 1) / policy.n_action_steps());
}

TEST(PolicyControllerTest, ActsOnTheLongHorizonSuiteWithinTheActionBounds) {
  const tasks::panda::LongHorizonTask& task = tasks::panda::FindLongHorizonTask("drawer-exchange");
  const Policy policy = Policy::Load(testing::TrainTinyPolicy(task, "controller_panda"));
  tasks::panda::PandaEnv env(task, task.NominalLayout());
  PolicyController controller(policy, 3);
  controller.Reset(env);
  std::vector<std::vector<double>> first;
  for (int t = 0; t < 12; ++t) {
    std::vector<double> a = controller.Act(env);
    ASSERT_EQ(a.size(), 10u);
    EXPECT_GE(a[9], -1.0);
    EXPECT_LE(a[9], 1.0);
    for (double v : a) EXPECT_TRUE(std::isfinite(v));
    env.Step(a);  // through the shared IK
    first.push_back(a);
  }
  EXPECT_EQ(controller.chunks(), (12 + policy.n_action_steps() - 1) / policy.n_action_steps());

  // A Reset starts the history and the noise afresh: from the same state, the same actions.
  env.Reset();
  controller.Reset(env);
  for (int t = 0; t < 12; ++t) {
    const std::vector<double> a = controller.Act(env);
    EXPECT_EQ(a, first[static_cast<size_t>(t)]) << "step " << t;
    env.Step(a);
  }
}

TEST(PolicyControllerTest, RefusesAnotherTasksEnv) {
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask("drawer-open");
  const Policy policy = Policy::Load(testing::TrainTinyPolicy(task, "controller_refuse"));
  const tasks::panda::LongHorizonTask& panda = tasks::panda::FindLongHorizonTask("drawer-exchange");
  tasks::panda::PandaEnv env(panda, panda.NominalLayout());
  PolicyController controller(policy, 0);
  APPL_EXPECT_THROWS_MESSAGE(controller.Reset(env), Error, "policy was trained on task 'drawer-open'");
}

}  // namespace
}  // namespace appl::policy
