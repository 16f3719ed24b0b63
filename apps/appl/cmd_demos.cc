// appl demos — record successful expert demonstrations to an HDF5 file.
#include <cstdio>

#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/data/demos.h"
#include "appl/tasks/env.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/panda/episode.h"
#include "appl/tasks/panda/registry.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

// Long-horizon tasks: the planner from the task's demonstration layouts, recorded with
// native joint commands, reached TCP poses and states.
int RunLongHorizon(const tasks::panda::LongHorizonTask& task, const Args& args) {
  const int64_t n = args.GetInt("n");
  APPL_CHECK(n >= 1 && n <= 1000, "--n: expected an integer in [1, 1000], got ", n);
  const std::string out = args.Get("out");
  const auto layouts = task.DemoLayouts(static_cast<int>(n));
  std::vector<tasks::panda::PandaEpisodeRecord> episodes(n);
  ProgressBar bar("demos " + task.name(), n);
  ParallelFor(static_cast<int>(n), ThreadsFlag(args), [&](int i) {
    tasks::panda::PandaEnv env(task, layouts[i]);
    auto planner = task.MakePlanner();
    tasks::panda::PandaRunOptions opt;
    opt.record_states = true;
    episodes[i] = tasks::panda::RunPandaEpisode(env, *planner, opt);
    bar.Tick();
  });
  bar.Finish();
  for (const auto& e : episodes) {
    APPL_CHECK(e.success, "the planner failed on layout ", e.layout.id, " (seed ", e.layout.seed, ") after ",
               e.steps, " steps; an unsuccessful episode is never stored, so '", out, "' was not written");
    APPL_CHECK(e.warnings == 0, "layout ", e.layout.id, " raised ", e.warnings, " simulator warnings; '", out,
               "' was not written");
  }
  data::WritePandaDemos(out, task, episodes,
                        "appl demos --task " + task.name() + " --n " + std::to_string(n));
  int64_t total = 0;
  for (const auto& e : episodes) total += e.steps;
  std::printf("wrote %lld demonstrations (%lld steps, mean %.1f) of %s to %s\n", static_cast<long long>(n),
              static_cast<long long>(total), static_cast<double>(total) / n, task.name().c_str(), out.c_str());
  return 0;
}

int Run(const Args& args) {
  for (const auto* lh : tasks::panda::LongHorizonTasks())
    if (lh->name() == args.Get("task")) return RunLongHorizon(*lh, args);
  const tasks::Task& task = tasks::FindTask(args.Get("task"));
  const int64_t n = args.GetInt("n");
  const std::string split = args.Get("split");
  tasks::CheckSplitName(split);
  const auto layouts = task.Layouts(split);
  APPL_CHECK(n >= 1 && n <= static_cast<int64_t>(layouts.size()), "--n: expected an integer in [1, ",
             layouts.size(), "] (split '", split, "' has ", layouts.size(), " layouts), got ", n);
  const std::string out = args.Get("out");
  const int threads = ThreadsFlag(args);

  std::vector<tasks::EpisodeRecord> episodes(n);
  ProgressBar bar("demos " + task.name(), n);
  ParallelFor(static_cast<int>(n), threads, [&](int i) {
    tasks::Env env(task, layouts[i]);
    auto expert = task.MakeExpert();
    episodes[i] = tasks::RunEpisode(env, *expert);
    bar.Tick();
  });
  bar.Finish();
  for (const auto& e : episodes) {
    APPL_CHECK(e.success, "the expert failed on layout ", e.layout.Id(), " (seed ", e.layout.seed,
               ") after ", e.steps, " steps; an unsuccessful episode is never stored, so '", out,
               "' was not written");
    APPL_CHECK(e.warnings == 0, "layout ", e.layout.Id(), " raised ", e.warnings,
               " simulator warnings; '", out, "' was not written");
  }
  data::WriteDemos(out, task, episodes, "appl demos --task " + task.name() + " --n " +
                                            std::to_string(n) + " --split " + split);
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
