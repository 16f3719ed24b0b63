// appl rollout — evaluate a policy on a task's layouts, batched.
#include <cstdio>

#include "appl/core/log.h"
#include "appl/policy/rollout.h"
#include "appl/policy/trainer.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const policy::Policy pol = policy::Policy::Load(args.Get("policy"));
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(args.Has("task") ? args.Get("task") : pol.manifest().task);
  policy::CheckCompatible(pol, task);
  const auto layouts = SelectLayouts(task, args);
  policy::ConfigureTorch(args.Get("threads") == "auto" ? 0 : ThreadsFlag(args));
  policy::RolloutOptions opt;
  opt.seed = static_cast<uint64_t>(args.GetInt("seed"));
  if (args.Has("trace")) opt.trace_dir = args.Get("trace");
  ProgressBar bar("rollout " + task.name() + " " + args.Get("split"), static_cast<int64_t>(layouts.size()));
  const auto outcomes = policy::RolloutLayouts(pol, task, layouts, opt, &bar);
  bar.Finish();
  PrintOutcomes(task, outcomes);
  return 0;
}

}  // namespace

Command MakeRolloutCommand() {
  Command c;
  c.name = "rollout";
  c.summary = "run a trained policy from every layout of a split; success per group and cell";
  c.description =
      "Drives one environment per layout with the policy, all at once: every control step the "
      "environments that need a new action chunk share one network call, and finished "
      "episodes (first success or 500 steps) drop out.  Prints the same report as appl expert.  --trace DIR "
      "writes one CSV per episode: every step's observation, action and metrics (docs/formats.md).";
  c.examples = {"appl rollout --policy runs/policies/drawer-q5 --split dev",
                "appl rollout --policy runs/policies/drawer-q5 --split demo --limit 2 --trace runs/traces/drawer-q5"};
  c.flags = {{"policy", "DIR", "policy package directory", "", true},
             {"task", "NAME", "task to run (default: the policy's task)", "", false},
             {"split", "SPLIT", "demo, dev, test or fresh", "dev", false},
             {"cell", "CELLS", "comma-separated cells to keep", "", false},
             {"limit", "N", "run only the first N layouts", "", false},
             {"layout", "JSON", "run one custom layout instead", "", false},
             {"seed", "S", "seed of the sampling noise", "0", false},
             {"trace", "DIR", "write trace-<layout>.csv per episode: observation, action, metrics per step", "", false},
             {"threads", "N", "intra-op threads (auto: one per hardware thread)", DefaultThreads(), false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
