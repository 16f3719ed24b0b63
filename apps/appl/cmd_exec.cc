// appl exec — run a script of policy calls on one evaluation case through the executor.
#include <algorithm>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/exec/executor.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {
using json = nlohmann::json;

std::string Describe(const exec::CallOutcome& o) {
  if (!o.ok) return "refused  " + o.error.ToString();
  std::string s = std::string(exec::StopReasonName(o.reason));
  if (o.reason == exec::StopReason::kStopGroup) s += " (group " + std::to_string(o.group) + ")";
  if (o.reason == exec::StopReason::kPolicyError) s += ": " + o.detail;
  return s + ", " + std::to_string(o.steps) + " steps" + (o.continued ? ", continued" : "");
}

int Run(const Args& args) {
  const auto& task = tasks::panda::FindLongHorizonTask(args.Get("task"));
  const tasks::panda::CaseSpec c = FindCase(task, args.Get("case"), args.Has("cases") ? args.Get("cases") : "");
  const std::string calls_path = args.Get("calls");
  json calls;
  try {
    calls = json::parse(ReadFile(calls_path));
  } catch (const json::exception& e) {
    throw Error("--calls " + calls_path + ": not JSON (" + e.what() + ")");
  }
  APPL_CHECK(calls.is_array(), "--calls ", calls_path, ": expected a JSON array of policy calls, got a ",
             calls.type_name());

  exec::PolicySet policies;
  policies.Add(exec::MakePlannerPolicy(task));
  tasks::panda::PandaEnv env(task, c.layout);
  tasks::panda::PrepareCase(env, c);
  exec::Executor ex(env, policies, c.goal);

  json trace = json::array();
  int refused = 0;
  for (size_t k = 0; k < calls.size() && !ex.finished(); ++k) {
    const exec::CallOutcome o = ex.Call(calls[k]);
    refused += !o.ok;
    std::printf("call %zu  %s\n", k, Describe(o).c_str());
    trace.push_back({{"call", calls[k]}, {"outcome", o.ToJson()}});
  }
  std::printf("%s %s: goal %s %s after %d steps and %d calls%s\n", task.name().c_str(), c.id.c_str(),
              Join(c.goal, " & ").c_str(), ex.goal_reached() ? "reached" : "NOT reached", ex.steps(), ex.calls(),
              refused ? (", " + std::to_string(refused) + " refused").c_str() : "");
  if (args.Has("out")) {
    const json out = {{"format", "appl-exec-trace"},
                      {"version", 1},
                      {"task", task.name()},
                      {"case", c.id},
                      {"goal", c.goal},
                      {"goal_reached", ex.goal_reached()},
                      {"goal_step", ex.goal_step()},
                      {"steps", ex.steps()},
                      {"calls", trace}};
    WriteFileAtomic(args.Get("out"), out.dump(1) + "\n");
  }
  return ex.goal_reached() ? 0 : 3;
}

}  // namespace

Command MakeExecCommand() {
  Command c;
  c.name = "exec";
  c.summary = "run a script of policy calls on a long-horizon case through the executor";
  c.description =
      "Prepares the case (see appl cases) and sends the calls of FILE, a JSON array of policy "
      "calls (docs/formats.md, \"Policy calls\"), to the executor in order until the case's goal "
      "first holds or the episode ends.  One line per call (why it stopped, its steps, or why it "
      "was refused), then the outcome; --out writes every call with its full outcome.  The "
      "callable policies: `planner` (the task's scripted planner; args {\"goal\": [predicates]}).  "
      "Exits with status 3 when the goal is not reached.";
  c.examples = {"appl exec --task drawer-exchange --case task/open-drawer --calls calls.json --out trace.json"};
  c.flags = {{"task", "NAME", "long-horizon task", "", true},
             {"case", "ID", "case id, e.g. task/open-drawer", "", true},
             {"calls", "FILE", "JSON array of policy calls", "", true},
             {"cases", "FILE", "read the case from this case file instead of the task's frozen cases", "", false},
             {"out", "FILE", "write the trace (calls and outcomes) as JSON", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
