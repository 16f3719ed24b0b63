// The compiled MuJoCo arm against the published DH chain, and the library's own
// kinematics against both.
#include <gtest/gtest.h>

#include <cmath>

#include "appl/core/rng.h"
#include "appl/sim/model.h"
#include "appl/tasks/panda/arm.h"
#include "appl/tasks/panda/kinematics.h"
#include "appl/tasks/panda/scene.h"

namespace appl::tasks::panda {
namespace {

// An independent modified-DH chain written out from the table with plain 4×4 matrices.
using M4 = Eigen::Matrix4d;
M4 Rx(double a) {
  M4 t = M4::Identity();
  t(1, 1) = std::cos(a); t(1, 2) = -std::sin(a);
  t(2, 1) = std::sin(a); t(2, 2) = std::cos(a);
  return t;
}
M4 Rz(double a) {
  M4 t = M4::Identity();
  t(0, 0) = std::cos(a); t(0, 1) = -std::sin(a);
  t(1, 0) = std::sin(a); t(1, 1) = std::cos(a);
  return t;
}
M4 Tr(double x, double y, double z) {
  M4 t = M4::Identity();
  t(0, 3) = x; t(1, 3) = y; t(2, 3) = z;
  return t;
}
// Flange relative to the base for joint angles q.
M4 DhFlange(const double* q) {
  const double a[7] = {0, 0, 0, 0.0825, -0.0825, 0, 0.088};
  const double d[7] = {0.333, 0, 0.316, 0, 0.384, 0, 0};
  const double al[7] = {0, -M_PI / 2, M_PI / 2, M_PI / 2, -M_PI / 2, M_PI / 2, M_PI / 2};
  M4 t = M4::Identity();
  for (int i = 0; i < 7; ++i) t = t * Rx(al[i]) * Tr(a[i], 0, 0) * Rz(q[i]) * Tr(0, 0, d[i]);
  return t * Tr(0, 0, 0.107);
}
M4 DhTcp(const double* q) { return DhFlange(q) * Rz(-M_PI / 4) * Tr(0, 0, 0.1034); }

struct Robot {
  sim::Model model;
  sim::Data data;
  PandaArm arm;
  Robot()
      : model(sim::Model::FromXmlString(PandaSceneBuilder("panda-fk").ToString())),
        data(model),
        arm(model) {}
  // Sets q and computes positions only.
  void Set(const double* q) {
    mj_resetData(model.get(), data.get());
    JointVector v = Eigen::Map<const JointVector>(q);
    arm.SetConfiguration(data.get(), v, 0.04);
    mj_kinematics(model.get(), data.get());
  }
  // Flange pose relative to the base: the hand body turned back by +45° about its z.
  M4 FlangeRelBase() const {
    const mjData* d = data.get();
    const int hand = arm.hand_body();
    M4 t = M4::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) t(r, c) = d->xmat[9 * hand + 3 * r + c];
      t(r, 3) = d->xpos[3 * hand + r] - PandaSpec::BasePos()[r];
    }
    return t * Rz(M_PI / 4);
  }
  M4 TcpRelBase() const {
    const mjData* d = data.get();
    M4 t = M4::Identity();
    const Eigen::Vector3d p = arm.TcpPos(d) - PandaSpec::BasePos();
    t.block<3, 3>(0, 0) = arm.TcpRot(d);
    t.block<3, 1>(0, 3) = p;
    return t;
  }
};

TEST(PandaKinematicsTest, FlangeAtZeroMatchesTheDhTable) {
  Robot r;
  const double q0[7] = {0, 0, 0, 0, 0, 0, 0};
  r.Set(q0);
  const M4 f = r.FlangeRelBase();
  EXPECT_NEAR(f(0, 3), 0.088, 1e-12);
  EXPECT_NEAR(f(1, 3), 0.0, 1e-12);
  EXPECT_NEAR(f(2, 3), 0.926, 1e-12);
  // z axis points down
  EXPECT_NEAR(f(2, 2), -1.0, 1e-12);
  EXPECT_LT((f - DhFlange(q0)).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(PandaKinematicsTest, RandomConfigurationsMatchAnIndependentDhChain) {
  Robot r;
  const PandaKinematics kin;
  Rng rng(DeriveSeed("panda-fk", 1));
  for (int n = 0; n < 200; ++n) {
    double q[7];
    for (int i = 0; i < 7; ++i) q[i] = rng.Uniform(PandaSpec::kQMin[i], PandaSpec::kQMax[i]);
    r.Set(q);
    ASSERT_LT((r.FlangeRelBase() - DhFlange(q)).cwiseAbs().maxCoeff(), 1e-9) << "sample " << n;
    ASSERT_LT((r.TcpRelBase() - DhTcp(q)).cwiseAbs().maxCoeff(), 1e-9) << "sample " << n;
    // the library's kinematics (world frame) agree too
    const JointVector v = Eigen::Map<const JointVector>(q);
    const Eigen::Isometry3d tcp = kin.Tcp(v);
    M4 lib = tcp.matrix();
    lib.block<3, 1>(0, 3) -= PandaSpec::BasePos();
    ASSERT_LT((lib - DhTcp(q)).cwiseAbs().maxCoeff(), 1e-9) << "sample " << n;
  }
}

TEST(PandaKinematicsTest, RestPoseTcpIsAboveTheOriginPointingDown) {
  const PandaKinematics kin;
  const Eigen::Isometry3d tcp = kin.Tcp(PandaSpec::Rest());
  // within 0.02 mm of the origin's vertical (the published base offset is rounded)
  EXPECT_NEAR(tcp.translation().x(), 0.0, 2e-5);
  EXPECT_NEAR(tcp.translation().y(), 0.0, 1e-9);
  EXPECT_NEAR(tcp.translation().z(), 0.1698, 1e-4);
  EXPECT_NEAR(tcp.linear()(2, 2), -1.0, 1e-9);
}

TEST(PandaKinematicsTest, JacobianMatchesFiniteDifferences) {
  const PandaKinematics kin;
  Rng rng(DeriveSeed("panda-jac", 0));
  for (int n = 0; n < 20; ++n) {
    JointVector q;
    for (int i = 0; i < 7; ++i) q[i] = rng.Uniform(PandaSpec::kQMin[i], PandaSpec::kQMax[i]);
    TcpJacobian jac;
    const Eigen::Isometry3d t0 = kin.Tcp(q, &jac);
    const double h = 1e-7;
    for (int i = 0; i < 7; ++i) {
      JointVector qh = q;
      qh[i] += h;
      const Eigen::Isometry3d t1 = kin.Tcp(qh);
      const Eigen::Vector3d dv = (t1.translation() - t0.translation()) / h;
      const Eigen::Vector3d dw = RotationError(t1.linear(), t0.linear()) / h;
      EXPECT_LT((dv - jac.block<3, 1>(0, i)).norm(), 1e-5);
      EXPECT_LT((dw - jac.block<3, 1>(3, i)).norm(), 1e-5);
    }
  }
}

}  // namespace
}  // namespace appl::tasks::panda
