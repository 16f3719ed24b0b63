// The numbers that define APPL's Panda arm for the long-horizon suite (Exp. 2): the
// published modified-DH kinematics, joint limits and link masses, the hand and TCP
// offsets, and our control constants.  See docs/panda.md for where each number comes from.
#pragma once

#include <array>
#include <cmath>

#include <Eigen/Core>

namespace appl::tasks::panda {

/// Number of arm joints.
inline constexpr int kArmDof = 7;

/// Joint-space vector of the arm (rad, rad/s or N·m, per use), joints 1..7 in order.
using JointVector = Eigen::Matrix<double, kArmDof, 1>;

/// One row of the modified (Craig) DH table.  Frame i is frame i-1 followed by
/// Rx(alpha)·Tx(a)·Rz(q_i)·Tz(d); joint i rotates about the z axis of frame i.
struct DhRow {
  double a;      ///< m
  double d;      ///< m
  double alpha;  ///< rad
};

struct PandaSpec {
  // ---- kinematics -----------------------------------------------------------------------
  /// DH rows of joints 1..7.
  static constexpr std::array<DhRow, kArmDof> kDh = {{
      {0.0, 0.333, 0.0},
      {0.0, 0.0, -M_PI / 2},
      {0.0, 0.316, M_PI / 2},
      {0.0825, 0.0, M_PI / 2},
      {-0.0825, 0.384, -M_PI / 2},
      {0.0, 0.0, M_PI / 2},
      {0.088, 0.0, M_PI / 2},
  }};
  /// Flange = frame 7 translated along its z by this (m).
  static constexpr double kFlangeD = 0.107;
  /// Hand = flange rotated about its z by this (rad).
  static constexpr double kHandYaw = -M_PI / 4;
  /// TCP (between the finger pads) along the hand z axis (m).
  static constexpr double kTcpOffset = 0.1034;
  /// Finger bodies along the hand z axis (m); each finger slides along hand ±y.
  static constexpr double kFingerOffset = 0.0584;
  /// Travel of each finger (m): 0 closed (pads touch), 0.04 open (8 cm between pads).
  static constexpr double kFingerTravel = 0.04;

  // ---- limits (per joint 1..7) ----------------------------------------------------------
  static constexpr std::array<double, kArmDof> kQMin = {-2.8973, -1.7628, -2.8973, -3.0718,
                                                        -2.8973, -0.0175, -2.8973};
  static constexpr std::array<double, kArmDof> kQMax = {2.8973, 1.7628, 2.8973, -0.0698,
                                                        2.8973, 3.7525, 2.8973};
  /// Joint speed limits (rad/s).
  static constexpr std::array<double, kArmDof> kQdMax = {2.175, 2.175, 2.175, 2.175,
                                                         2.61, 2.61, 2.61};
  /// Published torque limits (N·m); documented, the PD uses kForceLimit (see docs/panda.md).
  static constexpr std::array<double, kArmDof> kTauMax = {87, 87, 87, 87, 12, 12, 12};
  /// Rest (home) configuration (rad): TCP 0.17 m above the world origin, pointing down.
  static constexpr std::array<double, kArmDof> kRest = {0.0,         M_PI / 8, 0.0,
                                                        -5 * M_PI / 8, 0.0,    3 * M_PI / 4,
                                                        M_PI / 4};

  // ---- masses (kg) ----------------------------------------------------------------------
  /// link0 (base) .. link7.
  static constexpr std::array<double, 8> kLinkMass = {0.63, 4.97, 0.65, 3.23,
                                                      3.59, 1.23, 1.67, 0.74};
  static constexpr double kHandMass = 0.73;
  static constexpr double kFingerMass = 0.015;

  // ---- placement --------------------------------------------------------------------------
  /// Base (link0 origin) in the world frame (m); the table top is the plane z = 0.
  static Eigen::Vector3d BasePos() { return {-0.615, 0.0, 0.0}; }

  // ---- control ----------------------------------------------------------------------------
  /// Control period (s): 20 Hz.
  static constexpr double kControlDt = 0.05;
  /// Physics timestep (s) and physics steps per control step.
  static constexpr double kPhysicsDt = 0.002;
  static constexpr int kSubsteps = 25;
  /// Arm joint PD: stiffness (N·m/rad), damping (N·m·s/rad), force limit (N·m).
  static constexpr double kKp = 1e3;
  static constexpr double kKv = 1e2;
  static constexpr double kForceLimit = 100.0;
  /// Rotor inertia added to every arm joint (kg·m²).
  static constexpr double kArmature = 0.1;
  /// Finger PD (per finger): stiffness (N/m), damping (N·s/m), force limit (N).
  static constexpr double kFingerKp = 1e3;
  static constexpr double kFingerKv = 1e2;
  static constexpr double kFingerForceLimit = 100.0;
  static constexpr double kFingerArmature = 0.05;
  /// Finger target (m) for gripper command -1 (open) and +1 (closed).  The closed target
  /// lies below the travel so that closed fingers keep squeezing what they hold.
  static constexpr double kFingerOpenTarget = 0.04;
  static constexpr double kFingerClosedTarget = -0.01;
  /// Friction of the finger pads (sliding, torsional, rolling).
  static constexpr double kPadFriction = 2.0;

  /// Rest configuration, joint limits and speed limits as JointVectors.
  static JointVector Rest() { return Eigen::Map<const JointVector>(kRest.data()); }
  static JointVector QMin() { return Eigen::Map<const JointVector>(kQMin.data()); }
  static JointVector QMax() { return Eigen::Map<const JointVector>(kQMax.data()); }
  static JointVector QdMax() { return Eigen::Map<const JointVector>(kQdMax.data()); }
  /// Finger target (m) of a gripper command g in [-1, 1] (g is clipped): linear from
  /// kFingerOpenTarget at -1 to kFingerClosedTarget at +1.
  static double FingerTarget(double g);
};

/// Name of arm joint i (0-based): "panda_joint1" .. "panda_joint7".
const char* ArmJointName(int i);

}  // namespace appl::tasks::panda
