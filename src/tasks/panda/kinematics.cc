#include "appl/tasks/panda/kinematics.h"

#include <algorithm>

namespace appl::tasks::panda {

double PandaSpec::FingerTarget(double g) {
  const double u = (std::clamp(g, -1.0, 1.0) + 1.0) / 2.0;  // 0 open .. 1 closed
  return kFingerOpenTarget + u * (kFingerClosedTarget - kFingerOpenTarget);
}

const char* ArmJointName(int i) {
  static const char* const kNames[kArmDof] = {"panda_joint1", "panda_joint2", "panda_joint3",
                                              "panda_joint4", "panda_joint5", "panda_joint6",
                                              "panda_joint7"};
  return kNames[i];
}

namespace {

// Rx(alpha)·Tx(a), the fixed part of a DH row before the joint rotation.
Eigen::Isometry3d RowFixed(const DhRow& row) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(row.alpha, Eigen::Vector3d::UnitX()));
  t.translate(Eigen::Vector3d(row.a, 0.0, 0.0));
  return t;
}

Eigen::Isometry3d RowJoint(const DhRow& row, double q) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(q, Eigen::Vector3d::UnitZ()));
  t.translate(Eigen::Vector3d(0.0, 0.0, row.d));
  return t;
}

Eigen::Isometry3d HandFromFlange() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(PandaSpec::kHandYaw, Eigen::Vector3d::UnitZ()));
  t.translate(Eigen::Vector3d(0.0, 0.0, PandaSpec::kTcpOffset));
  return t;
}

}  // namespace

Eigen::Isometry3d PandaKinematics::Flange(const JointVector& q) const {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(base_);
  for (int i = 0; i < kArmDof; ++i) {
    t = t * RowFixed(PandaSpec::kDh[i]) * RowJoint(PandaSpec::kDh[i], q[i]);
  }
  t.translate(Eigen::Vector3d(0.0, 0.0, PandaSpec::kFlangeD));
  return t;
}

Eigen::Isometry3d PandaKinematics::Tcp(const JointVector& q) const { return Tcp(q, nullptr); }

Eigen::Isometry3d PandaKinematics::Tcp(const JointVector& q, TcpJacobian* jac) const {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(base_);
  Eigen::Matrix<double, 3, kArmDof> axis, origin;
  for (int i = 0; i < kArmDof; ++i) {
    t = t * RowFixed(PandaSpec::kDh[i]);
    // joint i turns about this frame's z axis through its origin
    axis.col(i) = t.linear().col(2);
    origin.col(i) = t.translation();
    t = t * RowJoint(PandaSpec::kDh[i], q[i]);
  }
  t.translate(Eigen::Vector3d(0.0, 0.0, PandaSpec::kFlangeD));
  t = t * HandFromFlange();
  if (jac != nullptr) {
    const Eigen::Vector3d p = t.translation();
    for (int i = 0; i < kArmDof; ++i) {
      jac->block<3, 1>(0, i) = axis.col(i).cross(p - origin.col(i));
      jac->block<3, 1>(3, i) = axis.col(i);
    }
  }
  return t;
}

Eigen::Vector3d RotationError(const Eigen::Matrix3d& target, const Eigen::Matrix3d& current) {
  const Eigen::AngleAxisd aa(target * current.transpose());
  return aa.angle() * aa.axis();
}

}  // namespace appl::tasks::panda
