#include <gtest/gtest.h>

#include <cmath>

#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

const SingleSkillTask& T() { return FindSingleSkillTask("assembly"); }

// The wrench's body frame is the ring centre, so its freejoint qpos places the ring.
void PlaceRing(SingleSkillEnv& env, double x, double y, double z) {
  testing::SetJointQpos(env, "wrench_free", {x, y, z, 1, 0, 0, 0});
}

// Number of contacts between the peg and any geom of the wrench.
int PegWrenchContacts(const SingleSkillEnv& env) {
  const int peg = env.model().GeomId("peg");
  const int wrench = env.model().BodyId("wrench");
  int n = 0;
  for (int i = 0; i < env.d()->ncon; ++i) {
    const mjContact& c = env.d()->contact[i];
    const int other = c.geom1 == peg ? c.geom2 : c.geom2 == peg ? c.geom1 : -1;
    if (other >= 0 && env.m()->geom_bodyid[other] == wrench) ++n;
  }
  return n;
}

TEST(AssemblyTest, SuccessWhenRingAroundPegBelowItsTop) {
  SingleSkillEnv env(T(), T().Layouts("dev")[0]);
  const auto goal = env.Field("goal_pos");
  EXPECT_DOUBLE_EQ(goal[2], 0.1);
  // ring centred 5 mm off the peg axis, 2 cm below the peg top: clear of the peg, success
  PlaceRing(env, goal[0] + 0.005, goal[1], goal[2] - 0.02);
  EXPECT_NEAR(env.Metric("ring_target_xy_err"), 0.005, 1e-9);
  EXPECT_NEAR(env.Metric("ring_below_target"), 0.02, 1e-9);
  EXPECT_NEAR(env.Metric("ring_height"), 0.08, 1e-9);
  EXPECT_EQ(env.Metric("success"), 1.0);
  EXPECT_EQ(PegWrenchContacts(env), 0);
  env.Step({0, 0, 0, -1});  // falling freely for one step keeps it around the peg
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.success_step(), 1);
}

TEST(AssemblyTest, RingAbovePegTopIsNotSuccess) {
  SingleSkillEnv env(T(), T().Layouts("test")[3]);
  const auto goal = env.Field("goal_pos");
  // centred but 5 mm above the peg top
  PlaceRing(env, goal[0], goal[1], goal[2] + 0.005);
  EXPECT_NEAR(env.Metric("ring_target_xy_err"), 0.0, 1e-9);
  EXPECT_NEAR(env.Metric("ring_below_target"), -0.005, 1e-9);
  EXPECT_EQ(env.Metric("success"), 0.0);
  // exactly at the peg top: the height condition is strict
  PlaceRing(env, goal[0], goal[1], goal[2]);
  EXPECT_EQ(env.Metric("ring_below_target"), 0.0);
  EXPECT_EQ(env.Metric("success"), 0.0);
  // 1.5 cm up and falling freely for one step: still above the top
  PlaceRing(env, goal[0], goal[1], goal[2] + 0.015);
  env.Step({0, 0, 0, -1});
  EXPECT_FALSE(env.success());
  EXPECT_LT(env.Metric("ring_below_target"), 0.0);
}

TEST(AssemblyTest, HorizontalToleranceIsTwoCentimetres) {
  // Predicate only (no stepping): a ring this far off the axis at this height would
  // overlap the peg, which does not matter for evaluating a hand-made state.
  SingleSkillEnv env(T(), T().Layouts("dev")[12]);
  const auto goal = env.Field("goal_pos");
  const double d = std::sqrt(0.5);
  PlaceRing(env, goal[0] + 0.019 * d, goal[1] - 0.019 * d, goal[2] - 0.01);
  EXPECT_NEAR(env.Metric("ring_target_xy_err"), 0.019, 1e-9);
  EXPECT_EQ(env.Metric("success"), 1.0);
  PlaceRing(env, goal[0] + 0.021 * d, goal[1] - 0.021 * d, goal[2] - 0.01);
  EXPECT_NEAR(env.Metric("ring_target_xy_err"), 0.021, 1e-9);
  EXPECT_EQ(env.Metric("success"), 0.0);
  // on the table in front of the peg: low enough, but far off the axis
  PlaceRing(env, goal[0], goal[1] - 0.08, 0.01);
  EXPECT_NEAR(env.Metric("ring_target_xy_err"), 0.08, 1e-9);
  EXPECT_EQ(env.Metric("success"), 0.0);
  EXPECT_EQ(PegWrenchContacts(env), 0);
}

TEST(AssemblyTest, RingClearsPegByNineMillimetres) {
  SingleSkillEnv env(T(), T().Layouts("dev")[0]);
  const auto goal = env.Field("goal_pos");
  // ring half-way down the peg: 8 mm off the axis it is clear, 10.5 mm off it overlaps
  PlaceRing(env, goal[0], goal[1] + 0.008, 0.05);
  EXPECT_EQ(PegWrenchContacts(env), 0);
  PlaceRing(env, goal[0] - 0.008, goal[1], 0.05);
  EXPECT_EQ(PegWrenchContacts(env), 0);
  PlaceRing(env, goal[0], goal[1] + 0.0105, 0.05);
  EXPECT_GT(PegWrenchContacts(env), 0);
}

TEST(AssemblyTest, InitialSceneMatchesLayout) {
  const Layout l = T().Layouts("test")[60];  // an E cell
  SingleSkillEnv env(T(), l);
  testing::Hold(env, 10);
  EXPECT_FALSE(env.success());
  EXPECT_EQ(env.Metric("grasped"), 0.0);
  const auto ring = env.Field("ring_pos");
  EXPECT_NEAR(ring[0], l.factors[0], 1e-3);
  EXPECT_NEAR(ring[1], 0.6, 1e-3);
  EXPECT_NEAR(ring[2], 0.01, 1e-3);
  EXPECT_NEAR(env.Metric("ring_height"), 0.01, 1e-3);
  EXPECT_NEAR(env.Metric("ring_below_target"), 0.09, 1e-3);
  // the wrench slot is the handle grasp point, 11.5 cm in +x from the ring centre
  const auto grasp = env.Field("wrench_pos");
  EXPECT_NEAR(grasp[0] - ring[0], 0.115, 1e-3);
  EXPECT_NEAR(grasp[1], 0.6, 1e-3);
  EXPECT_NEAR(grasp[2], 0.015, 1e-3);
  EXPECT_NEAR(env.Field("wrench_quat")[0], 1.0, 1e-4);
  EXPECT_EQ(env.Field("goal_pos"), (std::vector<double>{l.factors[1], 0.8, 0.1}));
  EXPECT_EQ(env.Field("empty_pos"), (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(env.Field("empty_quat"), (std::vector<double>{0, 0, 0, 0}));
  // total wrench mass 0.22 kg
  EXPECT_NEAR(env.m()->body_subtreemass[env.model().BodyId("wrench")], 0.22, 1e-9);
}

TEST(AssemblyTest, ExpertCarriesWrenchInAGraspAndDropsItOverThePeg) {
  SingleSkillEnv env(T(), T().Layouts("dev")[45]);  // an E cell
  auto expert = T().MakeExpert();
  expert->Reset(env);
  bool saw_lifted = false;
  while (!env.done()) {
    env.Step(expert->Act(env));
    if (env.Metric("ring_height") > 0.05) {
      saw_lifted = true;
      ASSERT_EQ(env.Metric("grasped"), 1.0) << "step " << env.step_count();
    }
  }
  EXPECT_TRUE(saw_lifted);
  EXPECT_TRUE(env.success());
  EXPECT_GT(env.Metric("ring_below_target"), 0.0);
  EXPECT_LT(env.Metric("ring_target_xy_err"), 0.009);
  EXPECT_EQ(env.warning_count(), 0);
}

}  // namespace
}  // namespace appl::tasks
