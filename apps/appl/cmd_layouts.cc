// appl layouts — the fixed, seeded layouts of a split.
#include <cstdio>

#include "appl/core/strings.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(args.Get("task"));
  const auto layouts = SelectLayouts(task, args);
  if (args.Has("json")) {
    nlohmann::json all = nlohmann::json::array();
    for (const auto& l : layouts) all.push_back(l.ToJson());
    std::printf("%s\n", all.dump(2).c_str());
    return 0;
  }
  const auto& f = task.info().factors;
  std::printf("%-14s %-4s %-5s %12s %12s  %s\n", "id", "cell", "group",
              (f[0].name + "/" + f[0].unit).c_str(), (f[1].name + "/" + f[1].unit).c_str(), "seed");
  for (const auto& l : layouts) {
    std::printf("%-14s %-4s %-5s %12s %12s  %llu\n", l.Id().c_str(),
                std::string(tasks::CellName(l.cell)).c_str(),
                std::string(tasks::GroupName(tasks::GroupOf(l.cell))).c_str(),
                FormatFixed(l.factors[0], 5).c_str(), FormatFixed(l.factors[1], 5).c_str(),
                static_cast<unsigned long long>(l.seed));
  }
  return 0;
}

}  // namespace

Command MakeLayoutsCommand() {
  Command c;
  c.name = "layouts";
  c.summary = "print the fixed, seeded layouts of a split";
  c.description =
      "Splits: demo (20 demonstration layouts, alternating LL/HH, nested D2 ⊂ D5 ⊂ D10 ⊂ D20), "
      "dev (50: 5 per IID cell, 10 per C cell, 5 per E cell), test (100, twice dev) and fresh "
      "(600: 200 per group, for checking the experts).  All are drawn with fixed seeds derived "
      "from the task, split, cell and index.";
  c.examples = {"appl layouts --task drawer-open --split dev",
                "appl layouts --task stick-push --split test --cell ELL --json"};
  c.flags = {{"task", "NAME", "task name (see appl tasks)", "", true},
             {"split", "SPLIT", "demo, dev, test or fresh", "dev", false},
             {"cell", "CELLS", "comma-separated cells to keep", "", false},
             {"limit", "N", "print only the first N layouts", "", false},
             {"json", "", "print JSON instead of a table", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
