#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "appl/tasks/single_skill.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

const SingleSkillTask& T() { return FindSingleSkillTask("peg-insert-side"); }

// The peg moves on three slides whose coordinates are offsets from its initial centre
// (0, peg_y, 0.015); its head is 0.1 m from the centre toward -x.  Places the head at
// world point `head` (velocities zeroed).
void PlaceHead(SingleSkillEnv& env, const Eigen::Vector3d& head) {
  const double peg_y = env.layout().factors[0];
  const Eigen::Vector3d centre = head + Eigen::Vector3d(0.1, 0, 0);
  testing::SetJointQpos(env, "peg_x", {centre.x()});
  testing::SetJointQpos(env, "peg_y", {centre.y() - peg_y});
  testing::SetJointQpos(env, "peg_z", {centre.z() - 0.015});
}

Eigen::Vector3d Goal(const SingleSkillEnv& env) {
  const auto g = env.Field("goal_pos");
  return {g[0], g[1], g[2]};
}

TEST(PegInsertSideTest, InitialStateAndObservation) {
  const Layout l = T().Layouts("test")[0];
  SingleSkillEnv env(T(), l);
  testing::Hold(env, 10);
  EXPECT_FALSE(env.success());
  EXPECT_NEAR(env.Metric("peg_height"), 0.015, 1e-3);
  EXPECT_EQ(env.Metric("grasped"), 0.0);
  // grasp point, head and target
  const auto grasp = env.Field("peg_pos");
  EXPECT_NEAR(grasp[0], 0.03, 1e-6);
  EXPECT_NEAR(grasp[1], l.factors[0], 1e-6);
  EXPECT_NEAR(grasp[2], 0.025, 1e-3);
  const auto head = env.Field("peg_head_pos");
  EXPECT_NEAR(head[0], -0.1, 1e-6);
  EXPECT_NEAR(head[1], l.factors[0], 1e-6);
  EXPECT_EQ(env.Field("goal_pos"), (std::vector<double>{-0.27, l.factors[1], 0.13}));
  EXPECT_EQ(env.Field("peg_quat"), (std::vector<double>{1, 0, 0, 0}));
  EXPECT_EQ(env.Field("empty_pos"), (std::vector<double>{0, 0, 0}));
  EXPECT_EQ(env.Field("empty_quat"), (std::vector<double>{0, 0, 0, 0}));
  // the weighted error of the resting peg
  const Eigen::Vector3d d = Eigen::Vector3d(head[0], head[1], head[2]) - Goal(env);
  EXPECT_NEAR(env.Metric("peg_head_target_err"), std::hypot(d.x(), 2 * d.y(), 2 * d.z()), 1e-12);
  EXPECT_NEAR(env.Metric("peg_head_target_dist"), d.norm(), 1e-12);
}

TEST(PegInsertSideTest, BlockIsBuiltAtTheSampledY) {
  for (const Layout& l : {T().Layouts("dev")[0], T().Layouts("dev")[45]}) {
    SingleSkillEnv env(T(), l);
    const double y = l.factors[1];
    const double* left = env.m()->geom_pos + 3 * env.model().GeomId("block_left");
    const double* right = env.m()->geom_pos + 3 * env.model().GeomId("block_right");
    // the tunnel is the 6 cm gap between the side walls, centred on box_y
    EXPECT_NEAR(left[1] - 0.035, y + 0.03, 1e-12) << l.Id();
    EXPECT_NEAR(right[1] + 0.035, y - 0.03, 1e-12) << l.Id();
    EXPECT_NEAR(left[0], -0.3, 1e-12);
  }
}

TEST(PegInsertSideTest, SuccessWhenHeadAtTargetInsideTunnel) {
  SingleSkillEnv env(T(), T().Layouts("dev")[20]);
  const Eigen::Vector3d goal = Goal(env);
  PlaceHead(env, goal);
  EXPECT_NEAR(env.Metric("peg_head_target_err"), 0.0, 1e-9);
  EXPECT_EQ(env.Metric("success"), 1.0);
  // released in the tunnel, the peg drops onto the tunnel floor (z 0.10): still inside
  testing::Hold(env, 20);
  EXPECT_TRUE(env.success());
  EXPECT_NEAR(env.Metric("peg_height"), 0.115, 1e-3);
  // the head sits on the axis in x and y, so the error is twice its drop below the axis
  EXPECT_NEAR(env.Metric("peg_head_target_err"), 2 * (0.13 - env.Metric("peg_height")), 1e-6);
}

TEST(PegInsertSideTest, ErrorWeighsYAndZTwice) {
  SingleSkillEnv env(T(), T().Layouts("dev")[30]);
  const Eigen::Vector3d goal = Goal(env);
  // head 6 cm short of the target and 1.4 cm low (peg 1 mm above the tunnel floor):
  // weighted error hypot(0.06, 0.028) = 0.0662 -> success
  PlaceHead(env, goal + Eigen::Vector3d(0.06, 0, -0.014));
  EXPECT_NEAR(env.Metric("peg_head_target_err"), std::hypot(0.06, 0.028), 1e-9);
  env.Step({0, 0, 0, -1});
  EXPECT_TRUE(env.success());
  // 6.6 cm short: plain distance 0.0675 < 0.07, but weighted 0.0717 > 0.07 -> no success
  PlaceHead(env, goal + Eigen::Vector3d(0.066, 0, -0.014));
  EXPECT_NEAR(env.Metric("peg_head_target_dist"), std::hypot(0.066, 0.014), 1e-9);
  EXPECT_LT(env.Metric("peg_head_target_dist"), 0.07);
  EXPECT_NEAR(env.Metric("peg_head_target_err"), std::hypot(0.066, 0.028), 1e-9);
  EXPECT_EQ(env.Metric("success"), 0.0);
  env.Step({0, 0, 0, -1});
  EXPECT_FALSE(env.success());
  // aligned on the axis, the boundary lies 7 cm from the target along x
  PlaceHead(env, goal + Eigen::Vector3d(0.069, 0, 0));
  env.Step({0, 0, 0, -1});
  EXPECT_TRUE(env.success());
  PlaceHead(env, goal + Eigen::Vector3d(0.072, 0, 0));
  env.Step({0, 0, 0, -1});
  EXPECT_FALSE(env.success());
}

TEST(PegInsertSideTest, PegOrientationIsFixedByConstruction) {
  SingleSkillEnv env(T(), T().Layouts("dev")[1]);
  const double peg_y = env.layout().factors[0];
  // Sweep an open finger pad sideways across the peg's far (+x) end (pads 6 mm above the
  // table): a free box would turn about z; ours slides but keeps its orientation.
  auto toward = [&](double x, double y, double z) {
    const auto h = env.Field("hand_pos");
    auto c = [](double v) { return std::max(-1.0, std::min(1.0, v)); };
    env.Step({c(20 * (x - h[0])), c(20 * (y - h[1])), c(20 * (z - h[2])), -1.0});
  };
  for (int t = 0; t < 40; ++t) toward(0.11, peg_y, 0.1);
  for (int t = 0; t < 30; ++t) toward(0.11, peg_y, 0.02);
  for (int t = 0; t < 30; ++t) toward(0.11, peg_y + 0.08, 0.02);
  const auto head = env.Field("peg_head_pos");
  EXPECT_GT(std::abs(head[1] - peg_y) + std::abs(head[0] + 0.1), 0.01);  // it was moved
  EXPECT_EQ(env.Field("peg_quat"), (std::vector<double>{1, 0, 0, 0}));
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PegInsertSideTest, ExpertInsertsWithoutTouchingTheBlock) {
  // An extrapolated cell with the peg and the block far apart in y.
  Layout l = T().Layouts("test")[0];
  l.split = "custom";
  l.cell = Cell::kEHL;
  l.factors = {0.700, 0.425};
  SingleSkillEnv env(T(), l);
  auto expert = T().MakeExpert();
  expert->Reset(env);
  bool block_touched = false;
  while (!env.done()) {
    env.Step(expert->Act(env));
    const mjModel* m = env.m();
    const mjData* d = env.d();
    for (int i = 0; i < d->ncon; ++i) {
      for (int g : {d->contact[i].geom1, d->contact[i].geom2}) {
        const int other = g == d->contact[i].geom1 ? d->contact[i].geom2 : d->contact[i].geom1;
        const char* name = mj_id2name(m, mjOBJ_GEOM, g);
        if (name && std::string(name).rfind("block_", 0) == 0 && m->geom_bodyid[other] != 0)
          block_touched = true;
      }
    }
  }
  ASSERT_TRUE(env.success()) << "steps " << env.step_count();
  EXPECT_LT(env.success_step(), 200);
  EXPECT_EQ(env.Metric("grasped"), 1.0);
  // the head is at the mouth, the peg's end (2 cm beyond it) inside the tunnel
  EXPECT_LT(env.Field("peg_head_pos")[0], -0.199);
  EXPECT_FALSE(block_touched);
  EXPECT_EQ(env.warning_count(), 0);
}

}  // namespace
}  // namespace appl::tasks
