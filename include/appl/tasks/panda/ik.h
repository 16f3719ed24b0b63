// The shared inverse kinematics of the long-horizon suite: one TCP pose target and the
// freshly measured joints in, one joint target out.  Deterministic (no randomness, no
// hidden state: the same inputs give bit-identical outputs).
//
// Algorithm (docs/panda.md): damped least squares on the 6-D pose error from the measured
// joints, iterated until the error is within tolerance,
//     dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e  +  clamp(N · k · (q_ref − q))   (pull in the first
//                                                                  nullspace_iterations only),
// with e the pose error scaled down per iteration (one factor for position and rotation),
// N the projector onto the null space of J (from its SVD), q clipped to the joint limits
// after every iteration, and q_ref the posture-set configuration nearest to the measured
// joints (the redundant degree of freedom is pulled toward it; the pull is shortened so
// that it drives no joint past a limit).  The command then moves from the measured joints
// toward the solution by at most the joint speed limit over one control period.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "appl/tasks/panda/action.h"
#include "appl/tasks/panda/kinematics.h"

namespace appl::tasks::panda {

struct IkOptions {
  double damping = 1e-2;        ///< λ (units of the pose error): regularizes near singularities
  double nullspace_gain = 0.1;  ///< k: fraction of (q_ref − q) added per iteration, projected
  int max_iterations = 40;      ///< iterations per solve, at most
  /// The first this many iterations of every solve add the null-space pull (also when the
  /// measured joints already reach the target); later ones correct the pose only, so the
  /// solve ends on the target.
  int nullspace_iterations = 3;
  double pos_tolerance = 1e-4;  ///< m: stop when position and rotation errors are both below
  double rot_tolerance = 1e-3;  ///< rad
  /// Largest position (m) and rotation (rad) error used per iteration; a larger error is
  /// scaled down as a whole, so both stay within these.
  double max_pos_step = 0.05;
  double max_rot_step = 0.3;
  double max_nullspace_step = 0.05;  ///< rad: norm of the null-space pull per iteration, at most
  double limit_margin = 1e-3;   ///< rad kept clear of every joint limit
  /// Command step per control period, as a fraction of the joint speed limits.
  double speed_fraction = 1.0;
  double control_dt = PandaSpec::kControlDt;  ///< s

  /// Throws appl::Error naming the first invalid field.
  void Validate() const;
};

/// A list of joint configurations toward which the IK resolves redundancy (e.g. the joint
/// states of demonstrations).  Never empty.
class PostureSet {
 public:
  /// The default set: the rest configuration only.
  PostureSet();
  /// Throws appl::Error when `postures` is empty or a value is not finite or outside the
  /// joint limits (naming the posture, joint and value).
  explicit PostureSet(std::vector<JointVector> postures);

  /// Index of the posture nearest to `q` (Euclidean, rad); ties go to the lower index.
  int NearestIndex(const JointVector& q) const;
  const JointVector& Nearest(const JointVector& q) const { return postures_[NearestIndex(q)]; }

  /// Number of postures (>= 1), posture i (rad), all postures.
  int size() const { return static_cast<int>(postures_.size()); }
  const JointVector& operator[](int i) const { return postures_[i]; }
  const std::vector<JointVector>& postures() const { return postures_; }

 private:
  std::vector<JointVector> postures_;
};

/// Result of one IK solve.
struct IkResult {
  JointVector solution = JointVector::Zero();  ///< rad: the last iterate (within the limits)
  /// rad: the measured joints moved toward `solution` by at most the speed step.
  JointVector command = JointVector::Zero();
  int iterations = 0;    ///< iterations used
  double pos_error = 0;  ///< m: TCP position error of `solution`
  double rot_error = 0;  ///< rad: TCP rotation error of `solution`
  bool converged = false;  ///< both errors within tolerance
  int posture = 0;         ///< index of the posture that biased the solve
};

class PandaIk {
 public:
  /// Validates `options` (throws appl::Error).
  explicit PandaIk(IkOptions options = {}, PostureSet postures = {},
                   PandaKinematics kinematics = PandaKinematics());

  /// Solves for the TCP pose (`pos` m, `rot` orthonormal, world frame) from the measured
  /// joints `q_measured` (rad).
  IkResult Solve(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot,
                 const JointVector& q_measured) const;
  /// Solves for an action's pose (validates the action; throws appl::Error when invalid).
  IkResult Solve(const PandaAction& action, const JointVector& q_measured) const;

  /// The options, the posture set (replaceable) and the kinematics it solves on.
  const IkOptions& options() const { return options_; }
  const PostureSet& postures() const { return postures_; }
  void set_postures(PostureSet postures) { postures_ = std::move(postures); }
  const PandaKinematics& kinematics() const { return kin_; }

 private:
  IkOptions options_;
  PostureSet postures_;
  PandaKinematics kin_;
};

}  // namespace appl::tasks::panda
