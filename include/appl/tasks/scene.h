// The shared scene of both suites: physics options, materials, a light, the floor, the
// table (its top is the collision plane z = 0), the four fixed cameras and the robot (the
// mocap gripper or the Panda).  What differs between the suites is data, SceneOptions:
// SingleSkillScene() (Meta-World's timing and solver, the gripper) and PandaScene()
// (implicit integration, the arm at its base).  Each task adds its objects to
// `worldbody` and returns ToString().
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "appl/sim/mjcf.h"

namespace appl::tasks {

/// Fixed cameras every scene has, in this order.
inline const std::vector<std::string> kCameraNames = {"front", "top", "side", "corner"};

/// What a scene's common part is made of.
struct SceneOptions {
  enum class Robot { kGripper, kPanda };
  struct Camera {
    std::string name;
    Eigen::Vector3d eye, target;
    double fovy = 45;
  };
  Robot robot = Robot::kGripper;
  double timestep = 0;          ///< physics step (s)
  bool implicit = false;        ///< implicit integrator (PD damping taken implicitly)
  double impratio = 1;          ///< friction-to-normal impedance ratio (elliptic cones)
  int noslip_iterations = 0;    ///< 0: no noslip pass
  int njmax = 0, nconmax = 0;   ///< constraint and contact buffers
  Eigen::Vector2d floor_texture_repeat{8, 8};
  Eigen::Vector3d light_pos, light_dir;
  Eigen::Vector3d floor_pos;
  Eigen::Vector3d table_centre;  ///< centre of the table top (z = 0)
  Eigen::Vector2d table_half;    ///< half extents of the visible top (m)
  std::vector<Camera> cameras;   ///< kCameraNames, in that order
};

/// The single-skill suite's scene: 2.5 ms Newton steps (5 per 80 Hz control step), the
/// mocap gripper, the table around y = 0.6 with the robot's side toward -y.
SceneOptions SingleSkillScene();
/// The long-horizon suite's scene: 2 ms implicit steps (25 per 20 Hz control step),
/// impratio 10 and two noslip iterations, the Panda at PandaSpec::BasePos().
SceneOptions PandaScene();

class SceneBuilder {
 public:
  /// Builds the common document; `model_name` becomes <mujoco model=...>.
  SceneBuilder(const std::string& model_name, const SceneOptions& options);
  /// The single-skill scene (SingleSkillScene()).
  explicit SceneBuilder(const std::string& model_name)
      : SceneBuilder(model_name, SingleSkillScene()) {}

  sim::XmlElement& root() { return root_; }
  sim::XmlElement& worldbody() { return *worldbody_; }
  sim::XmlElement& asset() { return *asset_; }
  sim::XmlElement& equality() { return *equality_; }
  sim::XmlElement& actuator() { return *actuator_; }
  sim::XmlElement& contact() { return *contact_; }

  /// Adds a visual-only goal marker (a translucent sphere site) at `pos`.
  void AddGoalMarker(const Eigen::Vector3d& pos, double radius = 0.02);
  /// Adds a free-floating box body `name` (a block) with half sizes `half` (m) at `pos`
  /// (world, m) turned by `yaw` (rad) about world z, mass `mass` (kg), material
  /// `material`.  Its free joint is "<name>_free" and its geom "<name>_geom".
  sim::XmlElement& AddBlock(const std::string& name, const Eigen::Vector3d& pos, double yaw,
                            const Eigen::Vector3d& half, double mass, const std::string& material);

  /// The MJCF text (byte-identical for identical builds).
  std::string ToString() const { return root_.ToString(); }

 private:
  sim::XmlElement root_;
  sim::XmlElement* worldbody_;
  sim::XmlElement* asset_;
  sim::XmlElement* equality_;
  sim::XmlElement* actuator_;
  sim::XmlElement* contact_;
};

}  // namespace appl::tasks
