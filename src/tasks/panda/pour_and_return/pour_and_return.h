// pour-and-return (internal): grasp a cup holding 12 particles, pour them into a bowl by
// tilting the cup about a horizontal axis, bring it back upright and stand it in its marked
// return region.  scene.cc holds the spec, the scene and the binding, planner.cc the
// goal-conditioned planner, cases.cc the task-level and composition cases; this header the
// geometry they share.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  The cup (free body
// "container", 6 × 6 cm outside, 11 cm tall, 6 mm box walls and floor, 0.11 kg) starts at
// its start mark (0, -0.2) on the robot's right; the bowl (static: a 14 × 14 cm floor and
// four 4 cm walls, all boxes) stands in front at (0.11, 0); the return region (a 12 cm
// green square) lies at (0, 0.2) on the robot's left.  The particles are 12 free spheres
// (radius 7 mm, 4 g) stacked on the cup floor: a 3 × 3 layer and 3 in its hollows.
// The cup is grasped from behind and above with the TCP pitched 55° below the horizontal
// (fingers closing across its ±y walls, 3.5 cm below the rim), so the hand never hangs
// over the mouth; the pour is a roll of the TCP about world x.
// Layout: the cup's start offset (x, y), demonstrated within ±12 mm.
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../long_horizon.h"

namespace appl::tasks::panda::pour_and_return {

inline constexpr char kName[] = "pour-and-return";

// ---- layout (world, m) -------------------------------------------------------------------
inline const Eigen::Vector3d kStartMark{0.0, -0.20, 0.0};   // cup start (bottom centre)
inline const Eigen::Vector3d kRegionCentre{0.0, 0.20, 0.0};  // return region centre
inline const Eigen::Vector3d kBowlCentre{0.11, 0.0, 0.0};
inline constexpr double kOffsetHalfWidth = 0.012;
inline constexpr double kStartMarkHalf = 0.045;  // visual only
inline constexpr double kRegionHalf = 0.06;      // drawn square (visual only)
inline constexpr double kRegionTol = 0.025;      // container_in_region: centre within this per axis

// ---- cup (container frame: origin at the geometric centre, z along its axis) -------------
inline constexpr double kCupHalf = 0.03;     // outer half width (x and y)
inline constexpr double kCupHalfZ = 0.055;   // half height (11 cm tall)
inline constexpr double kCupWall = 0.006;
inline constexpr double kCupFloor = 0.006;
inline constexpr double kCupInner = kCupHalf - kCupWall;     // 0.024
inline constexpr double kCupFloorTop = -kCupHalfZ + kCupFloor;  // -0.049
inline constexpr double kCupFloorMass = 0.03, kCupWallMass = 0.02;

// ---- bowl (static, bowl frame at the table under its centre) -----------------------------
inline constexpr double kBowlInner = 0.07;   // interior half width
inline constexpr double kBowlWall = 0.012;
inline constexpr double kBowlBase = -0.02;   // floor and walls reach below the table (static)
inline constexpr double kBowlWallTop = 0.04;
inline constexpr double kBowlFloorTop = 0.006;

// ---- particles -----------------------------------------------------------------------------
inline constexpr int kNumParticles = 12;
inline constexpr double kParticleRadius = 0.007;
inline constexpr double kParticleMass = 0.004;
inline constexpr int kBowlGoalCount = 10;
// Contact time constant of the particles' contacts (s, 2 physics steps; their priority makes
// it apply to every contact but the finger pads'): the default 0.02 s lets a sphere falling
// at 1.7 m/s sink 1.6 cm into what it hits, through a bowl wall.
inline constexpr double kParticleTimeConst = 0.004;
// Damping of the particles' free joints (N·s/m, N·m·s/rad): negligible for their flight
// (0.05 /s decay of a 4 g sphere's speed) but it all but stops their spinning (inertia
// 7.8e-8 kg·m²), so they slide like grains instead of rolling like marbles.
inline constexpr double kParticleDamping = 0.0002;
inline constexpr double kParticleFriction = 0.8;

// ---- grasp ----------------------------------------------------------------------------------
inline constexpr double kGraspPitch = 55.0 * M_PI / 180.0;  // approach axis below the horizontal
// TCP in the container frame at the grasp: 1 cm behind the centre (toward the robot), 2 cm
// above it (3.5 cm below the rim): the hand housing then clears the rear wall by 5 mm.
inline const Eigen::Vector3d kGraspInCup{-0.01, 0.0, 0.02};

inline const std::array<const char*, kNumParticles> kParticleNames = {
    "particle_00", "particle_01", "particle_02", "particle_03", "particle_04", "particle_05",
    "particle_06", "particle_07", "particle_08", "particle_09", "particle_10", "particle_11"};

// Particle centres in the container frame at the start: a 3 × 3 layer on the floor (16 mm
// pitch, 2 mm gaps) and 3 spheres resting in its hollows, each placed 0.2-0.3 mm above
// contact so the scene starts without penetration.
inline Eigen::Vector3d ParticleInCup(int i) {
  const double z1 = kCupFloorTop + kParticleRadius + 0.0002;
  if (i < 9) return {0.016 * (i % 3 - 1), 0.016 * (i / 3 - 1), z1};
  // hollow: touches 4 floor-layer spheres at horizontal distance 8√2 mm
  const double h = std::sqrt(4 * kParticleRadius * kParticleRadius - 2 * 0.008 * 0.008);
  static const double kHollow[3][2] = {{-0.008, -0.008}, {0.008, 0.008}, {-0.008, 0.008}};
  return {kHollow[i - 9][0], kHollow[i - 9][1], z1 + h + 0.0003};
}

inline Eigen::Vector3d ContainerStart(const PandaLayout& l) {
  return kStartMark + Eigen::Vector3d(l.offsets[0], l.offsets[1], kCupHalfZ);
}

// Particle centres for a cup standing upright (yaw 0) with its centre at `cup`.
inline Eigen::Vector3d ParticleStart(const Eigen::Vector3d& cup, int i) { return cup + ParticleInCup(i); }

// TCP rotation of the grasp for a container heading `yaw`: pointing down, then pitched up
// about world y so the approach axis is kGraspPitch below the horizontal (toward +x),
// then turned by `yaw` about world z.
inline Eigen::Matrix3d GraspRotation(double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
         Eigen::AngleAxisd(-(M_PI / 2 - kGraspPitch), Eigen::Vector3d::UnitY()).toRotationMatrix() *
         TcpDown(0.0);
}

inline bool InBowl(const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - kBowlCentre;
  return std::abs(d.x()) <= kBowlInner && std::abs(d.y()) <= kBowlInner &&
         p.z() >= kBowlFloorTop && p.z() <= kBowlWallTop;
}
inline bool InCup(const Eigen::Vector3d& local) {
  return std::abs(local.x()) <= kCupInner && std::abs(local.y()) <= kCupInner &&
         local.z() >= kCupFloorTop && local.z() <= kCupHalfZ;
}

/// The task's parts (scene.cc), put together in tasks.cc.
TaskParts Parts();

// Defined in planner.cc and cases.cc.
std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal);
std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& task);
std::vector<CaseSpec> CompositionCases(const LongHorizonTask& task);

}  // namespace appl::tasks::panda::pour_and_return
