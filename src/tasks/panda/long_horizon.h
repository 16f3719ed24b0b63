// Internal header of the long-horizon suite: the task objects and the helpers their
// scenes, bindings and scripted planners share.  Not part of the public API.
#pragma once

#include <cmath>
#include <initializer_list>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <mujoco/mujoco.h>

#include "appl/tasks/panda/cases.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/panda/scene.h"
#include "appl/tasks/panda/task.h"
#include "../mj_read.h"

namespace appl::tasks::panda {

// The five tasks (tasks.cc), each made of the parts in its folder.
const LongHorizonTask& DrawerExchange();
const LongHorizonTask& BufferExchange();
const LongHorizonTask& RetrieveAndStore();
const LongHorizonTask& CoveredPegAssembly();
const LongHorizonTask& PourAndReturn();

/// The parts of a long-horizon task, each written in its own file of the task's folder
/// (<task>/scene.cc, planner.cc, cases.cc) and put together by AssembledTask.
struct TaskParts {
  LongHorizonInfo info;
  /// MJCF of the scene for a layout (already validated against the task).
  std::string (*scene)(const PandaLayout& layout) = nullptr;
  std::unique_ptr<LongHorizonInstance> (*bind)(const sim::Model& model, const PandaLayout& layout) = nullptr;
  /// The goal-conditioned planner; throws appl::Error for a goal it cannot pursue.
  std::unique_ptr<PandaController> (*planner)(const LongHorizonInfo& info,
                                              const std::vector<std::string>& goal) = nullptr;
  std::vector<CaseSpec> (*task_cases)(const LongHorizonTask& task) = nullptr;
  std::vector<CaseSpec> (*composition_cases)(const LongHorizonTask& task) = nullptr;
};

/// TaskParts::bind for a task whose binding `Instance` is built from the model alone.
template <typename Instance>
std::unique_ptr<LongHorizonInstance> BindInstance(const sim::Model& model, const PandaLayout&) {
  return std::make_unique<Instance>(model);
}

/// A long-horizon task made of its parts.
class AssembledTask : public LongHorizonTask {
 public:
  explicit AssembledTask(TaskParts parts) : parts_(std::move(parts)) {}
  const LongHorizonInfo& info() const override { return parts_.info; }
  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    return parts_.scene(layout);
  }
  std::unique_ptr<LongHorizonInstance> Bind(const sim::Model& model,
                                            const PandaLayout& layout) const override {
    return parts_.bind(model, layout);
  }
  std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const override {
    return parts_.planner(parts_.info, goal);
  }
  std::vector<CaseSpec> TaskLevelCases() const override { return parts_.task_cases(*this); }
  std::vector<CaseSpec> CompositionCases() const override { return parts_.composition_cases(*this); }

 private:
  TaskParts parts_;
};

// ---- reading the simulator: BodyPos, BodyQuat, BodyRot, Put (../mj_read.h) ----------

/// Heading (rad) of a body's x axis about world z.
inline double YawOf(const Eigen::Matrix3d& r) { return std::atan2(r(1, 0), r(0, 0)); }
/// `yaw` folded into (-π/4, π/4]: the grasp yaw of a square block whose faces are at yaw
/// + k·π/2.
inline double FoldQuarterTurn(double yaw) {
  double y = std::remainder(yaw, M_PI / 2);
  if (y <= -M_PI / 4) y += M_PI / 2;
  return y;
}

/// The placement of a free body in a case start (CaseStart::placements): its centre `p`
/// and, when given, its quaternion (w, x, y, z).
inline std::vector<double> PlacementAt(const Eigen::Vector3d& p, std::initializer_list<double> quat = {}) {
  std::vector<double> v = {p.x(), p.y(), p.z()};
  v.insert(v.end(), quat.begin(), quat.end());
  return v;
}

// ---- scene parts --------------------------------------------------------------------
/// A box geom in `body`, centred at `centre` (body frame) with half sizes `half`.
inline sim::XmlElement& AddBox(sim::XmlElement& body, const char* name, const Eigen::Vector3d& centre,
                               const Eigen::Vector3d& half, const char* material) {
  return body.Add("geom").Set("name", name).Set("type", "box").Set("pos", centre).Set("size", half)
      .Set("material", material);
}

/// A flat mark on the table (a square of half width `half` centred at `centre`), visual
/// only, so objects rest on the table plane.
inline void AddMark(PandaSceneBuilder& s, const char* name, const Eigen::Vector3d& centre, double half,
                    const char* material) {
  s.worldbody().Add("geom").Set("name", name).Set("type", "box")
      .Set("pos", Eigen::Vector3d(centre + Eigen::Vector3d(0, 0, 0.0005)))
      .Set("size", {half, half, 0.0005}).Set("material", material)
      .Set("contype", 0).Set("conaffinity", 0);
}

/// The wooden cabinet of drawer exchange and retrieve-and-store: a static case in front of
/// the robot and a drawer on the slide `drawer_slide` opening toward the robot (-x), with
/// a T-handle (`handle_stem`, `handle_cap`) on its face.  World x of the drawer frame (the
/// face's back plane) when closed is kDrawerX0; the tray's floor and walls run from x = 0
/// to kTrayLength in the drawer frame.
namespace cabinet {
constexpr double kDrawerX0 = 0.112;
constexpr double kTravel = 0.32;            // slide range [0, kTravel]
constexpr double kOpenThreshold = 0.26;     // drawer_open: displacement above this
constexpr double kClosedThreshold = 0.01;   // drawer_closed: displacement below this
constexpr double kFaceThick = 0.012;
constexpr double kTrayLength = 0.28;
constexpr double kWall = 0.008;
constexpr double kFloorTop = 0.016;
constexpr double kWallTop = 0.07;
constexpr double kTrayHalfY = 0.107;        // inner half width of the tray
constexpr double kTrayInnerLength = kTrayLength - kWall;  // 0.272

/// Adds the case and the drawer to the scene's worldbody.
inline void Add(PandaSceneBuilder& s) {
  // Case, static, in the closed-drawer frame: open toward -x, 2 mm behind the face, clear
  // of the drawer everywhere (it only guides by the slide joint).
  auto& cab = s.worldbody().Add("body");
  cab.Set("name", "cabinet").Set("pos", {kDrawerX0, 0, 0});
  const double x0 = 0.002, x1 = 0.31, cx = (x0 + x1) / 2, hx = (x1 - x0) / 2;
  AddBox(cab, "case_bottom", {cx, 0, 0.003}, {hx, 0.133, 0.003}, "wood");
  AddBox(cab, "case_top", {cx, 0, 0.136}, {hx, 0.133, 0.006}, "wood");
  AddBox(cab, "case_wall_l", {cx, 0.127, 0.068}, {hx, 0.006, 0.062}, "wood");
  AddBox(cab, "case_wall_r", {cx, -0.127, 0.068}, {hx, 0.006, 0.062}, "wood");
  AddBox(cab, "case_back", {x1 - 0.006, 0, 0.068}, {0.006, 0.121, 0.062}, "wood");

  auto& dr = cab.Add("body");
  dr.Set("name", "drawer").Set("pos", {0, 0, 0});
  dr.Add("joint").Set("name", "drawer_slide").Set("type", "slide").Set("axis", {-1, 0, 0})
      .Set("limited", "true").Set("range", {0, kTravel}).Set("damping", 5.0)
      .Set("frictionloss", 1.0).Set("solreflimit", {0.005, 1.0});
  AddBox(dr, "drawer_face", {-kFaceThick / 2, 0, 0.06}, {kFaceThick / 2, 0.118, 0.055}, "wood_light")
      .Set("mass", 0.3);
  const double fl_c = (kFloorTop + 0.008) / 2, fl_h = (kFloorTop - 0.008) / 2;
  AddBox(dr, "drawer_floor", {kTrayLength / 2, 0, fl_c}, {kTrayLength / 2, kTrayHalfY + kWall, fl_h},
         "wood_light").Set("mass", 0.3);
  const double wall_c = (kFloorTop + kWallTop) / 2, wall_h = (kWallTop - kFloorTop) / 2;
  for (int side : {-1, 1}) {
    AddBox(dr, side > 0 ? "drawer_wall_l" : "drawer_wall_r",
           {kTrayLength / 2, side * (kTrayHalfY + kWall / 2), wall_c},
           {kTrayLength / 2, kWall / 2, wall_h}, "wood_light").Set("mass", 0.1);
  }
  AddBox(dr, "drawer_back", {kTrayLength - kWall / 2, 0, wall_c}, {kWall / 2, kTrayHalfY, wall_h},
         "wood_light").Set("mass", 0.1);
  // T-handle: stem from the face to the cap, gripped across y
  AddBox(dr, "handle_stem", {-0.042, 0, 0.06}, {0.030, 0.006, 0.012}, "metal").Set("mass", 0.05);
  AddBox(dr, "handle_cap", {-0.076, 0, 0.06}, {0.004, 0.016, 0.012}, "metal").Set("mass", 0.05);
}
}  // namespace cabinet

/// A moving TCP target for scripted planners: each control step the target advances
/// toward a goal pose by at most `speed`·dt (position) and `yaw_speed`·dt (yaw about
/// world z, TCP pointing down), so the commanded poses form a straight, speed-limited
/// path.  Deterministic; holds no simulator state.
class TcpCarrot {
 public:
  /// What a goal orientation is: the heading (rad) of the downward-pointing TCP.
  using Orientation = double;
  /// Starts at `pos` (m, world) with heading `yaw` (rad).
  void Reset(const Eigen::Vector3d& pos, double yaw) {
    pos_ = pos;
    yaw_ = yaw;
  }
  /// Starts at the TCP pose (`pos`, `rot`): its heading about world z.
  void ResetToTcp(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot) { Reset(pos, YawOf(rot)); }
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
  Orientation orientation() const { return yaw_; }
  /// The action for the current target and gripper command `g`.
  PandaAction Action(double g) const { return PandaAction::FromPose(pos_, TcpDown(yaw_), g); }

 private:
  Eigen::Vector3d pos_ = Eigen::Vector3d::Zero();
  double yaw_ = 0;
};

/// A moving TCP target with a full orientation, for planners that tilt or turn the hand:
/// each control step the position advances toward its goal by at most speed·dt along the
/// straight line, the rotation by at most ang_speed·dt about the axis of the remaining
/// rotation (world frame).  Deterministic; holds no simulator state.
class PoseCarrot {
 public:
  /// What a goal orientation is: the TCP rotation (world).
  using Orientation = Eigen::Matrix3d;
  void Reset(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot) {
    pos_ = pos;
    rot_ = rot;
  }
  void ResetToTcp(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot) { Reset(pos, rot); }
  bool Advance(const Eigen::Vector3d& goal, const Eigen::Matrix3d& goal_rot, double speed,
               double ang_speed) {
    const double step = speed * PandaSpec::kControlDt;
    const Eigen::Vector3d d = goal - pos_;
    const bool pos_at = d.norm() <= step;
    pos_ = pos_at ? goal : Eigen::Vector3d(pos_ + d * (step / d.norm()));
    const Eigen::AngleAxisd rest(goal_rot * rot_.transpose());
    const double astep = ang_speed * PandaSpec::kControlDt;
    const bool rot_at = rest.angle() <= astep;
    rot_ = rot_at ? goal_rot
                  : Eigen::Matrix3d(Eigen::AngleAxisd(astep, rest.axis()).toRotationMatrix() * rot_);
    return pos_at && rot_at;
  }
  const Eigen::Vector3d& pos() const { return pos_; }
  const Eigen::Matrix3d& rot() const { return rot_; }
  const Orientation& orientation() const { return rot_; }
  PandaAction Action(double g) const { return PandaAction::FromPose(pos_, rot_, g); }

 private:
  Eigen::Vector3d pos_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rot_ = Eigen::Matrix3d::Identity();
};

}  // namespace appl::tasks::panda
