#include <gtest/gtest.h>

#include <cmath>

#include "appl/tasks/single_skill.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

const SingleSkillTask& T() { return FindSingleSkillTask("stick-push"); }

constexpr double kThermosX0 = 0.2;  // thermos reference point at reset
constexpr double kStickHalfY = 0.02;
constexpr double kPadHalfY = 0.006;

Eigen::Vector3d GeomPos(const SingleSkillEnv& env, const char* name) {
  const int g = env.model().GeomId(name);
  return Eigen::Map<const Eigen::Vector3d>(env.d()->geom_xpos + 3 * g);
}

// Puts the stick (level, along x) so that its +y face presses 0.5 mm into the left pad.
void StickAgainstLeftPad(SingleSkillEnv& env, double z) {
  const Eigen::Vector3d pad = GeomPos(env, "pad_l");
  const double y = pad.y() - kPadHalfY - kStickHalfY + 0.0005;
  testing::SetJointQpos(env, "stick_free", {pad.x(), y, z, 1, 0, 0, 0});
}

// Moves the thermos so that its reference point is `dist` from the target (along x).
void ThermosAtDistance(SingleSkillEnv& env, double dist) {
  const auto goal = env.Field("goal_pos");
  const double dy = 0.6 - goal[1];
  ASSERT_GT(dist, std::abs(dy)) << "the thermos cannot get that close along x alone";
  const double x = goal[0] - std::sqrt(dist * dist - dy * dy);
  testing::SetJointQpos(env, "thermos_x", {x - kThermosX0});
}

TEST(StickPushTest, InitialStateIsNotSuccessAndThermosStaysPut) {
  const Layout layout = T().Layouts("test")[0];
  SingleSkillEnv env(T(), layout);
  testing::Hold(env, 20);
  EXPECT_FALSE(env.success());
  EXPECT_NEAR(env.Metric("stick_lift"), 0.0, 1e-3);
  EXPECT_EQ(env.Metric("stick_contact"), 0.0);
  EXPECT_EQ(env.Metric("grasp_ok"), 0.0);
  const double ty = layout.factors[1];
  EXPECT_NEAR(env.Metric("thermos_target_dist"), std::hypot(0.2, 0.6 - ty), 1e-9);
  // observation: stick at its layout position, thermos reference point, target
  const auto stick = env.Field("stick_pos");
  EXPECT_NEAR(stick[0], layout.factors[0], 1e-4);
  EXPECT_NEAR(stick[1], 0.6, 1e-4);
  EXPECT_NEAR(stick[2], 0.02, 1e-3);
  EXPECT_EQ(env.Field("thermos_pos"), (std::vector<double>{0.2, 0.6, 0.05}));
  EXPECT_EQ(env.Field("thermos_quat"), (std::vector<double>{1, 0, 0, 0}));
  EXPECT_EQ(env.Field("goal_pos"), (std::vector<double>{0.4, ty, 0.05}));
}

TEST(StickPushTest, SuccessNeedsThermosWithinTwelveCentimetres) {
  SingleSkillEnv env(T(), T().Layouts("dev")[0]);
  StickAgainstLeftPad(env, GeomPos(env, "pad_l").z());
  ThermosAtDistance(env, 0.119);
  EXPECT_EQ(env.Metric("stick_contact"), 1.0);
  EXPECT_EQ(env.Metric("grasp_ok"), 1.0);
  EXPECT_GT(env.Metric("stick_lift"), 0.1);
  EXPECT_NEAR(env.Metric("thermos_target_dist"), 0.119, 1e-9);
  EXPECT_EQ(env.Metric("success"), 1.0);
  // 2 mm further: still grasped, but too far
  ThermosAtDistance(env, 0.121);
  EXPECT_EQ(env.Metric("grasp_ok"), 1.0);
  EXPECT_NEAR(env.Metric("thermos_target_dist"), 0.121, 1e-9);
  EXPECT_EQ(env.Metric("success"), 0.0);
}

TEST(StickPushTest, SuccessNeedsStickLiftedByMoreThanOneCentimetre) {
  SingleSkillEnv env(T(), T().Layouts("dev")[1]);
  ThermosAtDistance(env, 0.07);
  // Hand lowered so that the pad centre is at z = 0.03.
  testing::SetJointQpos(env, "hand_z", {0.03 - (0.2 - 0.037)});
  ASSERT_NEAR(GeomPos(env, "pad_l").z(), 0.03, 1e-9);
  StickAgainstLeftPad(env, 0.029);  // 9 mm above its initial height
  EXPECT_EQ(env.Metric("stick_contact"), 1.0);
  EXPECT_NEAR(env.Metric("stick_lift"), 0.009, 1e-9);
  EXPECT_EQ(env.Metric("grasp_ok"), 0.0);
  EXPECT_EQ(env.Metric("success"), 0.0);
  StickAgainstLeftPad(env, 0.031);  // 11 mm
  EXPECT_NEAR(env.Metric("stick_lift"), 0.011, 1e-9);
  EXPECT_EQ(env.Metric("grasp_ok"), 1.0);
  EXPECT_EQ(env.Metric("success"), 1.0);
}

TEST(StickPushTest, SuccessNeedsTheHandTouchingTheStick) {
  SingleSkillEnv env(T(), T().Layouts("dev")[2]);
  ThermosAtDistance(env, 0.08);
  // Lifted stick held in the air between the open pads, touching nothing.
  const Eigen::Vector3d pad = GeomPos(env, "pad_l");
  testing::SetJointQpos(env, "stick_free", {pad.x(), 0.6, pad.z(), 1, 0, 0, 0});
  EXPECT_EQ(env.Metric("stick_contact"), 0.0);
  EXPECT_EQ(env.Metric("grasp_ok"), 0.0);
  EXPECT_EQ(env.Metric("success"), 0.0);
  // Touching the palm (its underside at 0.2 - 0.012) counts as contact.
  testing::SetJointQpos(env, "stick_free", {0.0, 0.6, 0.188 - 0.02 + 0.0005, 1, 0, 0, 0});
  EXPECT_EQ(env.Metric("stick_contact"), 1.0);
  EXPECT_EQ(env.Metric("success"), 1.0);
  // Stick lying on the table right beside the target is not success either.
  testing::SetJointQpos(env, "stick_free", {0.0, 0.6, 0.02, 1, 0, 0, 0});
  EXPECT_EQ(env.Metric("stick_contact"), 0.0);
  EXPECT_EQ(env.Metric("success"), 0.0);
}

TEST(StickPushTest, ExpertPushesWithTheStickHeldInBothPads) {
  for (const Layout& l : {T().Layouts("test")[0], T().Layouts("test")[99]}) {
    SingleSkillEnv env(T(), l);
    auto expert = T().MakeExpert();
    const EpisodeRecord r = RunEpisode(env, *expert);
    ASSERT_TRUE(r.success) << l.Id();
    EXPECT_LT(r.success_step, 250) << l.Id();
    EXPECT_TRUE(env.gripper().BothPadsTouchBody(env.m(), env.d(), env.model().BodyId("stick")));
    EXPECT_GT(env.Metric("stick_lift"), 0.02) << l.Id();
    // The thermos went along +x, stayed on its line and did not rotate.
    const auto th = env.Field("thermos_pos");
    EXPECT_GT(th[0], 0.28);
    EXPECT_NEAR(th[1], 0.6, 0.005);
    EXPECT_EQ(env.Field("thermos_quat"), (std::vector<double>{1, 0, 0, 0}));
    // The stick stayed level in the grasp (quaternion close to identity: < ~3 degrees).
    EXPECT_GT(std::abs(env.Field("stick_quat")[0]), std::cos(0.5 * 3.0 * M_PI / 180.0));
  }
}

}  // namespace
}  // namespace appl::tasks
