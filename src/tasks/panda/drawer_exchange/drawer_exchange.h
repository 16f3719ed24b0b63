// drawer-exchange (internal): open a drawer, move the red block from the drawer onto its
// pad, and put the blue block into the drawer.  The task is split by concern:
// scene.cc (the spec, the scene and the binding), planner.cc (the goal-conditioned
// planner) and cases.cc (the task-level and composition cases, documented in
// docs/panda/drawer_exchange.md); this header holds the geometry they share.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  A cabinet stands in
// front of the robot with its drawer opening toward the robot (-x): closed, the drawer
// face spans x in [0.100, 0.112]; the drawer slides on a joint limited to [0, 0.32]
// (damping 5 N·s/m, friction loss 1 N).  Its tray (interior x in [0, 0.272] behind the
// face, y in ±0.107, floor top z = 0.016, walls up to z = 0.07) holds the red block.  A
// T-shaped handle sticks out of the face along -x at height 0.06: a stem 12 mm wide
// (gripped from above, fingers closing along y) ending in a 32 mm wide cap the pads hook
// behind when pulling.  The red goal pad (visual, 9 cm square) lies at (-0.06, 0.24); the
// blue block starts at (-0.06, -0.24).  Blocks: 4 cm cubes of 0.2 kg.
// Layout: the red block's offset (x, y) in the tray and the blue block's on the table,
// each demonstrated within ±12 mm.
#pragma once

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../long_horizon.h"

namespace appl::tasks::panda::drawer_exchange {

inline constexpr char kName[] = "drawer-exchange";

// ---- layout (world, m) -------------------------------------------------------------------
inline const Eigen::Vector3d kPadCentre{-0.06, 0.24, 0.0};
inline constexpr double kPadHalf = 0.045;
inline const Eigen::Vector3d kBlueStart{-0.06, -0.24, 0.02};
inline constexpr double kBlockHalf = 0.02;
inline constexpr double kBlockMass = 0.2;
inline constexpr double kOffsetHalfWidth = 0.012;
inline constexpr double kLiftedZ = 0.10;  // red_lifted / blue_lifted: centre height above this

// ---- drawer (drawer frame: x into the cabinet, origin at the face back, z from the table)
// The cabinet and its drawer are shared with retrieve-and-store (long_horizon.h).
using cabinet::kDrawerX0, cabinet::kTravel, cabinet::kOpenThreshold, cabinet::kClosedThreshold,
    cabinet::kFaceThick, cabinet::kTrayLength, cabinet::kWall, cabinet::kFloorTop, cabinet::kWallTop;
inline constexpr double kInnerHalfY = cabinet::kTrayHalfY;
inline constexpr double kInnerLength = cabinet::kTrayInnerLength;  // 0.272
inline const Eigen::Vector3d kHandleGrip{-0.042, 0.0, 0.06};  // stem centre
inline const Eigen::Vector3d kTrayCentre{kInnerLength / 2, 0.0, kFloorTop};
// The red block's nominal centre in the drawer frame.
inline const Eigen::Vector3d kRedInTray{0.13, 0.0, kFloorTop + kBlockHalf};

// A block lies in the tray when its whole footprint is inside the interior and its centre
// is below the wall top.
inline bool InTray(const Eigen::Vector3d& local) {
  return local.x() >= kBlockHalf && local.x() <= kInnerLength - kBlockHalf &&
         std::abs(local.y()) <= kInnerHalfY - kBlockHalf && local.z() >= kFloorTop &&
         local.z() <= kWallTop;
}
// A block lies on the pad when its centre is over the pad and it rests on the table.
inline bool OnPad(const Eigen::Vector3d& p) {
  return std::abs(p.x() - kPadCentre.x()) <= kPadHalf &&
         std::abs(p.y() - kPadCentre.y()) <= kPadHalf && p.z() >= 0.01 && p.z() <= 0.03;
}

inline Eigen::Vector3d RedStart(const PandaLayout& l) {
  return Eigen::Vector3d(kDrawerX0, 0, 0) + kRedInTray +
         Eigen::Vector3d(l.offsets[0], l.offsets[1], 0);
}
inline Eigen::Vector3d BlueStart(const PandaLayout& l) {
  return kBlueStart + Eigen::Vector3d(l.offsets[2], l.offsets[3], 0);
}

// Tray spots (drawer frame x) for a block stored beside the other one (planner.cc).
inline constexpr double kTrayFrontX = 0.05, kTrayBackX = 0.222;

/// The task's parts (scene.cc), put together in tasks.cc.
TaskParts Parts();

// Defined in planner.cc and cases.cc.
std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal);
std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& task);
std::vector<CaseSpec> CompositionCases(const LongHorizonTask& task);

}  // namespace appl::tasks::panda::drawer_exchange
