// Internal header of the single-skill suite (Exp. 1): the six task objects and helpers
// their scenes and scripted experts share.  Not part of the public API.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <mujoco/mujoco.h>

#include "appl/tasks/scene.h"
#include "appl/tasks/single_skill.h"
#include "../mj_read.h"

namespace appl::tasks::single {

const SingleSkillTask& PickPlaceWall();
const SingleSkillTask& Assembly();
const SingleSkillTask& DrawerOpen();
const SingleSkillTask& DoorOpen();
const SingleSkillTask& PegInsertSide();
const SingleSkillTask& StickPush();

/// Base for the six tasks: holds the TaskInfo.
class SingleSkillTaskBase : public SingleSkillTask {
 public:
  explicit SingleSkillTaskBase(TaskInfo info) : info_(std::move(info)) {}
  const TaskInfo& info() const override { return info_; }

 private:
  TaskInfo info_;
};

/// A task whose per-scene binding is `InstanceT(model, layout)` and whose expert is a
/// default-constructed `ExpertT`.
template <typename InstanceT, typename ExpertT>
class SingleSkillTaskOf : public SingleSkillTaskBase {
 public:
  using SingleSkillTaskBase::SingleSkillTaskBase;
  std::unique_ptr<TaskInstance> Bind(const sim::Model& model,
                                     const Layout& layout) const override {
    return std::make_unique<InstanceT>(model, layout);
  }
  std::unique_ptr<SingleSkillController> MakeExpert() const override {
    return std::make_unique<ExpertT>();
  }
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

// ---- reading simulator state (mj_read.h) ----------------------------------------------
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
