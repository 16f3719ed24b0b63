// The shared scene of the single-skill suite: physics options (Meta-World's timing and
// solver), materials, lights, the table, the fixed camera set and the gripper.  Each
// task adds its objects to `worldbody` and returns ToString().
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "appl/sim/mjcf.h"

namespace appl::tasks {

/// Fixed cameras every single-skill scene has, in this order.
inline const std::vector<std::string> kCameraNames = {"front", "top", "side", "corner"};

class SceneBuilder {
 public:
  /// Builds the common document; `model_name` becomes <mujoco model=...>.
  explicit SceneBuilder(const std::string& model_name);

  sim::XmlElement& root() { return root_; }
  sim::XmlElement& worldbody() { return *worldbody_; }
  sim::XmlElement& asset() { return *asset_; }
  sim::XmlElement& equality() { return *equality_; }
  sim::XmlElement& actuator() { return *actuator_; }
  sim::XmlElement& contact() { return *contact_; }

  /// Adds a visual-only goal marker (a translucent sphere site) at `pos`.
  void AddGoalMarker(const Eigen::Vector3d& pos, double radius = 0.02);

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
