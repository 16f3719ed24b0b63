// APPL's Panda in MuJoCo: the procedural model (AddPanda) and its binding in a compiled
// model (PandaArm) — joint PD targets, the binary gripper, gravity compensation and
// measurements.  All numbers are in spec.h; docs/panda.md explains them.
//
// Model summary: link0 fixed at the base position; link1..link7 on hinge joints
// "panda_joint1".."panda_joint7" in the DH frames; "panda_hand" at the flange turned -45°
// about z; site "tcp" 0.1034 m along the hand z; fingers "panda_finger_l" / "_r" on slides
// "panda_finger_joint_l" / "_r" (0..0.04 m along hand +y / -y) with box pads "pad_l" /
// "pad_r" whose inner faces meet at the hand's y = 0 when closed.  Every robot geom has
// contype 2 / conaffinity 1: it collides with the scene (contype 1) but never with the
// robot itself.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>

#include "appl/sim/mjcf.h"
#include "appl/sim/model.h"
#include "appl/tasks/panda/spec.h"

namespace appl::tasks::panda {

/// Adds the robot's materials ("panda_white", "panda_dark", "panda_pad") to <asset>.
void AddPandaMaterials(sim::XmlElement& asset);

/// Adds the robot bodies under `worldbody` with link0 at `base` (world frame, m) and its
/// nine `general` position actuators under `actuator`: "panda_act1".."panda_act7" (joint
/// targets, rad) and "panda_finger_act_l" / "_r" (finger targets, m).
void AddPanda(sim::XmlElement& worldbody, sim::XmlElement& actuator,
              const Eigen::Vector3d& base = PandaSpec::BasePos());

/// Ids and addresses of the robot in a compiled model, and everything that reads or drives
/// it.  Holds no simulation state: one binding serves any mjData of its model.
class PandaArm {
 public:
  /// Resolves the robot's names; throws appl::Error naming a missing one.
  explicit PandaArm(const sim::Model& model);

  /// Places the arm at `q` (rad) at rest with the fingers at `finger` (m, each) and
  /// targets equal to that configuration.  Call after mj_resetData.
  void SetConfiguration(mjData* d, const JointVector& q, double finger) const;

  /// Sets the actuator targets: arm joints to `q_target` (rad, clipped to the joint
  /// limits) and both fingers to PandaSpec::FingerTarget(gripper).  `gripper` must lie in
  /// [-1, 1] (+1 closes, -1 opens); throws appl::Error otherwise.
  void SetCommand(mjData* d, const JointVector& q_target, double gripper) const;

  /// One control step: SetCommand, PandaSpec::kSubsteps physics steps (Substep), then
  /// positions and contacts of the new state (mj_kinematics, mj_comPos, mj_collision —
  /// never mj_forward, which would overwrite the solver's warm start).
  void ControlStep(const mjModel* m, mjData* d, const JointVector& q_target, double gripper) const;
  /// Positions and contacts of the current state without touching any input of the next
  /// step (mj_kinematics, mj_comPos, mj_collision).
  static void Refresh(const mjModel* m, mjData* d);

  /// One physics step with gravity compensation: mj_step1 (positions), then the gravity
  /// part of the bias force of every robot dof is written to qfrc_applied, then mj_step2.
  /// The compensation is a function of qpos only, so a restored state steps bit-exactly.
  void Substep(const mjModel* m, mjData* d) const;
  /// Writes the compensation for the current positions (xanchor, xaxis, subtree_com must
  /// be current: after mj_kinematics + mj_comPos or mj_step1).
  void CompensateGravity(const mjModel* m, mjData* d) const;

  /// Measured arm joint positions (rad) and velocities (rad/s).
  JointVector JointPos(const mjData* d) const;
  JointVector JointVel(const mjData* d) const;
  /// Current arm joint targets (rad) and the gripper command they came from.
  JointVector JointTarget(const mjData* d) const;
  double GripperCommand(const mjData* d) const;
  /// Finger positions (m, left then right): 0 closed .. 0.04 open.
  std::array<double, 2> FingerPos(const mjData* d) const;
  /// Distance between the pads' inner faces (m): the sum of the finger positions.
  double GripperWidth(const mjData* d) const;

  /// TCP position (m), rotation and quaternion (w, x, y, z), world frame (from the "tcp"
  /// site; positions must be current).
  Eigen::Vector3d TcpPos(const mjData* d) const;
  Eigen::Matrix3d TcpRot(const mjData* d) const;
  Eigen::Vector4d TcpQuat(const mjData* d) const;

  /// Whether the left (+y) / right pad touches a geom of body `body` in d->contact.
  bool PadTouchesBody(const mjModel* m, const mjData* d, int body, bool left) const;
  /// Both pads touch body `body` (a two-finger grasp).
  bool BothPadsTouchBody(const mjModel* m, const mjData* d, int body) const;
  /// Both pads touch geom `geom`.
  bool BothPadsTouchGeom(const mjData* d, int geom) const;
  /// Any robot geom touches body `body`.
  bool RobotTouchesBody(const mjModel* m, const mjData* d, int body) const;
  /// Whether `body` belongs to the robot.
  bool IsRobotBody(const mjModel* m, int body) const;

  /// Body id of "panda_hand" and site id of "tcp".
  int hand_body() const { return hand_body_; }
  int tcp_site() const { return tcp_site_; }
  /// qpos and dof addresses of the arm joints 1..7.
  const std::array<int, kArmDof>& qpos_adr() const { return qpos_adr_; }
  const std::array<int, kArmDof>& dof_adr() const { return dof_adr_; }

 private:
  std::array<int, kArmDof> qpos_adr_{}, dof_adr_{}, act_{};
  std::array<int, 2> finger_qpos_{}, finger_dof_{}, finger_act_{};
  std::array<int, 2> pad_geom_{};
  std::vector<int> comp_joints_;  // joints whose dofs get gravity compensation
  int root_body_ = 0;  // link0: every robot body has it as its root
  int hand_body_ = 0, tcp_site_ = 0;
};

}  // namespace appl::tasks::panda
