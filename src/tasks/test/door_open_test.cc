#include <gtest/gtest.h>

#include <cmath>

#include "appl/sim/model.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

const SingleSkillTask& T() { return FindSingleSkillTask("door-open"); }

// Hinge angle for a door progress p (p = -q / 2).
double Q(double p) { return -2.0 * p; }

Layout Custom(Cell cell, double x, double yaw_deg) {
  Layout l;
  l.task = "door-open";
  l.split = "custom";
  l.cell = cell;
  l.factors = {x, yaw_deg};
  return l;
}

// Lifts the hand well above the safe (top at z = 0.30) so a hand-set door swings freely.
void LiftHand(SingleSkillEnv& env) {
  for (int i = 0; i < 22; ++i) env.Step({0, 0, 1, -1});
}

std::vector<double> Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

void ExpectNear(const std::vector<double>& a, const std::vector<double>& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], tol) << "element " << i;
}

TEST(DoorOpenTest, ClosedDoorAtResetIsNotSuccess) {
  SingleSkillEnv env(T(), T().Layouts("dev")[0]);
  testing::Hold(env, 5, 1.0);
  EXPECT_NEAR(env.Metric("door_progress"), 0.0, 1e-6);
  EXPECT_EQ(env.Metric("hold_steps"), 0.0);
  EXPECT_EQ(env.Metric("joint_valid"), 1.0);
  EXPECT_GT(env.Metric("handle_goal_dist"), 0.3);
  EXPECT_EQ(env.Metric("success"), 0.0);
  EXPECT_FALSE(env.success());
}

TEST(DoorOpenTest, OpenDoorMustHoldForThreeSteps) {
  SingleSkillEnv env(T(), T().Layouts("test")[3]);
  LiftHand(env);
  testing::SetJointQpos(env, "door_hinge", {Q(0.8)});
  EXPECT_FALSE(env.success());
  env.Step({0, 0, 0, -1});
  EXPECT_EQ(env.Metric("hold_steps"), 1.0);
  EXPECT_FALSE(env.success());
  env.Step({0, 0, 0, -1});
  EXPECT_EQ(env.Metric("hold_steps"), 2.0);
  EXPECT_FALSE(env.success());
  env.Step({0, 0, 0, -1});
  EXPECT_EQ(env.Metric("hold_steps"), 3.0);
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.Metric("success"), 1.0);
  EXPECT_EQ(env.success_step(), 3);
  // the door stays where it was left (damping only, no spring)
  EXPECT_NEAR(env.Metric("door_progress"), 0.8, 1e-6);
  EXPECT_LT(env.Metric("handle_goal_dist"), 1e-5);
}

TEST(DoorOpenTest, ProgressThresholdIsSeventyFivePercent) {
  SingleSkillEnv env(T(), T().Layouts("dev")[12]);
  LiftHand(env);
  testing::SetJointQpos(env, "door_hinge", {Q(0.74)});
  testing::Hold(env, 10);
  EXPECT_NEAR(env.Metric("door_progress"), 0.74, 1e-6);
  EXPECT_EQ(env.Metric("hold_steps"), 0.0);
  EXPECT_FALSE(env.success());
  EXPECT_EQ(env.success_step(), -1);

  testing::SetJointQpos(env, "door_hinge", {Q(0.76)});
  testing::Hold(env, 3);
  EXPECT_TRUE(env.success());
  // fully open (the -2 rad limit) counts too
  testing::SetJointQpos(env, "door_hinge", {Q(1.0)});
  testing::Hold(env, 3);
  EXPECT_NEAR(env.Metric("door_progress"), 1.0, 1e-3);
  EXPECT_TRUE(env.success());
}

// The predicate itself, on hand-set hinge angles within one episode (Env::SetState starts
// a new episode, so the episode memory is driven through the task instance directly).
class DoorOpenPredicateTest : public ::testing::Test {
 protected:
  DoorOpenPredicateTest()
      : layout_(T().Layouts("dev")[7]),
        model_(sim::Model::FromXmlString(T().BuildScene(layout_))),
        data_(model_),
        instance_(T().Bind(model_, layout_)),
        metrics_(T().info().metrics.size()),
        adr_(model_.JointQposAdr("door_hinge")) {
    mj_resetData(model_.get(), data_.get());
    mj_kinematics(model_.get(), data_.get());
    instance_->ResetEpisode(data_.get());
  }
  bool At(double p) {
    data_->qpos[adr_] = Q(p);
    mj_kinematics(model_.get(), data_.get());
    return instance_->Evaluate(data_.get(), metrics_.data());
  }
  double M(const std::string& name) const { return metrics_[T().info().MetricIndex(name)]; }

  Layout layout_;
  sim::Model model_;
  sim::Data data_;
  std::unique_ptr<TaskInstance> instance_;
  std::vector<double> metrics_;
  int adr_;
};

TEST_F(DoorOpenPredicateTest, HoldCounterRestartsWhenTheDoorDropsBelowThreshold) {
  EXPECT_FALSE(At(0.80));
  EXPECT_FALSE(At(0.90));
  EXPECT_FALSE(At(0.70));  // interrupts the hold
  EXPECT_EQ(M("hold_steps"), 0.0);
  EXPECT_FALSE(At(0.75));  // the boundary counts
  EXPECT_FALSE(At(1.01));
  EXPECT_TRUE(At(0.80));
  EXPECT_EQ(M("hold_steps"), 3.0);
  EXPECT_EQ(M("success"), 1.0);
  EXPECT_NEAR(M("door_progress"), 0.80, 1e-12);
  EXPECT_TRUE(At(0.85));  // still holding
  EXPECT_EQ(M("hold_steps"), 4.0);
}

TEST_F(DoorOpenPredicateTest, OneStepOutsideTheValidBandFailsTheEpisode) {
  EXPECT_FALSE(At(-0.005));  // inside the band
  EXPECT_EQ(M("joint_valid"), 1.0);
  EXPECT_FALSE(At(-0.02));  // past the closed end
  EXPECT_EQ(M("joint_valid"), 0.0);
  for (int i = 0; i < 6; ++i) EXPECT_FALSE(At(0.8)) << i;
  EXPECT_EQ(M("hold_steps"), 6.0);
  EXPECT_EQ(M("joint_valid"), 0.0);
  EXPECT_EQ(M("success"), 0.0);

  // a new episode forgets it; past the open end (p > 1.01) fails the same way
  instance_->ResetEpisode(data_.get());
  EXPECT_FALSE(At(1.02));
  EXPECT_EQ(M("hold_steps"), 0.0);  // above the success band too
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(At(0.9)) << i;
  instance_->ResetEpisode(data_.get());
  EXPECT_FALSE(At(0.9));
  EXPECT_FALSE(At(0.9));
  EXPECT_TRUE(At(0.9));
}

TEST(DoorOpenTest, ObservationCarriesHandleSafeGoalAndYaw) {
  const Layout l = Custom(Cell::kEHH, 0.09, 35.0);
  SingleSkillEnv env(T(), l);
  const double yaw = 35.0 * M_PI / 180.0;
  ExpectNear(env.Field("safe_yaw"), {std::cos(yaw), std::sin(yaw)}, 1e-12);
  ExpectNear(env.Field("safe_quat"), {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)}, 1e-9);
  // hinge axis at (door_x - 0.055, 0.815); the base centre is 0.22 along and 0.105 behind it
  const Eigen::Vector3d hinge(0.09 - 0.055, 0.815, 0);
  const Eigen::Vector3d rot_off(0.22 * std::cos(yaw) - 0.105 * std::sin(yaw),
                                0.22 * std::sin(yaw) + 0.105 * std::cos(yaw), 0);
  ExpectNear(env.Field("safe_pos"), Vec(hinge + rot_off), 1e-9);
  // the handle: 0.33 along the door from the hinge, 0.127 in front of it, 0.15 high
  auto handle_at = [&](double heading) {
    return Vec(hinge + Eigen::Vector3d(0.33 * std::cos(heading) + 0.127 * std::sin(heading),
                                       0.33 * std::sin(heading) - 0.127 * std::cos(heading),
                                       0.15));
  };
  ExpectNear(env.Field("handle_pos"), handle_at(yaw), 1e-9);
  ExpectNear(env.Field("handle_quat"), env.Field("safe_quat"), 1e-9);
  ExpectNear(env.Field("goal_pos"), handle_at(yaw - 1.6), 1e-9);
  EXPECT_EQ(env.Field("prev_handle_pos"), env.Field("handle_pos"));

  // at 80% travel the handle is at the goal and the panel has turned by -1.6 rad
  testing::SetJointQpos(env, "door_hinge", {-1.6});
  ExpectNear(env.Field("handle_pos"), env.Field("goal_pos"), 1e-9);
  EXPECT_LT(env.Metric("handle_goal_dist"), 1e-9);
  const double h = yaw - 1.6;
  ExpectNear(env.Field("handle_quat"), {std::cos(h / 2), 0, 0, std::sin(h / 2)}, 1e-9);
}

// Extreme layouts: both factors at the ends of every cell's intervals.
std::vector<Layout> CornerLayouts() {
  std::vector<Layout> out;
  const auto& f = T().info().factors;
  for (Cell c : kAllCells) {
    const Interval& x = CellInterval(f[0], c, 0);
    const Interval& y = CellInterval(f[1], c, 1);
    for (double xv : {x.lo, x.hi})
      for (double yv : {y.lo, y.hi}) out.push_back(Custom(c, xv, yv));
  }
  return out;
}

TEST(DoorOpenTest, HandleSwingStaysInsideTheHandWorkspace) {
  // The hand (mocap) workspace is x in [-0.5, 0.5], y in [0.40, 1.0]; the handle keeps
  // 5 cm clear of it over the whole swing, for every extreme layout.
  for (const Layout& l : CornerLayouts()) {
    SingleSkillEnv env(T(), l);
    for (int k = 0; k <= 20; ++k) {
      testing::SetJointQpos(env, "door_hinge", {-0.1 * k});
      const auto h = env.Field("handle_pos");
      EXPECT_GE(h[0], -0.45) << l.Id() << " q " << -0.1 * k;
      EXPECT_LE(h[0], 0.45) << l.Id() << " q " << -0.1 * k;
      EXPECT_GE(h[1], 0.45) << l.Id() << " q " << -0.1 * k;
      EXPECT_LE(h[1], 0.95) << l.Id() << " q " << -0.1 * k;
    }
  }
}

TEST(DoorOpenTest, ExpertOpensTheDoorInExtremeLayouts) {
  for (const Layout& l : CornerLayouts()) {
    if (GroupOf(l.cell) != Group::kE) continue;
    SingleSkillEnv env(T(), l);
    auto expert = T().MakeExpert();
    const EpisodeRecord rec = RunEpisode(env, *expert);
    EXPECT_TRUE(rec.success) << l.Id() << " (" << l.factors[0] << ", " << l.factors[1] << ")";
    EXPECT_LT(rec.success_step, 200) << l.Id();
    EXPECT_EQ(rec.warnings, 0) << l.Id();
    EXPECT_EQ(env.Metric("joint_valid"), 1.0) << l.Id();
  }
}

}  // namespace
}  // namespace appl::tasks
