// appl planner — run a long-horizon task's scripted planner on its evaluation cases.
#include <algorithm>
#include <cstdio>

#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const auto& task = tasks::panda::FindLongHorizonTask(args.Get("task"));
  const std::string suite = args.Get("suite");
  if (suite != "all") tasks::panda::CheckSuiteName(suite);
  std::vector<tasks::panda::CaseSpec> cases;
  if (args.Has("cases")) {
    // A user's case file: every case is validated against its task when read.
    for (auto& c : tasks::panda::ReadCaseFile(args.Get("cases")))
      if (c.task == task.name() && (suite == "all" || c.suite == suite)) cases.push_back(std::move(c));
    APPL_CHECK(!cases.empty(), "--cases ", args.Get("cases"), ": holds no ", suite == "all" ? "" : suite + " ",
               "case of ", task.name());
  } else {
    cases = suite == "all" ? tasks::panda::GenerateCases(task) : tasks::panda::CasesOf(task, suite);
  }
  if (args.Has("limit")) {
    const int64_t n = args.GetInt("limit");
    APPL_CHECK(n >= 1, "--limit: expected a positive integer, got ", n);
    if (static_cast<size_t>(n) < cases.size()) cases.resize(n);
  }
  std::vector<tasks::panda::CaseOutcome> outcomes(cases.size());
  ProgressBar bar("planner " + task.name() + " " + suite, static_cast<int64_t>(cases.size()));
  ParallelFor(static_cast<int>(cases.size()), ThreadsFlag(args), [&](int i) {
    outcomes[i] = tasks::panda::RunPlannerOnCase(task, cases[i]);
    bar.Tick();
  });
  bar.Finish();
  int ok = 0, warnings = 0, width = 0;
  for (const auto& o : outcomes) width = std::max(width, static_cast<int>(o.id.size()));
  for (size_t i = 0; i < cases.size(); ++i) {
    const auto& o = outcomes[i];
    ok += o.success;
    warnings += o.warnings;
    std::printf("%-*s  %-8s %5d steps%s\n", width, o.id.c_str(), o.success ? "success" : "FAILED", o.steps,
                o.warnings ? ("  warnings " + std::to_string(o.warnings)).c_str() : "");
  }
  std::printf("%s %s: %d/%zu cases solved, simulator warnings %d\n", task.name().c_str(), suite.c_str(), ok,
              cases.size(), warnings);
  // A failed case (or a warning) is a non-zero exit, so scripts notice.
  return ok == static_cast<int>(cases.size()) && warnings == 0 ? 0 : 3;
}

}  // namespace

Command MakePlannerCommand() {
  Command c;
  c.name = "planner";
  c.summary = "run a long-horizon task's scripted planner on a case suite";
  c.description =
      "Prepares every case of the suite (see appl cases; or of a case file in the same format, "
      "--cases) and runs the task's planner for the "
      "case's goal until the goal first holds or the 5,000-step cap.  One line per case, then "
      "the count; exits with status 3 when a case fails or raises simulator warnings.";
  c.examples = {"appl planner --task drawer-exchange --suite motion",
                "appl planner --task drawer-exchange --cases my_cases.json"};
  c.flags = {{"task", "NAME", "long-horizon task", "", true},
             {"suite", "SUITE", "motion, task, composition or all", "all", false},
             {"cases", "FILE", "run the cases of this case file (docs/formats.md) instead of the frozen ones", "", false},
             {"limit", "N", "run only the first N cases", "", false},
             {"threads", "N", "worker threads (auto: one per hardware thread)", DefaultThreads(), false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
