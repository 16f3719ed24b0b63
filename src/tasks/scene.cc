#include "appl/tasks/scene.h"

#include "appl/sim/look.h"
#include "appl/tasks/gripper.h"

namespace appl::tasks {

SceneBuilder::SceneBuilder(const std::string& model_name) : root_("mujoco") {
  root_.Set("model", model_name);
  root_.Add("compiler").Set("angle", "radian").Set("inertiafromgeom", "auto");
  // Meta-World's timing and solver: 2.5 ms physics step, 5 substeps per 80 Hz control step.
  root_.Add("option").Set("timestep", GripperSpec::kPhysicsDt).Set("solver", "Newton")
      .Set("iterations", 50).Set("tolerance", 1e-10).Set("cone", "elliptic")
      .Set("impratio", 1.0);
  root_.Add("size").Set("njmax", 1500).Set("nconmax", 400);
  asset_ = &sim::AddStandardLook(root_, Eigen::Vector2d(8, 8));

  worldbody_ = &root_.Add("worldbody");
  worldbody_->Add("light").Set("name", "key").Set("directional", "true")
      .Set("pos", {0.4, -0.2, 1.5}).Set("dir", {-0.25, 0.45, -1}).Set("diffuse", {0.55, 0.55, 0.55})
      .Set("castshadow", "true");
  worldbody_->Add("geom").Set("name", "floor").Set("type", "plane").Set("size", {3, 3, 0.1})
      .Set("pos", {0, 0.6, -0.75}).Set("rgba", {0.35, 0.36, 0.38, 1}).Set("contype", 0)
      .Set("conaffinity", 0);
  // Table top at z = 0.  Its collision geometry is a plane: MuJoCo 2.2.2 has dedicated
  // plane-cylinder and plane-box contacts (several points), whereas cylinder-box goes
  // through the general convex solver with a single contact point, under which a resting
  // puck slowly sinks.  The visible top spans x in [-0.7, 0.7], y in [0.15, 1.05].
  worldbody_->Add("geom").Set("name", "table").Set("type", "plane").Set("size", {0.7, 0.45, 0.02})
      .Set("pos", {0, 0.6, 0}).Set("material", "table");
  worldbody_->Add("geom").Set("name", "table_slab").Set("type", "box")
      .Set("size", {0.7, 0.45, 0.02}).Set("pos", {0, 0.6, -0.0201}).Set("material", "table")
      .Set("contype", 0).Set("conaffinity", 0);
  worldbody_->Add("geom").Set("name", "table_base").Set("type", "box")
      .Set("size", {0.6, 0.35, 0.365}).Set("pos", {0, 0.6, -0.405}).Set("material", "dark")
      .Set("contype", 0).Set("conaffinity", 0);

  auto camera = [&](const char* name, Eigen::Vector3d eye, Eigen::Vector3d target, double fovy) {
    worldbody_->Add("camera").Set("name", name).Set("pos", eye)
        .Set("xyaxes", sim::LookAtXyAxes(eye, target)).Set("fovy", fovy);
  };
  // The robot's side is -y: "front" looks over the gripper's shoulder at the work area.
  camera("front", {0.0, 0.12, 0.62}, {0.0, 0.74, 0.06}, 48);
  camera("top", {0.0, 0.7, 1.1}, {0.0, 0.7, 0.0}, 50);
  camera("side", {0.8, 0.7, 0.32}, {0.0, 0.72, 0.1}, 45);
  camera("corner", {0.55, 0.22, 0.55}, {-0.02, 0.74, 0.06}, 48);

  equality_ = &root_.Add("equality");
  actuator_ = &root_.Add("actuator");
  contact_ = &root_.Add("contact");
  AddGripper(*worldbody_, *equality_, *actuator_);
}

void SceneBuilder::AddGoalMarker(const Eigen::Vector3d& pos, double radius) {
  worldbody_->Add("site").Set("name", "goal").Set("type", "sphere").Set("size", {radius})
      .Set("pos", pos).Set("material", "goal");
}

}  // namespace appl::tasks
