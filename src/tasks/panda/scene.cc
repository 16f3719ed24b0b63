#include "appl/tasks/panda/scene.h"

#include "appl/tasks/panda/arm.h"
#include "appl/tasks/scene.h"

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
  auto& visual = root_.Add("visual");
  visual.Add("global").Set("offwidth", 1280).Set("offheight", 960);
  visual.Add("quality").Set("shadowsize", 4096);
  visual.Add("headlight").Set("ambient", {0.3, 0.3, 0.3}).Set("diffuse", {0.3, 0.3, 0.3})
      .Set("specular", {0.1, 0.1, 0.1});

  asset_ = &root_.Add("asset");
  asset_->Add("texture").Set("name", "sky").Set("type", "skybox").Set("builtin", "gradient")
      .Set("rgb1", {0.85, 0.88, 0.92}).Set("rgb2", {0.55, 0.6, 0.68}).Set("width", 256)
      .Set("height", 256);
  asset_->Add("texture").Set("name", "grid").Set("type", "2d").Set("builtin", "checker")
      .Set("rgb1", {0.78, 0.74, 0.68}).Set("rgb2", {0.72, 0.68, 0.62}).Set("width", 512)
      .Set("height", 512);
  asset_->Add("material").Set("name", "table").Set("texture", "grid").Set("texrepeat", {10, 8});
  auto mat = [&](const char* name, std::initializer_list<double> rgba) {
    asset_->Add("material").Set("name", name).Set("rgba", rgba).Set("specular", 0.3)
        .Set("shininess", 0.3);
  };
  mat("red", {0.85, 0.2, 0.15, 1});
  mat("blue", {0.2, 0.35, 0.85, 1});
  mat("green", {0.2, 0.7, 0.3, 1});
  mat("yellow", {0.95, 0.8, 0.2, 1});
  mat("wood", {0.6, 0.42, 0.25, 1});
  mat("wood_light", {0.78, 0.62, 0.42, 1});
  mat("metal", {0.55, 0.57, 0.6, 1});
  mat("dark", {0.2, 0.2, 0.22, 1});
  mat("white", {0.92, 0.92, 0.9, 1});
  mat("pad_green", {0.25, 0.75, 0.35, 1});
  mat("goal", {0.1, 0.9, 0.2, 0.45});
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
        .Set("xyaxes", LookAtXyAxes(eye, target)).Set("fovy", fovy);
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
