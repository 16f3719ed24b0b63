// covered-peg-assembly (internal): open the hinged cover of a box, take out the square peg
// lying in it, stand the peg up in the hand and insert it into the square hole of a
// fixture.  scene.cc holds the spec, the scene and the binding, planner.cc the scripted
// planner, cases.cc the task-level and composition cases; this header the geometry they
// share.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.
//
// Box (static, body "box", origin on the table at kBoxPos = (-0.06, 0.23), the robot's
// left): four walls 8 mm thick and 35 mm tall around an interior of 180 (x) × 150 (y) mm;
// its floor is the table.  Cover (body "cover", hinge "cover_hinge" along the top outer
// edge of the far (+y) wall, range [0, 1.92] rad, 0 = closed): a 6 mm slab over the whole
// box; gravity holds it closed on the joint's lower limit (cover-box contacts are
// excluded) and, once past vertical, open on the upper one.  Handle: a square bar 12 mm
// thick and 80 mm long (along x) on two posts, 20 mm in front of the slab's near (-y) edge
// and 26 mm above its underside; the bar is its own body on a passive hinge
// ("handle_hinge", parallel to the cover's, weak spring), so the fingers hold it fixed
// while the cover swings about it.  The cover is opened by gripping the bar from above
// (fingers closing along y) and carrying it along the cover's arc.
//
// Peg (free body "peg"): a 20 × 20 × 80 mm square bar of 0.08 kg lying on the table in the
// box, its long axis (body x) along world y.  Fixture (static, body "fixture") at kHolePos
// = (-0.04, -0.2), the robot's right: a 64 mm square block 50 mm tall with a 24 mm square
// through hole (2 mm clearance per side), faces along the world axes.
//
// Reorientation (documented choice): the peg is picked from above 22 mm from its near (-y)
// end, fingers closing along x; it is carried to a station between box and fixture and
// turned with the hand by 90° about world x, so that the hand points along -y (toward the
// fixture side, wrist behind it) and the peg hangs upright below the fingers; it is then
// staged 15 mm above the hole, centred on the hole axis and lowered in.  (Turning the hand
// to point along ±x instead runs joint 6 into its limit or the arm out of reach.)
// Success: the peg stands in the hole (lower end at least 30 mm below the fixture top,
// within 4 mm of the hole axis) with its axis within 5° of vertical.
//
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../long_horizon.h"

namespace appl::tasks::panda::covered_peg_assembly {

inline constexpr char kName[] = "covered-peg-assembly";

// ---- box and cover (box frame: origin on the table under the interior centre) -----------
inline const Eigen::Vector3d kBoxPos{-0.06, 0.23, 0.0};
inline constexpr double kInnerHalfX = 0.09, kInnerHalfY = 0.075;
inline constexpr double kWall = 0.008;
inline constexpr double kWallTop = 0.035;
inline constexpr double kOuterHalfX = kInnerHalfX + kWall, kOuterHalfY = kInnerHalfY + kWall;
inline constexpr double kCoverThick = 0.006;
inline constexpr double kCoverMax = 1.92;     // hinge range [0, kCoverMax] (110°)
inline constexpr double kOpenThreshold = 1.6;  // cover_open: past vertical, it stays open
inline constexpr double kClosedThreshold = 0.05;
// Hinge axis (world -x, so that a positive angle lifts the front edge) through this point
// of the box frame: the top outer edge of the far (+y) wall.
inline const Eigen::Vector3d kHingeInBox{0.0, kOuterHalfY, kWallTop};
// The handle bar's centre in the cover frame (origin on the hinge axis, axes the world's
// when closed): 20 mm in front of the slab's front (-y) edge, 26 mm above its underside.
inline const Eigen::Vector3d kBarInCover{0.0, -2 * kOuterHalfY - 0.020, 0.026};
inline constexpr double kBarHalfX = 0.04, kBarHalfY = 0.006, kBarHalfZ = 0.006;

// ---- peg --------------------------------------------------------------------------------
inline constexpr double kPegHalfLen = 0.04, kPegHalf = 0.01;
inline constexpr double kPegMass = 0.08;
inline constexpr double kPegOffsetX = 0.010, kPegOffsetY = 0.012;  // demonstrated half widths

// ---- fixture with the square hole -------------------------------------------------------
inline const Eigen::Vector3d kHolePos{-0.04, -0.2, 0.0};  // hole axis on the table
inline constexpr double kHoleHalf = 0.012;      // 24 mm square
inline constexpr double kFixtureWall = 0.02;    // outer half 0.032
inline constexpr double kFixtureTop = 0.05;
// success thresholds
inline constexpr double kInsertDepth = 0.03;        // lower end below the fixture top
inline constexpr double kAxisTol = 0.004;           // lower end centre from the hole axis
inline constexpr double kUprightTol = 5.0 * M_PI / 180;
inline constexpr double kStageMaxHeight = 0.06;     // peg_staged: lowest point at most this above the top
inline constexpr double kInHandHeight = 0.05;       // peg_in_hand: lowest point above this

inline Eigen::Vector3d PegStart(const PandaLayout& l) {
  return kBoxPos + Eigen::Vector3d(l.offsets[0], l.offsets[1], kPegHalf);
}
inline Eigen::Vector3d HingePos() { return kBoxPos + kHingeInBox; }
// World position of the handle bar's centre for cover angle `a` (rad).
inline Eigen::Vector3d HandleAt(double a) {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(a, -Eigen::Vector3d::UnitX()).toRotationMatrix();
  return HingePos() + r * kBarInCover;
}
inline Eigen::Vector3d HoleTop() { return kHolePos + Eigen::Vector3d(0, 0, kFixtureTop); }

// The peg's geometry from its pose: long axis (unit), lowest point height, and the centre of
// its lower end face.
struct PegGeom {
  Eigen::Vector3d centre, axis, lower_end;
  double lowest = 0;  // m: height of the lowest corner
  double tilt = 0;    // rad: angle between the long axis and the vertical
};
inline PegGeom PegGeometry(const Eigen::Vector3d& c, const Eigen::Matrix3d& r) {
  PegGeom g;
  g.centre = c;
  g.axis = r.col(0);
  g.lowest = c.z() - (std::abs(r(2, 0)) * kPegHalfLen + std::abs(r(2, 1)) * kPegHalf +
                      std::abs(r(2, 2)) * kPegHalf);
  g.tilt = std::acos(std::min(1.0, std::abs(r(2, 0))));
  g.lower_end = c - (r(2, 0) >= 0 ? 1.0 : -1.0) * kPegHalfLen * g.axis;
  return g;
}

/// The task's parts (scene.cc), put together in tasks.cc.
TaskParts Parts();

// Defined in planner.cc and cases.cc.
std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal);
std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& task);
std::vector<CaseSpec> CompositionCases(const LongHorizonTask& task);

}  // namespace appl::tasks::panda::covered_peg_assembly
