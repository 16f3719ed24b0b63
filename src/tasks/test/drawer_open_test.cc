#include <gtest/gtest.h>

#include <cmath>

#include "appl/sim/state.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

const SingleSkillTask& T() { return FindSingleSkillTask("drawer-open"); }
constexpr double kTravel = 0.16;

Layout Custom(Cell cell, double x, double yaw_deg) {
  Layout l;
  l.task = "drawer-open";
  l.split = "custom";
  l.cell = cell;
  l.factors = {x, yaw_deg};
  return l;
}

void SetProgress(SingleSkillEnv& env, double p) { testing::SetJointQpos(env, "drawer_slide", {p * kTravel}); }

/// Drawer at progress p moving at `speed` m/s (+: opening), everything else at rest.
void SetDrawer(SingleSkillEnv& env, double p, double speed) {
  std::vector<double> s = env.GetState();
  const int nq = env.m()->nq;
  for (int i = 0; i < env.m()->nv; ++i) s[1 + nq + i] = 0.0;
  s[1 + env.model().JointQposAdr("drawer_slide")] = p * kTravel;
  s[1 + nq + env.model().JointDofAdr("drawer_slide")] = speed;
  env.SetState(s);
}

/// Raises the hand out of the way of an open drawer (at home it reaches the face top).
void LiftHand(SingleSkillEnv& env) {
  for (int i = 0; i < 15; ++i) env.Step({0, 0, 1, -1});
}

TEST(DrawerOpenTest, GeometryFollowsTheSampledPose) {
  const double x = 0.085, yaw_deg = -35.0, yaw = yaw_deg * M_PI / 180;
  SingleSkillEnv env(T(), Custom(Cell::kEHL, x, yaw_deg));
  const Eigen::Vector3d out(std::sin(yaw), -std::cos(yaw), 0);  // opening direction
  // cabinet origin and heading
  const auto cab = env.Field("cabinet_pos");
  EXPECT_NEAR(cab[0], x, 1e-12);
  EXPECT_NEAR(cab[1], 0.88, 1e-12);
  EXPECT_NEAR(cab[2], 0.0, 1e-12);
  const auto heading = env.Field("cabinet_yaw");
  EXPECT_NEAR(heading[0], std::cos(yaw), 1e-12);
  EXPECT_NEAR(heading[1], std::sin(yaw), 1e-12);
  const auto q = env.Field("cabinet_quat");
  EXPECT_NEAR(q[0], std::cos(yaw / 2), 1e-9);
  EXPECT_NEAR(q[3], std::sin(yaw / 2), 1e-9);
  EXPECT_EQ(env.Field("handle_quat"), q);
  // closed: handle 0.174 in front of the origin at height 0.09
  auto h = env.Field("handle_pos");
  const Eigen::Vector3d handle0(h[0], h[1], h[2]);
  const Eigen::Vector3d want0 = Eigen::Vector3d(x, 0.88, 0.09) + 0.174 * out;
  EXPECT_LT((handle0 - want0).norm(), 1e-9);
  // the goal is the handle at 80% of the travel, along the rotated slide axis
  const auto g = env.Field("goal_pos");
  const Eigen::Vector3d goal(g[0], g[1], g[2]);
  EXPECT_LT((goal - (want0 + 0.8 * kTravel * out)).norm(), 1e-9);
  EXPECT_NEAR(env.Metric("handle_goal_dist"), 0.8 * kTravel, 1e-9);
  // half open: the handle has moved 8 cm along the opening direction
  SetProgress(env, 0.5);
  h = env.Field("handle_pos");
  EXPECT_LT((Eigen::Vector3d(h[0], h[1], h[2]) - (want0 + 0.08 * out)).norm(), 1e-9);
}

TEST(DrawerOpenTest, ClosedDrawerStaysClosedAndIsNotSuccess) {
  SingleSkillEnv env(T(), T().Layouts("dev")[0]);
  testing::Hold(env, 30);
  EXPECT_NEAR(env.Metric("drawer_progress"), 0.0, 1e-6);
  EXPECT_EQ(env.Metric("hold_steps"), 0.0);
  EXPECT_EQ(env.Metric("joint_valid"), 1.0);
  EXPECT_FALSE(env.success());
  EXPECT_EQ(env.Field("handle_pos").size(), 3u);
}

TEST(DrawerOpenTest, SuccessNeedsThreeConsecutiveOpenSteps) {
  SingleSkillEnv env(T(), T().Layouts("test")[5]);
  LiftHand(env);
  SetProgress(env, 0.8);
  // at the goal opening the handle is at the goal
  EXPECT_NEAR(env.Metric("handle_goal_dist"), 0.0, 1e-9);
  EXPECT_NEAR(env.Metric("drawer_progress"), 0.8, 1e-12);
  EXPECT_FALSE(env.success());  // the restored state itself does not count
  testing::Hold(env, 1);
  EXPECT_EQ(env.Metric("hold_steps"), 1.0);
  EXPECT_FALSE(env.success());
  testing::Hold(env, 1);
  EXPECT_EQ(env.Metric("hold_steps"), 2.0);
  EXPECT_FALSE(env.success());
  EXPECT_EQ(env.Metric("success"), 0.0);
  testing::Hold(env, 1);
  EXPECT_EQ(env.Metric("hold_steps"), 3.0);
  EXPECT_EQ(env.Metric("joint_valid"), 1.0);
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.Metric("success"), 1.0);
  EXPECT_EQ(env.success_step(), 3);
  EXPECT_NEAR(env.Metric("drawer_progress"), 0.8, 1e-3);  // nothing moves it
}

TEST(DrawerOpenTest, JustBelowTheThresholdIsNeverSuccess) {
  SingleSkillEnv env(T(), T().Layouts("dev")[20]);
  LiftHand(env);
  SetProgress(env, 0.74);
  testing::Hold(env, 20);
  EXPECT_NEAR(env.Metric("drawer_progress"), 0.74, 1e-3);
  EXPECT_EQ(env.Metric("hold_steps"), 0.0);
  EXPECT_FALSE(env.success());
  // 0.76 holds
  SetProgress(env, 0.76);
  testing::Hold(env, 3);
  EXPECT_TRUE(env.success());
  // fully open (against the stop) holds too
  SetProgress(env, 1.0);
  testing::Hold(env, 3);
  EXPECT_TRUE(env.success());
  EXPECT_LE(env.Metric("drawer_progress"), 1.01);
}

// Shoves the closed drawer into the case: lowers the bar between the open fingers, then
// drives the hand into the cabinet at full speed for `push_steps` steps.
void ShoveIn(SingleSkillEnv& env, int push_steps, double* min_p) {
  const auto yaw = env.Field("cabinet_yaw");
  const Eigen::Vector3d into(-yaw[1], yaw[0], 0);
  for (int t = 0; t < 80 + push_steps; ++t) {
    const auto h = env.Field("handle_pos");
    const auto tcp = env.Field("hand_pos");
    const Eigen::Vector3d handle(h[0], h[1], h[2]), hand(tcp[0], tcp[1], tcp[2]);
    Eigen::Vector3d a;
    if (t < 80) {  // finger pad 3 cm in front of the bar, at bar height
      const Eigen::Vector3d target = handle - 0.03 * into + Eigen::Vector3d(0, 0.052, -0.005);
      a = 10 * (target - hand);
      if (t < 40) a.z() = 10 * (handle.z() + 0.1 - hand.z());
    } else {
      a = into;
      a.z() = 10 * (handle.z() - 0.005 - hand.z());
    }
    env.Step({a.x(), a.y(), a.z(), -1});
    *min_p = std::min(*min_p, env.Metric("drawer_progress"));
  }
}

TEST(DrawerOpenTest, ShovedThroughTheBackTheEpisodeStaysFailedWhenOpenedLater) {
  SingleSkillEnv env(T(), T().Layouts("dev")[30]);
  double min_p = 0;
  ShoveIn(env, 40, &min_p);
  EXPECT_LT(min_p, -0.01);
  EXPECT_GT(min_p, -0.05);  // the rail and the joint limit hold it within a few mm
  EXPECT_EQ(env.Metric("joint_valid"), 0.0);
  // The expert then opens it: p passes 0.75 and holds, but the episode is invalid.
  auto expert = T().MakeExpert();
  expert->Reset(env);
  int max_hold = 0;
  for (int t = 0; t < 200; ++t) {
    env.Step(expert->Act(env));
    max_hold = std::max(max_hold, static_cast<int>(env.Metric("hold_steps")));
    ASSERT_FALSE(env.success()) << "step " << t;
  }
  EXPECT_GE(max_hold, 3);
  EXPECT_EQ(env.Metric("joint_valid"), 0.0);
  // The same opening from a fresh reset succeeds.
  env.Reset();
  expert->Reset(env);
  for (int t = 0; t < 200 && !env.success(); ++t) env.Step(expert->Act(env));
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.Metric("joint_valid"), 1.0);
}

TEST(DrawerOpenTest, ForcedPastTheOpenStopIsInvalidAndNotHeld) {
  SingleSkillEnv env(T(), T().Layouts("dev")[40]);
  LiftHand(env);
  // A sustained 1 kN opening force on the slide (hand-made; the hand cannot pull that
  // hard through its finger contact) drives the drawer about 3 mm past the open stop.
  std::vector<double> s = env.GetState();
  int force_off = -1;
  for (const auto& seg : sim::StateLayout(env.m()))
    if (seg.name == "qfrc_applied") force_off = seg.offset;
  ASSERT_GE(force_off, 0);
  s[1 + env.model().JointQposAdr("drawer_slide")] = 0.9 * kTravel;
  s[force_off + env.model().JointDofAdr("drawer_slide")] = 1000.0;
  env.SetState(s);
  testing::Hold(env, 10);
  EXPECT_GT(env.Metric("drawer_progress"), 1.01);
  EXPECT_LT(env.Metric("drawer_progress"), 1.04);
  EXPECT_EQ(env.Metric("hold_steps"), 0.0);
  EXPECT_EQ(env.Metric("joint_valid"), 0.0);
  EXPECT_FALSE(env.success());
  // Without the force the same opening is a success.
  SetProgress(env, 1.0);
  std::vector<double> s2 = env.GetState();
  s2[force_off + env.model().JointDofAdr("drawer_slide")] = 0.0;
  env.SetState(s2);
  testing::Hold(env, 3);
  EXPECT_TRUE(env.success());
}

TEST(DrawerOpenTest, ImpactsAtHandSpeedOnTheStopsStayValid) {
  SingleSkillEnv env(T(), T().Layouts("dev")[45]);
  LiftHand(env);
  SetDrawer(env, 0.9, 0.8);  // opening at the hand's top speed (1 cm per step)
  testing::Hold(env, 3);
  EXPECT_EQ(env.Metric("joint_valid"), 1.0);
  EXPECT_TRUE(env.success());
  SetDrawer(env, 0.1, -0.8);  // shut at the same speed: the rail and the limit stop it
  testing::Hold(env, 5);
  EXPECT_EQ(env.Metric("joint_valid"), 1.0);
  EXPECT_GE(env.Metric("drawer_progress"), -0.01);
  EXPECT_FALSE(env.success());
}

TEST(DrawerOpenTest, ExpertOpensTheMostRotatedCabinets) {
  for (const Layout& l : {Custom(Cell::kEHH, 0.1, 37.0), Custom(Cell::kELL, -0.1, -37.0),
                          Custom(Cell::kEHL, 0.1, -37.0), Custom(Cell::kELH, -0.1, 37.0)}) {
    SingleSkillEnv env(T(), l);
    auto expert = T().MakeExpert();
    const EpisodeRecord r = RunEpisode(env, *expert);
    ASSERT_TRUE(r.success) << l.factors[0] << ", " << l.factors[1];
    EXPECT_LT(r.steps, 150);
    EXPECT_EQ(r.warnings, 0);
    double min_p = 1.0;
    for (const auto& m : r.metrics) min_p = std::min(min_p, m[0]);
    EXPECT_GE(min_p, -0.01);
    EXPECT_EQ(env.Metric("joint_valid"), 1.0);
    EXPECT_GE(env.Metric("drawer_progress"), 0.75);
  }
}

}  // namespace
}  // namespace appl::tasks
