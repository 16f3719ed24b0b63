// Internal header of the long-horizon suite: the task objects and the helpers their
// scenes, bindings and scripted planners share.  Not part of the public API.
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <mujoco/mujoco.h>

#include "appl/tasks/panda/env.h"
#include "appl/tasks/panda/scene.h"
#include "appl/tasks/panda/task.h"

namespace appl::tasks::panda {

const LongHorizonTask& DrawerExchange();
const LongHorizonTask& BufferExchange();
const LongHorizonTask& RetrieveAndStore();
const LongHorizonTask& CoveredPegAssembly();
const LongHorizonTask& PourAndReturn();

/// Base for the tasks: holds the LongHorizonInfo.
class LongHorizonTaskBase : public LongHorizonTask {
 public:
  explicit LongHorizonTaskBase(LongHorizonInfo info) : info_(std::move(info)) {}
  const LongHorizonInfo& info() const override { return info_; }

 private:
  LongHorizonInfo info_;
};

// ---- reading the simulator (positions must be current) ---------------------------------
inline Eigen::Vector3d BodyPos(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * body);
}
inline Eigen::Vector4d BodyQuat(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Vector4d>(d->xquat + 4 * body);
}
inline Eigen::Matrix3d BodyRot(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d->xmat + 9 * body);
}
inline void Put(double* out, const Eigen::Vector3d& v) {
  out[0] = v.x();
  out[1] = v.y();
  out[2] = v.z();
}
inline void Put(double* out, const Eigen::Vector4d& v) {
  for (int i = 0; i < 4; ++i) out[i] = v[i];
}

/// Heading (rad) of a body's x axis about world z.
inline double YawOf(const Eigen::Matrix3d& r) { return std::atan2(r(1, 0), r(0, 0)); }
/// `yaw` folded into (-π/4, π/4]: the grasp yaw of a square block whose faces are at yaw
/// + k·π/2.
inline double FoldQuarterTurn(double yaw) {
  double y = std::remainder(yaw, M_PI / 2);
  if (y <= -M_PI / 4) y += M_PI / 2;
  return y;
}

/// A moving TCP target for scripted planners: each control step the target advances
/// toward a goal pose by at most `speed`·dt (position) and `yaw_speed`·dt (yaw about
/// world z, TCP pointing down), so the commanded poses form a straight, speed-limited
/// path.  Deterministic; holds no simulator state.
class TcpCarrot {
 public:
  /// Starts at `pos` (m, world) with heading `yaw` (rad).
  void Reset(const Eigen::Vector3d& pos, double yaw) {
    pos_ = pos;
    yaw_ = yaw;
  }
  /// Advances toward (`goal`, `goal_yaw`); returns whether the target now equals the goal.
  bool Advance(const Eigen::Vector3d& goal, double goal_yaw, double speed, double yaw_speed) {
    const double step = speed * PandaSpec::kControlDt;
    const Eigen::Vector3d d = goal - pos_;
    const bool pos_at = d.norm() <= step;
    pos_ = pos_at ? goal : Eigen::Vector3d(pos_ + d * (step / d.norm()));
    const double dy = std::remainder(goal_yaw - yaw_, 2 * M_PI);
    const double ystep = yaw_speed * PandaSpec::kControlDt;
    const bool yaw_at = std::abs(dy) <= ystep;
    yaw_ = yaw_at ? goal_yaw : yaw_ + std::copysign(ystep, dy);
    return pos_at && yaw_at;
  }
  const Eigen::Vector3d& pos() const { return pos_; }
  double yaw() const { return yaw_; }
  /// The action for the current target and gripper command `g`.
  PandaAction Action(double g) const { return PandaAction::FromPose(pos_, TcpDown(yaw_), g); }

 private:
  Eigen::Vector3d pos_ = Eigen::Vector3d::Zero();
  double yaw_ = 0;
};

}  // namespace appl::tasks::panda
