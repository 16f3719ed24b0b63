// The mocap-driven two-finger gripper of the single-skill suite.
//
// The hand is a free-floating body on three world-axis slide joints (so its orientation
// is fixed by construction), pulled by a soft `connect` constraint toward a mocap target.
// Each control step adds min(|a|, 1) cm per axis to the mocap target, clipped to the hand
// workspace and to within kMaxLead of the hand; the hand trails the target like
// Meta-World's welded Sawyer hand.  Two finger
// slides close along world y.  Gravity on the hand and fingers is cancelled through
// qfrc_applied (MuJoCo 2.2.2 has no gravcomp).  See docs/gripper.md for what this
// simplifies relative to an arm.
#pragma once

#include <array>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "appl/sim/mjcf.h"
#include "appl/sim/model.h"

namespace appl::tasks {

/// A native command of the single-skill suite: (dx, dy, dz, g) in [-1, 1]^4.
/// dx..dz move the gripper by up to 1 cm per control step; g > 0 closes, g < 0 opens.
using Action = std::array<double, 4>;

/// Geometry and control constants of the gripper (metres, seconds, newtons).
struct GripperSpec {
  static constexpr double kStepScale = 0.01;  ///< metres of mocap motion per unit action
  static constexpr double kControlDt = 0.0125;  ///< 80 Hz control
  static constexpr double kPhysicsDt = 0.0025;  ///< physics timestep
  static constexpr int kFrameSkip = 5;
  /// Workspace of the mocap target (the hand body), world frame.
  static inline const Eigen::Vector3d kLow{-0.5, 0.40, 0.05};
  static inline const Eigen::Vector3d kHigh{0.5, 1.0, 0.5};
  /// Largest per-axis distance the mocap target may lead the hand body by.
  static constexpr double kMaxLead = 0.05;
  /// Initial hand body position.
  static inline const Eigen::Vector3d kHome{0.0, 0.6, 0.2};
  /// Tool centre point (between the finger pads) below the hand body origin.
  static constexpr double kTcpOffsetZ = -0.045;
  /// Finger pad centre |y| when fully open, and finger travel.
  static constexpr double kPadOpenY = 0.052;
  static constexpr double kFingerTravel = 0.04;
  /// Aperture normalization: pad distance / kApertureScale, clipped to [0, 1].
  static constexpr double kApertureScale = 0.1;
  /// Maximum squeeze force of each finger.
  static constexpr double kGripForce = 25.0;
};

/// Adds the hand, fingers, mocap target, constraint and actuators to a scene.
void AddGripper(sim::XmlElement& worldbody, sim::XmlElement& equality,
                sim::XmlElement& actuator);

/// Ids of the gripper in a compiled model.
class GripperBinding {
 public:
  explicit GripperBinding(const sim::Model& model);

  /// Sets the initial hand pose and gravity compensation (after mj_resetData).
  void Reset(const mjModel* m, mjData* d) const;
  /// Applies one action: clip to [-1,1]^4, move the mocap target, set the finger command.
  void Apply(const mjModel* m, mjData* d, const Action& action) const;

  /// Tool centre point, world frame (the observation's hand_pos).
  Eigen::Vector3d Tcp(const mjData* d) const;
  /// Pad-centre distance / 0.1 clipped to [0, 1]: 1 open, 0.23 closed on nothing.
  double Aperture(const mjData* d) const;
  /// Mocap target position, world frame.
  Eigen::Vector3d Target(const mjData* d) const;

  /// Whether geom `geom` touches the left / right finger pad in the current contacts.
  bool PadTouches(const mjData* d, int geom, bool left) const;
  /// Whether both pads touch a geom of body `body` (a grasp).
  bool BothPadsTouchBody(const mjModel* m, const mjData* d, int body) const;
  /// Whether any finger geom touches a geom of body `body`.
  bool AnyFingerTouchesBody(const mjModel* m, const mjData* d, int body) const;

  int hand_body() const { return hand_body_; }

 private:
  int hand_body_, mocap_, tcp_site_, pad_l_, pad_r_, finger_l_body_, finger_r_body_;
  int act_l_, act_r_, dof_z_;
  double comp_force_;
};

}  // namespace appl::tasks
