// appl cases — the evaluation cases of a long-horizon task.
#include <algorithm>
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const auto& task = tasks::panda::FindLongHorizonTask(args.Get("task"));
  if (args.Has("write")) {
    const auto all = tasks::panda::GenerateCases(task);
    tasks::panda::WriteCaseFile(args.Get("write"), all);
    std::printf("wrote %zu cases of %s to %s\n", all.size(), task.name().c_str(), args.Get("write").c_str());
    return 0;
  }
  std::vector<tasks::panda::CaseSpec> cases;
  if (args.Has("suite")) {
    cases = tasks::panda::CasesOf(task, args.Get("suite"));
  } else {
    cases = tasks::panda::GenerateCases(task);
  }
  if (args.Has("json")) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& c : cases) j.push_back(c.ToJson());
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  int width = 0;
  for (const auto& c : cases) width = std::max(width, static_cast<int>(c.id.size()));
  for (const auto& c : cases) {
    std::vector<std::string> offsets;
    for (double o : c.layout.offsets) offsets.push_back(FormatFixed(1000 * o, 1));
    std::printf("%-*s  goal %-32s offsets (mm) [%s]\n    %s\n", width, c.id.c_str(), Join(c.goal, " & ").c_str(),
                Join(offsets, ", ").c_str(), c.description.c_str());
  }
  return 0;
}

}  // namespace

Command MakeCasesCommand() {
  Command c;
  c.name = "cases";
  c.summary = "print the evaluation cases of a long-horizon task (motion, task, composition)";
  c.description =
      "Each case is an initial state (a layout of object offsets, possibly a prefix of the "
      "demonstrated task run by the planner, placed objects and articulations) and a goal "
      "(predicates that must all hold).  The suites are generated deterministically and frozen "
      "in cases/<task>.json; --write regenerates that file.";
  c.examples = {"appl cases --task drawer-exchange --suite motion",
                "appl cases --task drawer-exchange --write cases/drawer-exchange.json"};
  c.flags = {{"task", "NAME", "long-horizon task", "", true},
             {"suite", "SUITE", "motion, task or composition (default: all)", "", false},
             {"json", "", "print JSON", "", false},
             {"write", "FILE", "write all cases of the task to FILE (atomically)", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
