// A tiny trained policy for tests of anything that drives policies (controllers, the
// executor): two demonstrations of a task by its scripted controller, TinyRecipe.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "appl/data/demos.h"
#include "appl/policy/dataset.h"
#include "appl/policy/trainer.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/task.h"
#include "appl/testing/tiny_recipe.h"

namespace appl::testing {

/// Records the task's first two demonstrations under <temp>/<tag>/demos.h5, trains a
/// TinyRecipe policy on them and returns the package directory.  `tag` must be unique per
/// test (tests run in parallel processes).
inline std::filesystem::path TrainTinyPolicy(const tasks::Task& task, const std::string& tag) {
  std::vector<tasks::EpisodeRecord> eps;
  for (const auto& layout : task.DemoLayoutJson(2)) {
    auto env = task.MakeEnv(layout);
    auto scripted = task.MakeScripted();
    eps.push_back(tasks::RunEpisode(*env, *scripted, tasks::DemoRecording()));
  }
  const std::filesystem::path root = std::filesystem::temp_directory_path() / ("appl_tiny_policy_" + tag);
  std::filesystem::remove_all(root);
  data::WriteDemos(root / "demos.h5", task, eps, "tiny_policy");
  policy::TrainOptions o;
  o.out_dir = root / "policy";
  o.threads = 1;
  o.progress = false;
  policy::Train(policy::LoadTrainingSet(root / "demos.h5", 2), TinyRecipe(), o);
  return o.out_dir;
}

}  // namespace appl::testing
