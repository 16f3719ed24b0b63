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
  const tasks::Task& task = tasks::FindTask(args.Get("task"));
  const std::vector<tasks::Layout> layouts = SelectLayouts(task, args);
  const int threads = ThreadsFlag(args);
  ProgressBar bar("expert " + task.name() + " " + args.Get("split"),
                  static_cast<int64_t>(layouts.size()));
  const auto outcomes = tasks::RunLayouts(
      task, layouts, [&] { return task.MakeExpert(); }, threads, &bar);
  bar.Finish();

  // One line per group, then the cells, then the failures.
  for (const auto& g : tasks::Summarize(outcomes)) {
    std::string cells;
    for (const auto& c : g.cells) {
      cells += "  " + std::string(tasks::CellName(c.cell)) + " " + FormatFixed(100 * c.rate(), 1) +
               "% (" + std::to_string(c.successes) + "/" + std::to_string(c.n) + ")";
    }
    std::printf("%-4s %6s%%  (%d/%d)   cells:%s\n", std::string(tasks::GroupName(g.group)).c_str(),
                FormatFixed(100 * g.rate(), 1).c_str(), g.successes(), g.n(), cells.c_str());
  }
  double steps = 0;
  int ok = 0, warnings = 0;
  for (const auto& o : outcomes) {
    if (o.success) {
      steps += o.success_step;
      ++ok;
    }
    warnings += o.warnings;
  }
  std::printf("mean first-success step %.1f; simulator warnings %d\n", ok ? steps / ok : 0.0,
              warnings);
  int failures = 0;
  const auto& metric_specs = task.info().metrics;
  for (const auto& o : outcomes) {
    if (o.success) continue;
    if (failures++ == 0) std::printf("failed states:\n");
    std::string metrics;
    for (size_t i = 0; i + 1 < metric_specs.size(); ++i) {
      metrics += " " + metric_specs[i].name + "=" + FormatFixed(o.final_metrics[i], 4);
    }
    std::printf("  %s  factors (%s, %s)  seed %llu  after %d steps:%s\n", o.layout.Id().c_str(),
                FormatFixed(o.layout.factors[0], 4).c_str(),
                FormatFixed(o.layout.factors[1], 4).c_str(),
                static_cast<unsigned long long>(o.layout.seed), o.steps, metrics.c_str());
  }
  if (failures == 0) std::printf("failed states: none\n");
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
