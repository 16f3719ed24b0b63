// buffer-exchange (internal): swap a red and a blue block between their marked regions
// through a free buffer region.  scene.cc holds the spec, the scene and the binding,
// planner.cc the goal-conditioned planner, cases.cc the task-level and composition cases;
// this header the geometry they share.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  Three marked square
// regions (visual only, 10 cm, blocks rest on the table plane): the red region at
// (-0.04, 0.20) on the robot's left, where the red block starts; the blue region at
// (-0.04, -0.20) on its right, where the blue block starts; the buffer at (0.12, 0), in
// front of the robot, free.  Blocks: 4 cm cubes of 0.2 kg.  Success: the red block lies in
// the blue region and the blue block in the red region, both released.  Demonstrated
// sequence: buffer_red (red to the buffer), place_blue (blue into the red region),
// place_red (red from the buffer into the blue region).
// Layout: each block's offset (x, y) from its region centre, demonstrated within ±12 mm.
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../long_horizon.h"

namespace appl::tasks::panda::buffer_exchange {

inline constexpr char kName[] = "buffer-exchange";

// ---- layout (world, m) -------------------------------------------------------------------
enum Region { kRedRegion = 0, kBlueRegion = 1, kBuffer = 2, kNumRegions = 3 };
inline const std::array<Eigen::Vector3d, kNumRegions> kRegionCentre = {
    Eigen::Vector3d(-0.04, 0.20, 0.0), Eigen::Vector3d(-0.04, -0.20, 0.0),
    Eigen::Vector3d(0.12, 0.0, 0.0)};
inline const char* const kRegionName[kNumRegions] = {"red region", "blue region", "buffer"};
inline constexpr double kRegionHalf = 0.05;   // marked squares: 10 cm
inline constexpr double kBlockHalf = 0.02;    // 4 cm cubes
inline constexpr double kBlockMass = 0.2;
inline constexpr double kOffsetHalfWidth = 0.012;
// A block lies in a region: centre within kInTol per axis of the region centre (at least
// 3/4 of its footprint on the mark), resting on the table, released.
inline constexpr double kInTol = 0.035;
inline constexpr double kRestZMin = 0.01, kRestZMax = 0.03;  // centre height of a resting block
// A region is occupied while a block's footprint overlaps its square and the block is
// below kOccupiedZ (on the table or being put down or picked up, not carried over it).
inline constexpr double kOccupyTol = kRegionHalf + kBlockHalf;
inline constexpr double kOccupiedZ = 0.06;
// A held block: grasped and its centre above this height (lifted 3 cm off the table).
inline constexpr double kHeldZ = 0.05;
// at_start: within 1 cm (horizontal) of the episode-start position, resting, released.
inline constexpr double kAtStartTol = 0.01;

inline Eigen::Vector3d RedStart(const PandaLayout& l) {
  return kRegionCentre[kRedRegion] + Eigen::Vector3d(l.offsets[0], l.offsets[1], kBlockHalf);
}
inline Eigen::Vector3d BlueStart(const PandaLayout& l) {
  return kRegionCentre[kBlueRegion] + Eigen::Vector3d(l.offsets[2], l.offsets[3], kBlockHalf);
}

inline bool Resting(const Eigen::Vector3d& p) { return p.z() >= kRestZMin && p.z() <= kRestZMax; }
inline bool CentreIn(const Eigen::Vector3d& p, int region, double tol) {
  const Eigen::Vector3d& c = kRegionCentre[region];
  return std::abs(p.x() - c.x()) <= tol && std::abs(p.y() - c.y()) <= tol;
}
inline bool InRegion(const Eigen::Vector3d& p, int region) { return CentreIn(p, region, kInTol) && Resting(p); }
inline bool Occupies(const Eigen::Vector3d& p, int region) {
  return CentreIn(p, region, kOccupyTol) && p.z() < kOccupiedZ;
}

/// The task's parts (scene.cc), put together in tasks.cc.
TaskParts Parts();

// Defined in planner.cc and cases.cc.
std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal);
std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& task);
std::vector<CaseSpec> CompositionCases(const LongHorizonTask& task);

}  // namespace appl::tasks::panda::buffer_exchange
