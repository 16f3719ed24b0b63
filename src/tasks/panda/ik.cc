#include "appl/tasks/panda/ik.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include "appl/core/error.h"

namespace appl::tasks::panda {
namespace {
// singular values below this (m or rad per rad) count as null-space directions
constexpr double kNullSingular = 1e-3;

// q moved by `pull` projected onto the null space of `jac` (the right-singular directions
// with zero or negligible singular value, so the TCP stays), clamped to norm `max_step`
// and shortened so that it drives no joint past a limit (clipping would move the TCP).
JointVector PullInNullSpace(const TcpJacobian& jac, const JointVector& q, const JointVector& pull,
                            double max_step, const JointVector& lo, const JointVector& hi) {
  const Eigen::JacobiSVD<TcpJacobian> svd(jac, Eigen::ComputeFullV);
  const auto& sv = svd.singularValues();
  Eigen::Matrix<double, kArmDof, kArmDof> null = Eigen::Matrix<double, kArmDof, kArmDof>::Zero();
  for (int i = 0; i < kArmDof; ++i) {
    if (i >= sv.size() || sv[i] < kNullSingular) {
      null += svd.matrixV().col(i) * svd.matrixV().col(i).transpose();
    }
  }
  JointVector step = null * pull;
  if (step.norm() > max_step) step *= max_step / step.norm();
  double frac = 1.0;
  for (int i = 0; i < kArmDof; ++i) {
    if (step[i] > 0) frac = std::min(frac, (hi[i] - q[i]) / step[i]);
    if (step[i] < 0) frac = std::min(frac, (lo[i] - q[i]) / step[i]);
  }
  return (q + std::max(frac, 0.0) * step).cwiseMax(lo).cwiseMin(hi);
}
}  // namespace

void IkOptions::Validate() const {
  auto positive = [](double v, const char* name) {
    APPL_CHECK(std::isfinite(v) && v > 0, "ik option ", name,
               ": expected a positive value, got ", v);
  };
  APPL_CHECK(std::isfinite(damping) && damping >= 0, "ik option damping: expected >= 0, got ",
             damping);
  APPL_CHECK(std::isfinite(nullspace_gain) && nullspace_gain >= 0 && nullspace_gain <= 1,
             "ik option nullspace_gain: expected a value in [0, 1], got ", nullspace_gain);
  APPL_CHECK(max_iterations >= 1, "ik option max_iterations: expected >= 1, got ", max_iterations);
  APPL_CHECK(nullspace_iterations >= 0 && nullspace_iterations <= max_iterations,
             "ik option nullspace_iterations: expected a value in [0, max_iterations = ",
             max_iterations, "], got ", nullspace_iterations);
  positive(pos_tolerance, "pos_tolerance");
  positive(rot_tolerance, "rot_tolerance");
  positive(max_pos_step, "max_pos_step");
  positive(max_rot_step, "max_rot_step");
  positive(max_nullspace_step, "max_nullspace_step");
  APPL_CHECK(std::isfinite(limit_margin) && limit_margin >= 0 && limit_margin < 0.01,
             "ik option limit_margin: expected a value in [0, 0.01) rad, got ", limit_margin);
  positive(speed_fraction, "speed_fraction");
  positive(control_dt, "control_dt");
}

PostureSet::PostureSet() : postures_{PandaSpec::Rest()} {}

PostureSet::PostureSet(std::vector<JointVector> postures) : postures_(std::move(postures)) {
  APPL_CHECK(!postures_.empty(), "posture set: expected at least one joint configuration");
  for (size_t k = 0; k < postures_.size(); ++k) {
    for (int i = 0; i < kArmDof; ++i) {
      const double v = postures_[k][i];
      APPL_CHECK(std::isfinite(v) && v >= PandaSpec::kQMin[i] && v <= PandaSpec::kQMax[i],
                 "posture set: posture ", k, " joint ", i + 1, " = ", v,
                 " rad; expected a finite value in [", PandaSpec::kQMin[i], ", ",
                 PandaSpec::kQMax[i], "]");
    }
  }
}

int PostureSet::NearestIndex(const JointVector& q) const {
  int best = 0;
  double best_d = (postures_[0] - q).squaredNorm();
  for (int k = 1; k < size(); ++k) {
    const double d = (postures_[k] - q).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = k;
    }
  }
  return best;
}

PandaIk::PandaIk(IkOptions options, PostureSet postures, PandaKinematics kinematics)
    : options_(options), postures_(std::move(postures)), kin_(kinematics) {
  options_.Validate();
}

IkResult PandaIk::Solve(const PandaAction& action, const JointVector& q_measured) const {
  action.Validate();
  return Solve(action.pos, action.Rotation(), q_measured);
}

IkResult PandaIk::Solve(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot,
                        const JointVector& q_measured) const {
  const IkOptions& o = options_;
  JointVector lo, hi;
  for (int i = 0; i < kArmDof; ++i) {
    lo[i] = PandaSpec::kQMin[i] + o.limit_margin;
    hi[i] = PandaSpec::kQMax[i] - o.limit_margin;
  }
  IkResult res;
  res.posture = postures_.NearestIndex(q_measured);
  const JointVector& q_ref = postures_[res.posture];
  JointVector q = q_measured.cwiseMax(lo).cwiseMin(hi);
  const double lambda2 = o.damping * o.damping;
  TcpJacobian jac;
  for (;;) {
    const Eigen::Isometry3d tcp = kin_.Tcp(q, &jac);
    Eigen::Matrix<double, 6, 1> err;
    err.head<3>() = pos - tcp.translation();
    err.tail<3>() = RotationError(rot, tcp.linear());
    res.pos_error = err.head<3>().norm();
    res.rot_error = err.tail<3>().norm();
    res.converged = res.pos_error <= o.pos_tolerance && res.rot_error <= o.rot_tolerance;
    const bool pull = res.iterations < o.nullspace_iterations;
    if ((res.converged && !pull) || res.iterations >= o.max_iterations) break;
    // one scale for both parts keeps the step on the straight path toward the target pose
    double scale = 1.0;
    if (res.pos_error > o.max_pos_step) scale = o.max_pos_step / res.pos_error;
    if (res.rot_error > o.max_rot_step) scale = std::min(scale, o.max_rot_step / res.rot_error);
    err *= scale;
    const Eigen::Matrix<double, 6, 6> a =
        jac * jac.transpose() + lambda2 * Eigen::Matrix<double, 6, 6>::Identity();
    const Eigen::Matrix<double, 6, 1> w = a.ldlt().solve(err);
    q = (q + jac.transpose() * w).cwiseMax(lo).cwiseMin(hi);
    if (pull) {
      q = PullInNullSpace(jac, q, o.nullspace_gain * (q_ref - q), o.max_nullspace_step, lo, hi);
    }
    ++res.iterations;
  }
  res.solution = q;
  const JointVector step = o.speed_fraction * o.control_dt * PandaSpec::QdMax();
  res.command = (q_measured + (q - q_measured).cwiseMax(-step).cwiseMin(step))
                    .cwiseMax(lo)
                    .cwiseMin(hi);
  return res;
}

}  // namespace appl::tasks::panda
