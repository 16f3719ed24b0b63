// The action of the long-horizon suite: a TCP pose target and a gripper command.  Every
// planner and policy acts through it; the shared IK (ik.h) turns it into joint targets.
//
// Rotation as "6D": the first two columns of the target rotation matrix (world frame),
// column 0 then column 1.  Any pair of non-parallel, non-zero vectors is accepted and
// orthonormalized by Gram-Schmidt (column 0 normalized first), so a policy's raw output
// maps to a valid rotation.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

namespace appl::tasks::panda {

/// Rotation from a 6D vector (c0 = v[0..2], c1 = v[3..5]) by Gram-Schmidt.  Throws
/// appl::Error when a value is not finite, a column is (near) zero, or the columns are
/// (near) parallel — the rotation is then undefined.
Eigen::Matrix3d RotationFromSixD(const std::array<double, 6>& v);
/// The 6D vector of a rotation: its first two columns.
std::array<double, 6> SixDFromRotation(const Eigen::Matrix3d& r);

/// TCP rotation pointing straight down (TCP z = world -z) with the hand's x axis at `yaw`
/// (rad) from world x about world z.  yaw = 0 is the rest orientation: hand x = world x,
/// fingers closing along world y.
Eigen::Matrix3d TcpDown(double yaw);

struct PandaAction {
  /// Flat layout: pos (3) | rot6d (6) | gripper (1).
  static constexpr int kDim = 10;

  Eigen::Vector3d pos = Eigen::Vector3d::Zero();  ///< TCP position target, world frame, m
  std::array<double, 6> rot6d{1, 0, 0, 0, 1, 0};  ///< target rotation (see above)
  double gripper = -1.0;  ///< in [-1, 1]: +1 close, -1 open (binary use); linear in between

  /// An action from a pose; `gripper` as above.
  static PandaAction FromPose(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot,
                              double gripper);
  /// From / to the flat layout.
  static PandaAction FromArray(const std::array<double, kDim>& a);
  std::array<double, kDim> ToArray() const;

  /// The orthonormalized target rotation; throws as RotationFromSixD.
  Eigen::Matrix3d Rotation() const;
  /// Throws appl::Error naming the offending field when a value is not finite, the
  /// gripper command lies outside [-1, 1], or the rotation is not orthonormalizable.
  void Validate() const;
};

/// The flat layout as a vector (PandaActionSchema order), and back (appl::Error unless it
/// has PandaAction::kDim values).
std::vector<double> ToVector(const PandaAction& a);
PandaAction PandaActionFromVector(const std::vector<double>& v);

}  // namespace appl::tasks::panda
