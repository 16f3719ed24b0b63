// Forward kinematics and the TCP Jacobian of the Panda, computed from the DH table
// (spec.h) without MuJoCo: the IK (ik.h) runs on it, thread-safe and allocation-free.
// A test checks it against the compiled MuJoCo model.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "appl/tasks/panda/spec.h"

namespace appl::tasks::panda {

/// 6×7 geometric Jacobian: rows 0-2 the TCP's linear velocity, rows 3-5 the hand's angular
/// velocity, both in the world frame, per unit joint velocity.
using TcpJacobian = Eigen::Matrix<double, 6, kArmDof>;

class PandaKinematics {
 public:
  /// `base`: position of link0's origin in the world frame (m); link0 is not rotated.
  explicit PandaKinematics(const Eigen::Vector3d& base = PandaSpec::BasePos()) : base_(base) {}

  /// Flange pose (frame 7 moved 0.107 m along its z), world frame.
  Eigen::Isometry3d Flange(const JointVector& q) const;
  /// TCP pose (the hand frame: flange turned -45° about z, moved 0.1034 m along z), world
  /// frame.  Its z axis points from the hand toward the fingertips.
  Eigen::Isometry3d Tcp(const JointVector& q) const;
  /// TCP pose and, when `jac` is not null, its Jacobian.
  Eigen::Isometry3d Tcp(const JointVector& q, TcpJacobian* jac) const;

  /// Position of link0's origin, world frame (m).
  const Eigen::Vector3d& base() const { return base_; }

 private:
  Eigen::Vector3d base_;
};

/// Rotation vector (axis × angle, rad) of `target · current⁻¹`: the world-frame rotation
/// that takes `current` onto `target`.  Angle in [0, π].
Eigen::Vector3d RotationError(const Eigen::Matrix3d& target, const Eigen::Matrix3d& current);

}  // namespace appl::tasks::panda
