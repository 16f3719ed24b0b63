#include "appl/tasks/panda/action.h"

#include <cmath>

#include "appl/core/error.h"

namespace appl::tasks::panda {
namespace {
constexpr double kMinNorm = 1e-6;  // below this a 6D column carries no direction
}  // namespace

Eigen::Matrix3d RotationFromSixD(const std::array<double, 6>& v) {
  for (int i = 0; i < 6; ++i) {
    APPL_CHECK(std::isfinite(v[i]), "rot6d[", i, "]: expected a finite value, got ", v[i]);
  }
  const Eigen::Vector3d a(v[0], v[1], v[2]), b(v[3], v[4], v[5]);
  APPL_CHECK(a.norm() > kMinNorm, "rot6d: first column (", a.x(), ", ", a.y(), ", ", a.z(),
             ") has norm ", a.norm(), "; expected > ", kMinNorm);
  APPL_CHECK(b.norm() > kMinNorm, "rot6d: second column (", b.x(), ", ", b.y(), ", ", b.z(),
             ") has norm ", b.norm(), "; expected > ", kMinNorm);
  const Eigen::Vector3d c0 = a / a.norm();
  const Eigen::Vector3d r = b - c0.dot(b) * c0;
  // relative test: the part of b orthogonal to a must be a real fraction of b
  APPL_CHECK(r.norm() > kMinNorm * b.norm() && r.norm() > kMinNorm,
             "rot6d: the two columns are parallel (sine of their angle ", r.norm() / b.norm(),
             "); a rotation needs two independent directions");
  const Eigen::Vector3d c1 = r / r.norm();
  Eigen::Matrix3d out;
  out.col(0) = c0;
  out.col(1) = c1;
  out.col(2) = c0.cross(c1);
  return out;
}

std::array<double, 6> SixDFromRotation(const Eigen::Matrix3d& r) {
  return {r(0, 0), r(1, 0), r(2, 0), r(0, 1), r(1, 1), r(2, 1)};
}

Eigen::Matrix3d TcpDown(double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  Eigen::Matrix3d r;
  // x = (c, s, 0), z = (0, 0, -1), y = z × x
  r << c, s, 0,
       s, -c, 0,
       0, 0, -1;
  return r;
}

PandaAction PandaAction::FromPose(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot,
                                  double gripper) {
  PandaAction a;
  a.pos = pos;
  a.rot6d = SixDFromRotation(rot);
  a.gripper = gripper;
  return a;
}

PandaAction PandaAction::FromArray(const std::array<double, kDim>& v) {
  PandaAction a;
  a.pos = {v[0], v[1], v[2]};
  for (int i = 0; i < 6; ++i) a.rot6d[i] = v[3 + i];
  a.gripper = v[9];
  return a;
}

std::array<double, PandaAction::kDim> PandaAction::ToArray() const {
  return {pos.x(), pos.y(), pos.z(), rot6d[0], rot6d[1], rot6d[2],
          rot6d[3], rot6d[4], rot6d[5], gripper};
}

Eigen::Matrix3d PandaAction::Rotation() const { return RotationFromSixD(rot6d); }

void PandaAction::Validate() const {
  for (int i = 0; i < 3; ++i) {
    APPL_CHECK(std::isfinite(pos[i]), "action pos[", i, "]: expected a finite value, got ", pos[i]);
  }
  APPL_CHECK(std::isfinite(gripper) && gripper >= -1.0 && gripper <= 1.0,
             "action gripper: expected a value in [-1, 1] (+1 closes, -1 opens), got ", gripper);
  (void)Rotation();
}

std::vector<double> ToVector(const PandaAction& a) {
  const auto flat = a.ToArray();
  return std::vector<double>(flat.begin(), flat.end());
}

PandaAction PandaActionFromVector(const std::vector<double>& v) {
  APPL_CHECK(v.size() == PandaAction::kDim, "long-horizon action: got ", v.size(),
             " values; expected ", PandaAction::kDim, " (tcp_pos 3, tcp_rot 6, gripper 1)");
  std::array<double, PandaAction::kDim> flat;
  std::copy(v.begin(), v.end(), flat.begin());
  return PandaAction::FromArray(flat);
}

}  // namespace appl::tasks::panda
