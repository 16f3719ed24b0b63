// appl expert — success of a task's scripted expert per split and per cell.
#include <cstdio>

#include "appl/core/log.h"
#include "appl/core/strings.h"
#include "appl/tasks/evaluate.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(args.Get("task"));
  const std::vector<tasks::Layout> layouts = SelectLayouts(task, args);
  const int threads = ThreadsFlag(args);
  ProgressBar bar("expert " + task.name() + " " + args.Get("split"),
                  static_cast<int64_t>(layouts.size()));
  const auto outcomes = tasks::RunLayouts(
      task, layouts, [&] { return task.MakeExpert(); }, threads, &bar);
  bar.Finish();

  PrintOutcomes(task, outcomes);
  return 0;
}

}  // namespace

Command MakeExpertCommand() {
  Command c;
  c.name = "expert";
  c.summary = "run a task's scripted expert and report success per split and cell";
  c.description =
      "Runs the scripted expert (which reads privileged simulator state) from every layout of "
      "the split and prints one line per group (iid, c, e) with its success rate — the "
      "unweighted mean over the group's cells — followed by the per-cell rates, the mean "
      "first-success step, and every failed layout with its final metrics.";
  c.examples = {"appl expert --task drawer-open --split test",
                "appl expert --task assembly --split fresh --cell ELL,EHH --threads 2"};
  c.flags = {{"task", "NAME", "task name (see appl tasks)", "", true},
             {"split", "SPLIT", "demo, dev, test or fresh", "test", false},
             {"cell", "CELLS", "comma-separated cells to keep, e.g. LH,HL", "", false},
             {"limit", "N", "run only the first N layouts", "", false},
             {"layout", "JSON", "run one custom layout instead, e.g. '{\"cell\":\"LH\",\"factors\":[-0.02,0.02]}'", "", false},
             {"threads", "N", "worker threads (auto: one per hardware thread)", DefaultThreads(), false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
