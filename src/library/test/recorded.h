// Long-horizon demonstrations recorded by a task's planner for the library tests: the
// first n (12) demo layouts, written like `appl demos`, once per test process and task (ctest
// runs each case as its own process, so the file name carries the pid; the files are
// removed when the process exits).
#pragma once

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "appl/core/parallel.h"
#include "appl/data/demos.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"

namespace appl::library::testing {

inline const std::filesystem::path& RecordedDemos(const std::string& task_name, int n = 12) {
  struct Files {
    std::map<std::string, std::filesystem::path> paths;
    ~Files() {
      for (const auto& [task, p] : paths) {
        std::error_code ec;
        std::filesystem::remove(p, ec);
      }
    }
  };
  static Files files;
  const std::string key = task_name + "_" + std::to_string(n);
  if (auto it = files.paths.find(key); it != files.paths.end()) return it->second;
  const tasks::Task& task = tasks::FindTask(task_name);
  const auto layouts = task.DemoLayoutJson(n);
  std::vector<tasks::EpisodeRecord> eps(layouts.size());
  ParallelFor(static_cast<int>(layouts.size()), std::max(1u, std::thread::hardware_concurrency()), [&](int i) {
    auto env = task.MakeEnv(layouts[i]);
    auto planner = task.MakeScripted();
    eps[i] = tasks::RunEpisode(*env, *planner, tasks::DemoRecording());
  });
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  ("appl_library_" + key + "_" + std::to_string(::getpid()) + ".h5");
  data::WriteDemos(p, task, eps, "library_test");
  return files.paths[key] = p;
}

}  // namespace appl::library::testing
