// Internal header of the tasks module: reading positions and orientations out of the
// live simulation (positions must be current) and writing them into observation slots.
// Shared by both suites' task bindings.
#pragma once

#include <Eigen/Core>
#include <mujoco/mujoco.h>

namespace appl::tasks {

inline Eigen::Vector3d BodyPos(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * body);
}
/// Body orientation quaternion (w, x, y, z).
inline Eigen::Vector4d BodyQuat(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Vector4d>(d->xquat + 4 * body);
}
inline Eigen::Matrix3d BodyRot(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d->xmat + 9 * body);
}
inline Eigen::Vector3d SitePos(const mjData* d, int site) {
  return Eigen::Map<const Eigen::Vector3d>(d->site_xpos + 3 * site);
}
inline void Put(double* out, const Eigen::Vector3d& v) {
  out[0] = v.x();
  out[1] = v.y();
  out[2] = v.z();
}
inline void Put(double* out, const Eigen::Vector4d& q) {
  for (int i = 0; i < 4; ++i) out[i] = q[i];
}

}  // namespace appl::tasks
