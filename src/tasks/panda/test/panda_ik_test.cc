// The action's 6D rotation and the shared IK: reach, redundancy resolution toward the
// posture set, the joint-speed step, determinism and input errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "appl/core/rng.h"
#include "appl/tasks/panda/action.h"
#include "appl/tasks/panda/ik.h"
#include "appl/testing/expect_throws.h"

namespace appl::tasks::panda {
namespace {

constexpr double kDeg = M_PI / 180;

JointVector Clip(const JointVector& q) {
  const JointVector margin = JointVector::Constant(0.01);
  return q.cwiseMax(PandaSpec::QMin() + margin).cwiseMin(PandaSpec::QMax() - margin);
}

TEST(PandaActionTest, SixDRoundTripAndGramSchmidt) {
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  EXPECT_LT((RotationFromSixD(SixDFromRotation(r)) - r).cwiseAbs().maxCoeff(), 1e-12);
  // a scaled, skewed pair still gives the rotation whose first column is the first vector
  const std::array<double, 6> raw = {2.0 * r(0, 0), 2.0 * r(1, 0), 2.0 * r(2, 0),
                                     r(0, 1) + 0.3 * r(0, 0), r(1, 1) + 0.3 * r(1, 0),
                                     r(2, 1) + 0.3 * r(2, 0)};
  const Eigen::Matrix3d g = RotationFromSixD(raw);
  EXPECT_LT((g - r).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(g.determinant(), 1.0, 1e-12);
  // the rest orientation is TcpDown(0)
  EXPECT_LT((TcpDown(0.0) - Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()).norm(), 1e-15);
  const PandaAction a = PandaAction::FromPose({0.1, -0.2, 0.3}, r, 0.5);
  const PandaAction b = PandaAction::FromArray(a.ToArray());
  EXPECT_EQ(a.ToArray(), b.ToArray());
}

TEST(PandaActionTest, BadActionsAreRejectedWithTheirField) {
  PandaAction a = PandaAction::FromPose({0, 0, 0.2}, TcpDown(0), 1.0);
  a.gripper = 1.5;
  APPL_EXPECT_THROWS_MESSAGE(a.Validate(), Error, "action gripper: expected a value in [-1, 1]");
  a.gripper = -1.0;
  a.pos.y() = std::nan("");
  APPL_EXPECT_THROWS_MESSAGE(a.Validate(), Error, "action pos[1]: expected a finite value");
  a.pos.y() = 0;
  a.rot6d = {1, 0, 0, -2, 0, 0};
  APPL_EXPECT_THROWS_MESSAGE(a.Validate(), Error, "rot6d: the two columns are parallel");
  a.rot6d = {0, 0, 0, 0, 1, 0};
  APPL_EXPECT_THROWS_MESSAGE(a.Validate(), Error, "rot6d: first column (0, 0, 0) has norm 0");
  a.rot6d = {1, 0, 0, 0, INFINITY, 0};
  APPL_EXPECT_THROWS_MESSAGE(a.Validate(), Error, "rot6d[4]: expected a finite value");
}

TEST(PandaIkTest, ReachesRandomWorkspaceTargetsFromRest) {
  // targets of configurations around the rest pose (the tabletop workspace), solved from rest
  const PandaIk ik;
  const PandaKinematics kin;
  Rng rng(DeriveSeed("panda-ik-workspace", 0));
  int worst = 0;
  for (int n = 0; n < 300; ++n) {
    JointVector q = PandaSpec::Rest();
    for (int i = 0; i < kArmDof; ++i) q[i] += rng.Uniform(-0.4, 0.4);
    q = Clip(q);
    const Eigen::Isometry3d t = kin.Tcp(q);
    const IkResult r = ik.Solve(t.translation(), t.linear(), PandaSpec::Rest());
    ASSERT_TRUE(r.converged) << "target " << n << ": " << r.pos_error << " m, " << r.rot_error
                             << " rad";
    const Eigen::Isometry3d got = kin.Tcp(r.solution);
    EXPECT_LT((got.translation() - t.translation()).norm(), 1e-3);
    EXPECT_LT(RotationError(t.linear(), got.linear()).norm(), 0.5 * kDeg);
    worst = std::max(worst, r.iterations);
  }
  EXPECT_LE(worst, 20);  // measured: 14
}

TEST(PandaIkTest, ReachesTargetsAcrossTheJointRangeFromNearby) {
  // anywhere in the joint range, from a start within 0.1 rad per joint of a solution
  const PandaIk ik;
  const PandaKinematics kin;
  Rng rng(DeriveSeed("panda-ik-range", 0));
  int reached = 0;
  const int n = 300;
  for (int k = 0; k < n; ++k) {
    JointVector q, q0;
    for (int i = 0; i < kArmDof; ++i) q[i] = rng.Uniform(PandaSpec::kQMin[i], PandaSpec::kQMax[i]);
    q = Clip(q);
    for (int i = 0; i < kArmDof; ++i) q0[i] = q[i] + rng.Uniform(-0.1, 0.1);
    q0 = Clip(q0);
    const Eigen::Isometry3d t = kin.Tcp(q);
    const IkResult r = ik.Solve(t.translation(), t.linear(), q0);
    EXPECT_LE(r.iterations, ik.options().max_iterations);
    if (r.pos_error < 1e-3 && r.rot_error < 0.5 * kDeg) ++reached;
  }
  EXPECT_GE(reached, n * 98 / 100);  // measured: 299 of 300
}

// A configuration with the rest TCP pose but the elbow swung out: the IK without posture
// pull, started from rest with joints 1 and 3 turned.
JointVector SwungElbow() {
  IkOptions o;
  o.nullspace_gain = 0;
  const PandaIk ik(o);
  const Eigen::Isometry3d t = PandaKinematics().Tcp(PandaSpec::Rest());
  JointVector start = PandaSpec::Rest();
  start[0] += 0.5;
  start[2] -= 0.6;
  const IkResult r = ik.Solve(t.translation(), t.linear(), start);
  EXPECT_TRUE(r.converged);
  return r.solution;
}

TEST(PandaIkTest, NullSpaceBiasPullsTowardTheNearestPosture) {
  const JointVector swung = SwungElbow();
  const JointVector rest = PandaSpec::Rest();
  ASSERT_GT((swung - rest).norm(), 0.5);
  const PandaKinematics kin;
  const Eigen::Isometry3d t = kin.Tcp(rest);
  // repeated solves from the reached joints (as in closed-loop control at a fixed target)
  auto settle = [&](const PandaIk& ik, JointVector q, int solves) {
    for (int i = 0; i < solves; ++i) q = ik.Solve(t.translation(), t.linear(), q).solution;
    return q;
  };
  // toward the swung posture: the redundancy moves over, the TCP stays on target
  const PandaIk to_swung({}, PostureSet({swung}));
  const IkResult one = to_swung.Solve(t.translation(), t.linear(), rest);
  EXPECT_LT((one.solution - swung).norm(), (rest - swung).norm() - 0.05);  // one solve pulls
  const JointVector q = settle(to_swung, rest, 40);
  EXPECT_LT((q - swung).norm(), 0.02);
  EXPECT_LT((kin.Tcp(q).translation() - t.translation()).norm(), 1e-3);
  // and back toward rest with the default posture set
  const JointVector back = settle(PandaIk(), swung, 40);
  EXPECT_LT((back - rest).norm(), 0.02);
  // without the pull nothing moves
  IkOptions off;
  off.nullspace_gain = 0;
  EXPECT_LT((settle(PandaIk(off), rest, 40) - rest).norm(), 1e-6);
  // with both in the set, the nearer one is chosen
  const PandaIk both({}, PostureSet({rest, swung}));
  JointVector near_swung = swung;
  near_swung[3] += 0.05;
  EXPECT_EQ(both.Solve(t.translation(), t.linear(), near_swung).posture, 1);
  EXPECT_EQ(both.Solve(t.translation(), t.linear(), rest).posture, 0);
}

TEST(PandaIkTest, CommandStepsAtMostTheJointSpeedLimit) {
  const PandaIk ik;
  const JointVector rest = PandaSpec::Rest();
  const IkResult r = ik.Solve({0.3, 0.3, 0.1}, TcpDown(1.0), rest);  // far from rest
  const JointVector step = (r.command - rest).cwiseAbs();
  const JointVector limit = PandaSpec::kControlDt * PandaSpec::QdMax();
  EXPECT_TRUE((step.array() <= limit.array() + 1e-12).all());
  EXPECT_GT(step.maxCoeff(), limit.minCoeff() * 0.99);  // it does move at the limit
  // a command never leaves the joint range, even from a measured state outside it
  JointVector outside = rest;
  outside[3] = PandaSpec::kQMax[3] + 0.01;
  const IkResult o = ik.Solve({0.0, 0.0, 0.17}, TcpDown(0), outside);
  EXPECT_LE(o.command[3], PandaSpec::kQMax[3]);
}

TEST(PandaIkTest, SolvesAreBitwiseDeterministic) {
  const PandaIk ik({}, PostureSet({PandaSpec::Rest(), SwungElbow()}));
  const JointVector q0 = PandaSpec::Rest();
  const IkResult a = ik.Solve({0.1, -0.1, 0.12}, TcpDown(0.3), q0);
  const IkResult b = ik.Solve({0.1, -0.1, 0.12}, TcpDown(0.3), q0);
  EXPECT_EQ(0, std::memcmp(a.solution.data(), b.solution.data(), sizeof(double) * kArmDof));
  EXPECT_EQ(0, std::memcmp(a.command.data(), b.command.data(), sizeof(double) * kArmDof));
  EXPECT_EQ(a.iterations, b.iterations);
}

TEST(PandaIkTest, BadOptionsAndPosturesAreRejected) {
  IkOptions o;
  o.damping = -1;
  APPL_EXPECT_THROWS_MESSAGE(PandaIk{o}, Error, "ik option damping: expected >= 0, got -1");
  o = IkOptions();
  o.nullspace_iterations = 100;
  APPL_EXPECT_THROWS_MESSAGE(PandaIk{o}, Error, "ik option nullspace_iterations");
  APPL_EXPECT_THROWS_MESSAGE(PostureSet(std::vector<JointVector>{}), Error,
                             "posture set: expected at least one joint configuration");
  JointVector bad = PandaSpec::Rest();
  bad[3] = 0.5;  // joint 4 must stay below -0.0698
  APPL_EXPECT_THROWS_MESSAGE(PostureSet({PandaSpec::Rest(), bad}), Error,
                             "posture set: posture 1 joint 4 = 0.5 rad");
  PandaAction a;
  a.gripper = 2;
  APPL_EXPECT_THROWS_MESSAGE(PandaIk().Solve(a, PandaSpec::Rest()), Error, "action gripper");
}

}  // namespace
}  // namespace appl::tasks::panda
