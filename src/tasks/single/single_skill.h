// Internal header of the single-skill suite (Exp. 1): the six task objects and helpers
// their scenes and scripted experts share.  Not part of the public API.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <mujoco/mujoco.h>

#include "appl/tasks/env.h"
#include "appl/tasks/scene.h"
#include "appl/tasks/task.h"

namespace appl::tasks::single {

const Task& PickPlaceWall();
const Task& Assembly();
const Task& DrawerOpen();
const Task& DoorOpen();
const Task& PegInsertSide();
const Task& StickPush();

/// Base for the six tasks: holds the TaskInfo.
class SingleSkillTask : public Task {
 public:
  explicit SingleSkillTask(TaskInfo info) : info_(std::move(info)) {}
  const TaskInfo& info() const override { return info_; }

 private:
  TaskInfo info_;
};

/// A task whose per-scene binding is `InstanceT(model, layout)` and whose expert is a
/// default-constructed `ExpertT`.
template <typename InstanceT, typename ExpertT>
class SingleSkillTaskOf : public SingleSkillTask {
 public:
  using SingleSkillTask::SingleSkillTask;
  std::unique_ptr<TaskInstance> Bind(const sim::Model& model,
                                     const Layout& layout) const override {
    return std::make_unique<InstanceT>(model, layout);
  }
  std::unique_ptr<Controller> MakeExpert() const override { return std::make_unique<ExpertT>(); }
};

/// The second-object slot of a task with a single moving object (all zeros).
inline ObjectSlot EmptySlot() {
  return {"empty", "unused second-object slot (this task has one moving object), always zero"};
}

/// The success rule of the articulated tasks (drawer-open, door-open), on the normalized
/// joint travel p (0 closed, 1 open): p in [0.75, 1.01] for three consecutive control
/// steps, and p in [-0.01, 1.01] after every step of the episode so far (once violated,
/// the episode can no longer succeed).
class HoldAndValidityRule {
 public:
  static constexpr double kOpenLo = 0.75;
  static constexpr double kValidLo = -0.01;
  static constexpr double kValidHi = 1.01;
  static constexpr int kHoldSteps = 3;

  void Reset() {
    hold_ = 0;
    valid_ = true;
  }
  /// Records the travel after one control step; returns whether the rule holds now.
  bool Update(double p) {
    valid_ = valid_ && p >= kValidLo && p <= kValidHi;
    hold_ = (p >= kOpenLo && p <= kValidHi) ? hold_ + 1 : 0;
    return valid_ && hold_ >= kHoldSteps;
  }
  int hold_steps() const { return hold_; }
  bool valid() const { return valid_; }

 private:
  int hold_ = 0;
  bool valid_ = true;
};

/// Writes a heading as (cos yaw, sin yaw) (a FieldKind::kYaw field).
inline void PutYaw(double* out, double yaw) {
  out[0] = std::cos(yaw);
  out[1] = std::sin(yaw);
}

/// The standard metric list ends with "success".
inline MetricSpec SuccessMetric() {
  return {"success", "bool", "1 when the task's success predicate holds after this step"};
}

// ---- reading simulator state ----------------------------------------------------------
inline Eigen::Vector3d BodyPos(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * body);
}
inline Eigen::Vector4d BodyQuat(const mjData* d, int body) {
  return Eigen::Map<const Eigen::Vector4d>(d->xquat + 4 * body);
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
/// Writes a zero position and a zero quaternion (an empty object slot, 7 values).
inline void PutEmptySlot(double* out) { std::fill(out, out + 7, 0.0); }

// ---- experts ----------------------------------------------------------------------------
/// Proportional move: action = clip(gain * (target - hand)), gripper command `grip`.
inline Action MoveToward(const Eigen::Vector3d& hand, const Eigen::Vector3d& target,
                         double gain, double grip) {
  const Eigen::Vector3d a = gain * (target - hand);
  return {std::clamp(a.x(), -1.0, 1.0), std::clamp(a.y(), -1.0, 1.0),
          std::clamp(a.z(), -1.0, 1.0), std::clamp(grip, -1.0, 1.0)};
}

/// Rotation about world z by `yaw` radians.
inline Eigen::Matrix3d RotZ(double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}
inline double DegToRad(double deg) { return deg * M_PI / 180.0; }

}  // namespace appl::tasks::single
