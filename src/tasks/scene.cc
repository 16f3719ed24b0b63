#include "appl/tasks/scene.h"

#include "appl/sim/look.h"
#include "appl/tasks/gripper.h"
#include "appl/tasks/panda/arm.h"

namespace appl::tasks {

SceneOptions SingleSkillScene() {
  SceneOptions o;
  o.robot = SceneOptions::Robot::kGripper;
  // Meta-World's timing and solver: 2.5 ms physics step, 5 substeps per 80 Hz control step.
  o.timestep = GripperSpec::kPhysicsDt;
  o.impratio = 1.0;
  o.njmax = 1500;
  o.nconmax = 400;
  o.floor_texture_repeat = {8, 8};
  o.light_pos = {0.4, -0.2, 1.5};
  o.light_dir = {-0.25, 0.45, -1};
  o.floor_pos = {0, 0.6, -0.75};
  // The visible top spans x in [-0.7, 0.7], y in [0.15, 1.05].
  o.table_centre = {0, 0.6, 0};
  o.table_half = {0.7, 0.45};
  // The robot's side is -y: "front" looks over the gripper's shoulder at the work area.
  o.cameras = {{"front", {0.0, 0.12, 0.62}, {0.0, 0.74, 0.06}, 48},
               {"top", {0.0, 0.7, 1.1}, {0.0, 0.7, 0.0}, 50},
               {"side", {0.8, 0.7, 0.32}, {0.0, 0.72, 0.1}, 45},
               {"corner", {0.55, 0.22, 0.55}, {-0.02, 0.74, 0.06}, 48}};
  return o;
}

SceneOptions PandaScene() {
  using S = panda::PandaSpec;
  SceneOptions o;
  o.robot = SceneOptions::Robot::kPanda;
  // 2 ms physics, 25 steps per 20 Hz control step.  The implicit integrator takes the
  // PD's velocity term (kv = 100 on light wrist and finger dofs) implicitly; an explicit
  // step would need dt < 2·inertia/kv.  Elliptic cones with impratio 10 and a tight
  // Newton tolerance keep grasped objects from creeping; two noslip iterations remove the
  // remaining slow slide of a held block under gravity.
  o.timestep = S::kPhysicsDt;
  o.implicit = true;
  o.impratio = 10.0;
  o.noslip_iterations = 2;
  o.njmax = 2000;
  o.nconmax = 500;
  o.floor_texture_repeat = {10, 8};
  o.light_pos = {0.3, -0.3, 1.6};
  o.light_dir = {-0.2, 0.3, -1};
  o.floor_pos = {0, 0, -0.75};
  // The visible top spans x in [-0.85, 0.55], y in [-0.6, 0.6]; the robot stands on it at
  // x = -0.615.
  o.table_centre = {-0.15, 0, 0};
  o.table_half = {0.7, 0.6};
  // "front" faces the robot across the work area (from +x, high enough to see over a
  // cabinet); "top" looks straight down on robot and work area.
  o.cameras = {{"front", {0.8, 0.0, 0.95}, {-0.15, 0.0, 0.0}, 45},
               {"top", {-0.15, 0.0, 1.6}, {-0.15, 0.0, 0.0}, 45},
               {"side", {-0.05, -1.0, 0.45}, {-0.05, 0.0, 0.08}, 45},
               {"corner", {0.55, -0.7, 0.6}, {-0.1, 0.0, 0.05}, 48}};
  return o;
}

SceneBuilder::SceneBuilder(const std::string& model_name, const SceneOptions& o) : root_("mujoco") {
  root_.Set("model", model_name);
  root_.Add("compiler").Set("angle", "radian").Set("inertiafromgeom", "auto");
  auto& option = root_.Add("option");
  option.Set("timestep", o.timestep);
  if (o.implicit) option.Set("integrator", "implicit");
  option.Set("solver", "Newton").Set("iterations", 50).Set("tolerance", 1e-10).Set("cone", "elliptic")
      .Set("impratio", o.impratio);
  if (o.noslip_iterations > 0) option.Set("noslip_iterations", o.noslip_iterations);
  root_.Add("size").Set("njmax", o.njmax).Set("nconmax", o.nconmax);
  asset_ = &sim::AddStandardLook(root_, o.floor_texture_repeat);
  if (o.robot == SceneOptions::Robot::kPanda) panda::AddPandaMaterials(*asset_);

  worldbody_ = &root_.Add("worldbody");
  worldbody_->Add("light").Set("name", "key").Set("directional", "true").Set("pos", o.light_pos)
      .Set("dir", o.light_dir).Set("diffuse", {0.55, 0.55, 0.55}).Set("castshadow", "true");
  worldbody_->Add("geom").Set("name", "floor").Set("type", "plane").Set("size", {3, 3, 0.1})
      .Set("pos", o.floor_pos).Set("rgba", {0.35, 0.36, 0.38, 1}).Set("contype", 0)
      .Set("conaffinity", 0);
  // Table top at z = 0.  Its collision geometry is a plane: MuJoCo 2.2.2 has dedicated
  // plane-box and plane-cylinder contacts (several points), whereas cylinder-box goes
  // through the general convex solver with a single contact point, under which a resting
  // puck slowly sinks.
  const Eigen::Vector3d c = o.table_centre;
  const Eigen::Vector2d h = o.table_half;
  worldbody_->Add("geom").Set("name", "table").Set("type", "plane").Set("size", {h.x(), h.y(), 0.02})
      .Set("pos", c).Set("material", "table");
  worldbody_->Add("geom").Set("name", "table_slab").Set("type", "box")
      .Set("size", {h.x(), h.y(), 0.02}).Set("pos", {c.x(), c.y(), -0.0201}).Set("material", "table")
      .Set("contype", 0).Set("conaffinity", 0);
  worldbody_->Add("geom").Set("name", "table_base").Set("type", "box")
      .Set("size", {h.x() - 0.1, h.y() - 0.1, 0.365}).Set("pos", {c.x(), c.y(), -0.405})
      .Set("material", "dark").Set("contype", 0).Set("conaffinity", 0);
  for (const auto& cam : o.cameras) {
    worldbody_->Add("camera").Set("name", cam.name).Set("pos", cam.eye)
        .Set("xyaxes", sim::LookAtXyAxes(cam.eye, cam.target)).Set("fovy", cam.fovy);
  }

  if (o.robot == SceneOptions::Robot::kPanda) {
    actuator_ = &root_.Add("actuator");
    panda::AddPanda(*worldbody_, *actuator_);
    equality_ = &root_.Add("equality");
  } else {
    equality_ = &root_.Add("equality");
    actuator_ = &root_.Add("actuator");
  }
  contact_ = &root_.Add("contact");
  if (o.robot == SceneOptions::Robot::kGripper) AddGripper(*worldbody_, *equality_, *actuator_);
}

void SceneBuilder::AddGoalMarker(const Eigen::Vector3d& pos, double radius) {
  worldbody_->Add("site").Set("name", "goal").Set("type", "sphere").Set("size", {radius})
      .Set("pos", pos).Set("material", "goal");
}

sim::XmlElement& SceneBuilder::AddBlock(const std::string& name, const Eigen::Vector3d& pos, double yaw,
                                        const Eigen::Vector3d& half, double mass,
                                        const std::string& material) {
  auto& body = worldbody_->Add("body");
  body.Set("name", name).Set("pos", pos).Set("quat", sim::YawQuat(yaw));
  body.Add("freejoint").Set("name", name + "_free");
  body.Add("geom").Set("name", name + "_geom").Set("type", "box").Set("size", half)
      .Set("mass", mass).Set("material", material);
  return body;
}

}  // namespace appl::tasks
