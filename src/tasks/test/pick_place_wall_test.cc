#include <gtest/gtest.h>

#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

const SingleSkillTask& T() { return FindSingleSkillTask("pick-place-wall"); }

TEST(PickPlaceWallTest, SuccessWhenPuckWithinSevenCentimetresOfGoal) {
  SingleSkillEnv env(T(), T().Layouts("dev")[0]);
  const auto goal = env.Field("goal_pos");
  // puck 6.9 cm below the goal, floating (velocities zeroed): success
  testing::SetJointQpos(env, "puck_free", {goal[0], goal[1], goal[2] - 0.069, 1, 0, 0, 0});
  env.Step({0, 0, 0, -1});
  EXPECT_LT(env.Metric("object_goal_dist"), 0.07);
  EXPECT_TRUE(env.success());
  // 7.5 cm away: not yet
  testing::SetJointQpos(env, "puck_free", {goal[0] + 0.075, goal[1], goal[2], 1, 0, 0, 0});
  EXPECT_FALSE(env.success());
  EXPECT_NEAR(env.Metric("object_goal_dist"), 0.075, 1e-9);
  EXPECT_EQ(env.Metric("success"), 0.0);
}

TEST(PickPlaceWallTest, PuckOnTableIsNotSuccessAndNotGrasped) {
  SingleSkillEnv env(T(), T().Layouts("test")[0]);
  testing::Hold(env, 10);
  EXPECT_FALSE(env.success());
  EXPECT_NEAR(env.Metric("object_height"), 0.02, 1e-3);
  EXPECT_EQ(env.Metric("grasped"), 0.0);
  // the observation carries the wall geometry
  EXPECT_EQ(env.Field("wall_half_size"), (std::vector<double>{0.12, 0.01, 0.06}));
  EXPECT_EQ(env.Field("empty_pos"), (std::vector<double>{0, 0, 0}));
}

}  // namespace
}  // namespace appl::tasks
