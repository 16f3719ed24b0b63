// The visual setup every APPL scene shares: offscreen buffer size, shadows, lighting of the
// headlight, sky and table textures, and one palette of named materials.  Rendering only:
// none of it changes the physics.
#pragma once

#include <string>

#include <Eigen/Core>

#include "appl/sim/mjcf.h"

namespace appl::sim {

/// Adds <visual> and the <asset> textures and materials to `root` (a <mujoco> element) and
/// returns the <asset> element.  Materials: table (checker, repeated `table_repeat`
/// times), gripper, gripper_dark, pad, red, blue, green, pad_green, yellow, wood,
/// wood_light, metal, dark, white, goal (translucent green).
XmlElement& AddStandardLook(XmlElement& root, const Eigen::Vector2d& table_repeat);

/// xyaxes attribute for a camera at `eye` looking at `target` (world z up).
std::string LookAtXyAxes(const Eigen::Vector3d& eye, const Eigen::Vector3d& target);

}  // namespace appl::sim
