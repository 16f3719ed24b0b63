// appl demos — record successful expert demonstrations to an HDF5 file.
#include <cstdio>

#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/data/demos.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

// The layouts to record: the first N of the split (single-skill), or the task's first N
// seeded demonstration layouts (long-horizon, whose only split is "demo").
std::vector<nlohmann::json> LayoutsToRecord(const tasks::Task& task, int64_t n, const std::string& split) {
  if (task.suite() == tasks::Suite::kLongHorizon) {
    APPL_CHECK(split == "demo", "--split: long-horizon task '", task.name(),
               "' has only the demonstration layouts (split 'demo'), got '", split, "'");
    APPL_CHECK(n >= 1 && n <= 1000, "--n: expected an integer in [1, 1000], got ", n);
    return task.DemoLayoutJson(static_cast<int>(n));
  }
  tasks::CheckSplitName(split);
  const auto layouts = static_cast<const tasks::SingleSkillTask&>(task).Layouts(split);
  APPL_CHECK(n >= 1 && n <= static_cast<int64_t>(layouts.size()), "--n: expected an integer in [1, ",
             layouts.size(), "] (split '", split, "' has ", layouts.size(), " layouts), got ", n);
  std::vector<nlohmann::json> out;
  for (int64_t i = 0; i < n; ++i) out.push_back(layouts[i].ToJson());
  return out;
}

int Run(const Args& args) {
  const tasks::Task& task = tasks::FindTask(args.Get("task"));
  const int64_t n = args.GetInt("n");
  const std::string split = args.Get("split");
  const std::vector<nlohmann::json> layouts = LayoutsToRecord(task, n, split);
  const std::string out = args.Get("out");

  std::vector<tasks::EpisodeRecord> episodes(n);
  ProgressBar bar("demos " + task.name(), n);
  ParallelFor(static_cast<int>(n), ThreadsFlag(args), [&](int i) {
    const auto env = task.MakeEnv(layouts[i]);
    auto scripted = task.MakeScripted();
    episodes[i] = tasks::RunEpisode(*env, *scripted, tasks::DemoRecording());
    bar.Tick();
  });
  bar.Finish();
  const char* who = task.suite() == tasks::Suite::kLongHorizon ? "planner" : "expert";
  for (const auto& e : episodes) {
    APPL_CHECK(e.success, "the ", who, " failed on layout ", e.layout_id, " (seed ",
               e.layout.value("seed", uint64_t{0}), ") after ", e.steps,
               " steps; an unsuccessful episode is never stored, so '", out, "' was not written");
    APPL_CHECK(e.warnings == 0, "layout ", e.layout_id, " raised ", e.warnings,
               " simulator warnings; '", out, "' was not written");
  }
  std::string created_by = "appl demos --task " + task.name() + " --n " + std::to_string(n);
  if (task.suite() == tasks::Suite::kSingleSkill) created_by += " --split " + split;
  data::WriteDemos(out, task, episodes, created_by);
  int64_t total = 0;
  for (const auto& e : episodes) total += e.steps;
  std::printf("wrote %lld demonstrations (%lld steps, mean %.1f) of %s to %s\n",
              static_cast<long long>(n), static_cast<long long>(total),
              static_cast<double>(total) / n, task.name().c_str(), out.c_str());
  return 0;
}

}  // namespace

Command MakeDemosCommand() {
  Command c;
  c.name = "demos";
  c.summary = "record successful expert demonstrations to an HDF5 file (robomimic layout)";
  c.description =
      "Runs the task's scripted expert from the first N layouts of the split (by default the "
      "demonstration split, which alternates LL and HH so that the first 2, 5, 10 and 20 "
      "episodes form the nested sets D2 ⊂ D5 ⊂ D10 ⊂ D20) and stores every episode: "
      "observation fields by schema name, native actions, exact simulator states, metrics, "
      "layout factors, cell, seed and success step.  If any episode fails the command stops "
      "with an error and writes nothing.  For a long-horizon task the scripted planner runs from "
      "the task's seeded demonstration layouts and the file also holds the native joint commands "
      "and the reached TCP poses.  The format is described in docs/formats.md.";
  c.examples = {"appl demos --task drawer-open --n 20 --out runs/demos/drawer-open.h5",
                "appl demos --task drawer-exchange --n 12 --out runs/demos/drawer-exchange.h5"};
  c.flags = {{"task", "NAME", "task name (see appl tasks)", "", true},
             {"n", "N", "number of demonstrations", "20", false},
             {"out", "FILE", "output HDF5 file (written atomically)", "", true},
             {"split", "SPLIT", "split whose first N layouts are used", "demo", false},
             {"threads", "N", "worker threads (auto: one per hardware thread)", DefaultThreads(), false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
