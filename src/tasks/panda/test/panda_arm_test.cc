// The simulated arm: gravity compensation, the gripper command, grasps that hold during
// transport through the IK, and bit-exact restore in the middle of a grasp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "appl/sim/model.h"
#include "appl/sim/state.h"
#include "appl/tasks/panda/arm.h"
#include "appl/tasks/panda/ik.h"
#include "appl/tasks/panda/scene.h"
#include "appl/testing/expect_throws.h"

namespace appl::tasks::panda {
namespace {

// The robot and one 4 cm, 0.2 kg block at the world origin, driven through the IK.
struct Rig {
  sim::Model model;
  sim::Data data;
  PandaArm arm;
  PandaIk ik;
  int block;
  Eigen::Vector3d target;  // current TCP target (TCP pointing down, yaw 0)
  double gripper = -1;

  static std::string Scene() {
    PandaSceneBuilder s("panda-rig");
    s.AddBlock("block", {0, 0, 0.02}, 0.0, {0.02, 0.02, 0.02}, 0.2, "red");
    return s.ToString();
  }
  Rig()
      : model(sim::Model::FromXmlString(Scene())),
        data(model),
        arm(model),
        block(model.BodyId("block")) {
    mj_resetData(m(), d());
    arm.SetConfiguration(d(), PandaSpec::Rest(), PandaSpec::kFingerTravel);
    PandaArm::Refresh(m(), d());
    target = arm.TcpPos(d());
  }
  const mjModel* m() const { return model.get(); }
  mjData* d() { return data.get(); }

  void Step() {
    const IkResult r = ik.Solve(target, TcpDown(0.0), arm.JointPos(d()));
    arm.ControlStep(m(), d(), r.command, gripper);
  }
  // Moves the target in a straight line at `speed` (m/s), calling `each` after every step;
  // then holds it for `hold` steps.
  template <typename F>
  void MoveTo(const Eigen::Vector3d& goal, double speed, int hold, F each) {
    for (;;) {
      const Eigen::Vector3d delta = goal - target;
      const double step = speed * PandaSpec::kControlDt;
      const bool at = delta.norm() <= step;
      target = at ? goal : Eigen::Vector3d(target + delta * (step / delta.norm()));
      Step();
      each();
      if (at) break;
    }
    for (int i = 0; i < hold; ++i) {
      Step();
      each();
    }
  }
  void MoveTo(const Eigen::Vector3d& goal, double speed, int hold) {
    MoveTo(goal, speed, hold, [] {});
  }
  // Block centre in the TCP frame (m).
  Eigen::Vector3d BlockInTcp() {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3d>(d()->xpos + 3 * block);
    return arm.TcpRot(d()).transpose() * (p - arm.TcpPos(d()));
  }
  // Descends on the block, closes and lifts it to 0.15 m.
  void GraspAndLift() {
    MoveTo({0, 0, 0.02}, 0.1, 6);
    gripper = 1;
    MoveTo({0, 0, 0.02}, 0.1, 8);
    MoveTo({0, 0, 0.15}, 0.1, 8);
  }
};

TEST(PandaArmTest, GravityCompensationHoldsTheRestPose) {
  Rig rig;
  for (int i = 0; i < 40; ++i) rig.arm.ControlStep(rig.m(), rig.d(), PandaSpec::Rest(), -1.0);
  EXPECT_LT((rig.arm.JointPos(rig.d()) - PandaSpec::Rest()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(sim::TotalWarnings(rig.d()), 0);
  // the same 2 s without the compensation: the PD alone sags visibly under gravity
  Rig bare;
  bare.arm.SetCommand(bare.d(), PandaSpec::Rest(), -1.0);
  for (int i = 0; i < 40 * PandaSpec::kSubsteps; ++i) mj_step(bare.m(), bare.d());
  EXPECT_GT((bare.arm.JointPos(bare.d()) - PandaSpec::Rest()).cwiseAbs().maxCoeff(), 5e-3);
}

TEST(PandaArmTest, GripperCommandMapsToFingerTargets) {
  EXPECT_DOUBLE_EQ(PandaSpec::FingerTarget(-1.0), 0.04);
  EXPECT_DOUBLE_EQ(PandaSpec::FingerTarget(1.0), -0.01);
  EXPECT_DOUBLE_EQ(PandaSpec::FingerTarget(0.0), 0.015);
  Rig rig;
  rig.target = {0.0, 0.0, 0.25};  // clear of the block
  for (int i = 0; i < 20; ++i) rig.Step();
  EXPECT_NEAR(rig.arm.GripperWidth(rig.d()), 0.08, 1e-3);
  EXPECT_DOUBLE_EQ(rig.arm.GripperCommand(rig.d()), -1.0);
  rig.gripper = 1;
  for (int i = 0; i < 20; ++i) rig.Step();
  EXPECT_LT(rig.arm.GripperWidth(rig.d()), 1e-3);  // closed on nothing: pads meet
  EXPECT_DOUBLE_EQ(rig.arm.GripperCommand(rig.d()), 1.0);
  APPL_EXPECT_THROWS_MESSAGE(
      rig.arm.SetCommand(rig.d(), PandaSpec::Rest(), 1.5), Error,
      "gripper command: expected a value in [-1, 1] (+1 closes, -1 opens), got 1.5");
  EXPECT_EQ(sim::TotalWarnings(rig.d()), 0);
}

TEST(PandaArmTest, GraspedBlockDoesNotSlipDuringTransport) {
  for (double speed : {0.10, 0.15, 0.20}) {
    Rig rig;
    rig.GraspAndLift();
    ASSERT_TRUE(rig.arm.BothPadsTouchBody(rig.m(), rig.d(), rig.block));
    EXPECT_NEAR(rig.arm.GripperWidth(rig.d()), 0.04, 2e-3);  // squeezing the 4 cm block
    const Eigen::Vector3d held = rig.BlockInTcp();
    EXPECT_LT(held.norm(), 1e-3);  // held at the TCP
    // 0.37 m of transport (2.7-5 s): sideways, diagonally up, then back down
    double slip = 0;
    auto track = [&] { slip = std::max(slip, (rig.BlockInTcp() - held).norm()); };
    rig.MoveTo({0.0, 0.15, 0.15}, speed, 0, track);
    rig.MoveTo({0.08, 0.05, 0.22}, speed, 0, track);
    rig.MoveTo({-0.05, 0.0, 0.12}, speed, 6, track);
    EXPECT_LT(slip, 2e-3) << "speed " << speed;  // measured: 0.21, 0.30, 0.39 mm
    EXPECT_TRUE(rig.arm.BothPadsTouchBody(rig.m(), rig.d(), rig.block));
    EXPECT_EQ(sim::TotalWarnings(rig.d()), 0) << sim::FormatWarnings(sim::DataWarnings(rig.d()));
  }
}

TEST(PandaArmTest, HeldBlockDoesNotCreepWhileStill) {
  Rig rig;
  rig.GraspAndLift();
  const Eigen::Vector3d held = rig.BlockInTcp();
  for (int i = 0; i < 100; ++i) rig.Step();  // 5 s
  EXPECT_LT((rig.BlockInTcp() - held).norm(), 1e-4);  // measured: 0.002 mm
}

TEST(PandaArmTest, RestoredStateStepsBitExactlyDuringAGrasp) {
  Rig rig;
  rig.GraspAndLift();
  rig.target = {0.05, 0.1, 0.2};
  for (int i = 0; i < 3; ++i) rig.Step();
  const std::vector<double> saved = sim::GetState(rig.m(), rig.d());
  for (int i = 0; i < 10; ++i) rig.Step();
  const std::vector<double> a = sim::GetState(rig.m(), rig.d());
  // restore into fresh data and take the same steps
  Rig other;
  sim::SetState(other.m(), other.d(), saved);
  other.target = rig.target;
  other.gripper = rig.gripper;
  for (int i = 0; i < 10; ++i) other.Step();
  const std::vector<double> b = sim::GetState(other.m(), other.d());
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), sizeof(double) * a.size()));
}

}  // namespace
}  // namespace appl::tasks::panda
