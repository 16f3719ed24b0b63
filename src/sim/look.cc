#include "appl/sim/look.h"

namespace appl::sim {

XmlElement& AddStandardLook(XmlElement& root, const Eigen::Vector2d& table_repeat) {
  auto& visual = root.Add("visual");
  visual.Add("global").Set("offwidth", 1280).Set("offheight", 960);
  visual.Add("quality").Set("shadowsize", 4096);
  visual.Add("headlight").Set("ambient", {0.3, 0.3, 0.3}).Set("diffuse", {0.25, 0.25, 0.25})
      .Set("specular", {0.1, 0.1, 0.1});

  auto& asset = root.Add("asset");
  asset.Add("texture").Set("name", "sky").Set("type", "skybox").Set("builtin", "gradient")
      .Set("rgb1", {0.85, 0.88, 0.92}).Set("rgb2", {0.55, 0.6, 0.68}).Set("width", 256)
      .Set("height", 256);
  asset.Add("texture").Set("name", "grid").Set("type", "2d").Set("builtin", "checker")
      .Set("rgb1", {0.78, 0.74, 0.68}).Set("rgb2", {0.72, 0.68, 0.62}).Set("width", 512)
      .Set("height", 512);
  asset.Add("material").Set("name", "table").Set("texture", "grid")
      .Set("texrepeat", {table_repeat.x(), table_repeat.y()});
  auto mat = [&](const char* name, std::initializer_list<double> rgba) {
    asset.Add("material").Set("name", name).Set("rgba", rgba).Set("specular", 0.3)
        .Set("shininess", 0.3);
  };
  mat("gripper", {0.75, 0.75, 0.78, 1});
  mat("gripper_dark", {0.25, 0.25, 0.28, 1});
  mat("pad", {0.15, 0.15, 0.15, 1});
  mat("red", {0.85, 0.2, 0.15, 1});
  mat("blue", {0.2, 0.35, 0.85, 1});
  mat("green", {0.2, 0.7, 0.3, 1});
  mat("pad_green", {0.25, 0.75, 0.35, 1});
  mat("yellow", {0.95, 0.8, 0.2, 1});
  mat("wood", {0.6, 0.42, 0.25, 1});
  mat("wood_light", {0.78, 0.62, 0.42, 1});
  mat("metal", {0.55, 0.57, 0.6, 1});
  mat("dark", {0.2, 0.2, 0.22, 1});
  mat("white", {0.92, 0.92, 0.9, 1});
  mat("goal", {0.1, 0.9, 0.2, 0.45});
  return asset;
}

std::string LookAtXyAxes(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d f = (target - eye).normalized();
  Eigen::Vector3d r = f.cross(Eigen::Vector3d::UnitZ());
  if (r.norm() < 1e-9) r = Eigen::Vector3d::UnitX();  // looking straight down
  r.normalize();
  const Eigen::Vector3d u = r.cross(f);
  Eigen::VectorXd v(6);
  v << r, u;
  return FormatVec(v);
}

}  // namespace appl::sim
