// The shared scene of the long-horizon suite: physics options (timestep, solver, contact
// model; see docs/panda.md), materials, lights, the table (collision plane z = 0), the
// fixed cameras and the Panda.  Each task adds its objects to `worldbody` and returns
// ToString().
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "appl/sim/mjcf.h"

namespace appl::tasks::panda {

/// Fixed cameras every long-horizon scene has, in this order.
inline const std::vector<std::string> kPandaCameraNames = {"front", "top", "side", "corner"};

class PandaSceneBuilder {
 public:
  /// Builds the common document with the robot at PandaSpec::BasePos(); `model_name`
  /// becomes <mujoco model=...>.
  explicit PandaSceneBuilder(const std::string& model_name);

  /// The document and its sections, for the task to add to.
  sim::XmlElement& root() { return root_; }
  sim::XmlElement& worldbody() { return *worldbody_; }
  sim::XmlElement& asset() { return *asset_; }
  sim::XmlElement& equality() { return *equality_; }
  sim::XmlElement& actuator() { return *actuator_; }
  sim::XmlElement& contact() { return *contact_; }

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

}  // namespace appl::tasks::panda
