// Test fixtures shared by the agent and eval tests: expert demonstrations recorded once
// per test process, the tiny training recipe (tiny_recipe.h), and a fake
// development evaluator with results chosen per model.
// Header-only; tests link appl_data and appl_policy anyway.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "appl/agent/evaluator.h"
#include "appl/core/error.h"
#include "appl/data/demos.h"
#include "appl/policy/recipe.h"
#include "appl/testing/tiny_recipe.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"

namespace appl::testing {

/// The first `count` layouts of the task's demo split (alternating LL and HH) recorded by
/// its expert into a temporary HDF5 file, once per process and (task, count); ctest runs
/// the cases of a binary as parallel processes, so each file name carries the pid.  The
/// files are removed when the process exits.
inline const std::filesystem::path& ExpertDemos(const std::string& task_name, int count) {
  struct Files {
    std::map<std::pair<std::string, int>, std::filesystem::path> paths;
    ~Files() {
      for (const auto& [key, p] : paths) {
        std::error_code ec;
        std::filesystem::remove(p, ec);
      }
    }
  };
  static Files files;
  const auto key = std::make_pair(task_name, count);
  if (auto it = files.paths.find(key); it != files.paths.end()) return it->second;
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(task_name);
  std::vector<tasks::EpisodeRecord> eps;
  for (int i = 0; i < count; ++i) {
    tasks::SingleSkillEnv env(task, task.Layouts("demo")[i]);
    auto expert = task.MakeExpert();
    eps.push_back(tasks::RunEpisode(env, *expert, tasks::DemoRecording()));
  }
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  ("appl_test_demos_" + task_name + "_" + std::to_string(count) + "_" +
                                   std::to_string(::getpid()) + ".h5");
  data::WriteDemos(p, task, eps, "appl test fixture");
  return files.paths[key] = p;
}

/// Development results chosen per model id; records every request it receives and throws
/// for an id it has no result for (as a failing evaluation would).
class FakeEvaluator : public agent::Evaluator {
 public:
  std::map<std::string, agent::DevResult> results;
  std::vector<agent::ModelRequest> requests;

  /// IID 5/5 and 4/5, C cells c_successes/10 each, E cells e_successes/5 each.
  static agent::DevResult Make(int c_successes, int e_successes, double latency, int64_t params) {
    agent::DevResult r;
    r.cells = {{"LL", {5, 5}}, {"HH", {4, 5}}, {"LH", {c_successes, 10}}, {"HL", {c_successes, 10}}};
    for (const char* e : {"ELL", "ELH", "EHL", "EHH"}) r.cells[e] = {e_successes, 5};
    r.latency_ms = latency;
    r.parameters = params;
    return r;
  }

  agent::DevResult EvaluateDev(const agent::ModelRequest& m) override {
    requests.push_back(m);
    auto it = results.find(m.id);
    if (it == results.end()) throw Error("fake evaluator: no result for " + m.id);
    return it->second;
  }
};

}  // namespace appl::testing
