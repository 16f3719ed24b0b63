// The long-horizon suite's scene builder: the shared SceneBuilder with PandaScene()'s
// options (see appl/tasks/scene.h and docs/panda.md).
#pragma once

#include <string>

#include "appl/tasks/scene.h"

namespace appl::tasks::panda {

class PandaSceneBuilder : public SceneBuilder {
 public:
  /// The common document with the robot at PandaSpec::BasePos(); `model_name` becomes
  /// <mujoco model=...>.
  explicit PandaSceneBuilder(const std::string& model_name) : SceneBuilder(model_name, PandaScene()) {}
};

}  // namespace appl::tasks::panda
