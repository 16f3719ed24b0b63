// retrieve-and-store (internal): slide a block out of a low tunnel, store it in a cabinet
// drawer and close the drawer.  scene.cc holds the spec, the scene and the binding,
// planner.cc the goal-conditioned planner, cases.cc the task-level and composition cases;
// this header the geometry they share.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  A cabinet stands in
// front of the robot with its drawer opening toward the robot (-x): closed, the drawer
// face spans x in [0.100, 0.112]; the drawer slides on a joint limited to [0, 0.32]
// (damping 5 N·s/m, friction loss 1 N).  Its tray (interior x in [0, 0.272] behind the
// face, y in ±0.107, floor top z = 0.016, walls up to z = 0.07) starts empty.  A T-shaped
// handle sticks out of the face along -x at height 0.06 (a 12 mm stem gripped from above,
// ending in a 32 mm cap).
//
// The tunnel, on the robot's left, is a static arch centred at (-0.10, 0.28), open at both
// ends along world x: a roof 7 cm long (x), underside at z = 0.047, 6 mm thick, on two
// walls 8 mm thick whose inner faces are 0.055 m from the centre line.  The block is a
// 15 x 4 x 4 cm bar (0.2 kg) lying along the tunnel axis, its centre 15 mm toward the
// robot from the tunnel centre, so 55 mm of it stick out of the near (-x) mouth and 25 mm
// out of the far one.  Its middle lies under the roof, 7 mm below it: no top-down grasp
// reaches it there and the open gripper cannot pass under the roof.  The planner grasps
// the end sticking out of a mouth (fingers just clear of the roof edge), slides the bar
// out along the axis, lets go, and grasps it again from above at its centre.
#pragma once

#include <algorithm>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "../long_horizon.h"

namespace appl::tasks::panda::retrieve_and_store {

inline constexpr char kName[] = "retrieve-and-store";

// ---- cabinet and drawer (world, m; drawer frame: origin at the face back, x into the
// cabinet, z from the table) ------------------------------------------------------------------
// The cabinet and its drawer are shared with drawer exchange (long_horizon.h).
using cabinet::kDrawerX0, cabinet::kTravel, cabinet::kOpenThreshold, cabinet::kClosedThreshold,
    cabinet::kFaceThick, cabinet::kTrayLength, cabinet::kWall, cabinet::kFloorTop, cabinet::kWallTop,
    cabinet::kTrayHalfY, cabinet::kTrayInnerLength;
inline const Eigen::Vector3d kHandleGrip{-0.042, 0.0, 0.06};  // stem centre, drawer frame
inline const Eigen::Vector3d kTrayCentre{kTrayInnerLength / 2, 0.0, kFloorTop};

// ---- tunnel (world, m) -------------------------------------------------------------------
inline const Eigen::Vector3d kTunnelCentre{-0.10, 0.28, 0.0};  // on the table, under the roof centre
inline constexpr double kRoofHalfX = 0.035;    // roof and walls span x in centre ± this
inline constexpr double kTunnelInnerHalfY = 0.055;  // inner wall faces at centre y ± this
inline constexpr double kTunnelWall = 0.008;
inline constexpr double kTunnelOuterHalfY = kTunnelInnerHalfY + kTunnelWall;  // 0.063
inline constexpr double kRoofUnder = 0.047;    // roof underside height
inline constexpr double kRoofThick = 0.006;
inline constexpr double kRoofTop = kRoofUnder + kRoofThick;  // 0.053

// ---- block: a bar along x ----------------------------------------------------------------
inline const Eigen::Vector3d kBlockHalf{0.075, 0.02, 0.02};
inline constexpr double kBlockMass = 0.2;
// nominal centre: 15 mm toward the robot from the tunnel centre, resting on the table
inline const Eigen::Vector3d kBlockStart{kTunnelCentre.x() - 0.015, kTunnelCentre.y(), kBlockHalf.z()};
inline constexpr double kAxialHalfWidth = 0.012;
inline constexpr double kLateralHalfWidth = 0.010;

// predicate thresholds
inline constexpr double kRestTol = 0.005;   // lowest corner within this of its support: resting
inline constexpr double kHeldLift = 0.03;   // block_held: lowest corner at least this above the table

inline Eigen::Vector3d BlockStart(const PandaLayout& l) {
  return kBlockStart + Eigen::Vector3d(l.offsets[0], l.offsets[1], 0);
}

// The block's eight corners (world).
inline std::array<Eigen::Vector3d, 8> Corners(const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  std::array<Eigen::Vector3d, 8> c;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
    c[i] = p + r * s.cwiseProduct(kBlockHalf);
  }
  return c;
}

// Axis-aligned bounds of the block (world).
struct Bounds {
  Eigen::Vector3d lo, hi;
};
inline Bounds BoundsOf(const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  const auto c = Corners(p, r);
  Bounds b{c[0], c[0]};
  for (const auto& v : c) {
    b.lo = b.lo.cwiseMin(v);
    b.hi = b.hi.cwiseMax(v);
  }
  return b;
}

// How far the block's footprint is clear of the roof span along the tunnel axis (m):
// positive once it lies entirely beyond one mouth, negative while it reaches under the roof.
inline double TunnelClearance(const Bounds& b) {
  return std::max(b.lo.x() - (kTunnelCentre.x() + kRoofHalfX),
                  (kTunnelCentre.x() - kRoofHalfX) - b.hi.x());
}
// Part of the block lies under the roof and it rests on the table.
inline bool InTunnel(const Bounds& b) {
  return b.hi.x() > kTunnelCentre.x() - kRoofHalfX && b.lo.x() < kTunnelCentre.x() + kRoofHalfX &&
         b.hi.y() > kTunnelCentre.y() - kTunnelInnerHalfY &&
         b.lo.y() < kTunnelCentre.y() + kTunnelInnerHalfY && b.lo.z() < kRestTol;
}
// No part of the block lies within the tunnel's box (roof and walls, up to the roof top).
inline bool OutOfTunnel(const Bounds& b) {
  const bool overlap =
      b.hi.x() > kTunnelCentre.x() - kRoofHalfX && b.lo.x() < kTunnelCentre.x() + kRoofHalfX &&
      b.hi.y() > kTunnelCentre.y() - kTunnelOuterHalfY &&
      b.lo.y() < kTunnelCentre.y() + kTunnelOuterHalfY && b.lo.z() < kRoofTop;
  return !overlap;
}
// The block's footprint lies inside the tray interior, its centre below the wall top and
// its lowest corner within kRestTol of the tray floor (drawer frame coordinates).
inline bool InTray(const Bounds& local, double centre_z) {
  return local.lo.x() >= 0 && local.hi.x() <= kTrayInnerLength && local.lo.y() >= -kTrayHalfY &&
         local.hi.y() <= kTrayHalfY && centre_z <= kWallTop && local.lo.z() >= kFloorTop - 0.002 &&
         local.lo.z() <= kFloorTop + kRestTol;
}

/// The task's parts (scene.cc), put together in tasks.cc.
TaskParts Parts();

// Defined in planner.cc and cases.cc.
std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal);
std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& task);
std::vector<CaseSpec> CompositionCases(const LongHorizonTask& task);

}  // namespace appl::tasks::panda::retrieve_and_store
