#include "appl/tasks/panda/scene.h"

#include "appl/tasks/panda/arm.h"
#include "appl/sim/look.h"

namespace appl::tasks::panda {

PandaSceneBuilder::PandaSceneBuilder(const std::string& model_name) : root_("mujoco") {
  using S = PandaSpec;
  root_.Set("model", model_name);
  root_.Add("compiler").Set("angle", "radian").Set("inertiafromgeom", "auto");
  // 2 ms physics, 25 steps per 20 Hz control step.  The implicit integrator takes the
  // PD's velocity term (kv = 100 on light wrist and finger dofs) implicitly; an explicit
  // step would need dt < 2·inertia/kv.  Elliptic cones with impratio 10 and a tight
  // Newton tolerance keep grasped objects from creeping; two noslip iterations remove the
  // remaining slow slide of a held block under gravity.
  root_.Add("option").Set("timestep", S::kPhysicsDt).Set("integrator", "implicit")
      .Set("solver", "Newton").Set("iterations", 50).Set("tolerance", 1e-10)
      .Set("cone", "elliptic").Set("impratio", 10.0).Set("noslip_iterations", 2);
  root_.Add("size").Set("njmax", 2000).Set("nconmax", 500);
  asset_ = &sim::AddStandardLook(root_, Eigen::Vector2d(10, 8));
  AddPandaMaterials(*asset_);

  worldbody_ = &root_.Add("worldbody");
  worldbody_->Add("light").Set("name", "key").Set("directional", "true")
      .Set("pos", {0.3, -0.3, 1.6}).Set("dir", {-0.2, 0.3, -1}).Set("diffuse", {0.55, 0.55, 0.55})
      .Set("castshadow", "true");
  worldbody_->Add("geom").Set("name", "floor").Set("type", "plane").Set("size", {3, 3, 0.1})
      .Set("pos", {0, 0, -0.75}).Set("rgba", {0.35, 0.36, 0.38, 1}).Set("contype", 0)
      .Set("conaffinity", 0);
  // Table top at z = 0, a collision plane (multi-point contacts with boxes; see
  // docs/panda.md).  The visible top spans x in [-0.85, 0.55], y in [-0.6, 0.6]; the
  // robot stands on it at x = -0.615.
  worldbody_->Add("geom").Set("name", "table").Set("type", "plane").Set("size", {0.7, 0.6, 0.02})
      .Set("pos", {-0.15, 0, 0}).Set("material", "table");
  worldbody_->Add("geom").Set("name", "table_slab").Set("type", "box")
      .Set("size", {0.7, 0.6, 0.02}).Set("pos", {-0.15, 0, -0.0201}).Set("material", "table")
      .Set("contype", 0).Set("conaffinity", 0);
  worldbody_->Add("geom").Set("name", "table_base").Set("type", "box")
      .Set("size", {0.6, 0.5, 0.365}).Set("pos", {-0.15, 0, -0.405}).Set("material", "dark")
      .Set("contype", 0).Set("conaffinity", 0);

  auto camera = [&](const char* name, Eigen::Vector3d eye, Eigen::Vector3d target, double fovy) {
    worldbody_->Add("camera").Set("name", name).Set("pos", eye)
        .Set("xyaxes", sim::LookAtXyAxes(eye, target)).Set("fovy", fovy);
  };
  // "front" faces the robot across the work area (from +x, high enough to see over a
  // cabinet); "top" looks straight down on robot and work area.
  camera("front", {0.8, 0.0, 0.95}, {-0.15, 0.0, 0.0}, 45);
  camera("top", {-0.15, 0.0, 1.6}, {-0.15, 0.0, 0.0}, 45);
  camera("side", {-0.05, -1.0, 0.45}, {-0.05, 0.0, 0.08}, 45);
  camera("corner", {0.55, -0.7, 0.6}, {-0.1, 0.0, 0.05}, 48);

  AddPanda(*worldbody_, root_.Child("actuator"));
  actuator_ = &root_.Child("actuator");
  equality_ = &root_.Add("equality");
  contact_ = &root_.Add("contact");
}

sim::XmlElement& PandaSceneBuilder::AddBlock(const std::string& name, const Eigen::Vector3d& pos,
                                             double yaw, const Eigen::Vector3d& half,
                                             double mass, const std::string& material) {
  auto& body = worldbody_->Add("body");
  body.Set("name", name).Set("pos", pos).Set("quat", sim::YawQuat(yaw));
  body.Add("freejoint").Set("name", name + "_free");
  body.Add("geom").Set("name", name + "_geom").Set("type", "box").Set("size", half)
      .Set("mass", mass).Set("material", material);
  return body;
}

}  // namespace appl::tasks::panda
