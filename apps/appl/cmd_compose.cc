// appl compose — a runtime agent (docs/runtime.md: the embedded composer, or the LLM
// runtime agent) on long-horizon cases: a skill library's policies, or the reference
// planner skills of a segmentation, composed toward each case's goal through the runtime
// tools.
#include <cstdio>
#include <filesystem>
#include <memory>

#include <nlohmann/json.hpp>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/eval/exp2.h"
#include "appl/library/library.h"
#include "appl/policy/trainer.h"
#include "appl/runtime/composer.h"
#include "appl/runtime/llm_agent.h"
#include "appl/runtime/planner_skills.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {
namespace fs = std::filesystem;
using json = nlohmann::json;

AgentBackendUse ComposerBackendUse() {
  AgentBackendUse use;
  use.who = "who composes";
  use.no_model_note = "the embedded composer asks no model";
  use.unit = "episode";
  use.replay_is_run_dir = true;
  return use;
}

int Run(const Args& args) {
  const agent::DesignerBackendOptions backend = AgentBackendFromArgs(args, ComposerBackendUse());
  const bool llm = backend.agent == "llm";
  APPL_CHECK(!llm || args.Has("out"), "appl compose --agent llm: --out DIR is required (each case's llm.jsonl goes there)");
  APPL_CHECK(!llm || backend.replay.empty() || fs::path(args.Get("out")) != backend.replay,
             "appl compose: --out and --replay are the same directory; write the replayed run elsewhere");
  const bool library_mode = args.Has("library");
  APPL_CHECK(library_mode != args.Has("segmentation"),
             "appl compose: give exactly one of --library DIR (its trained policies) and --segmentation FILE (the "
             "reference planner skills of its skills)");
  runtime::Catalogue catalogue;
  exec::PolicySet policies;
  std::string task_name;
  if (library_mode) {
    policy::ConfigureTorch(ThreadsFlag(args));
    const library::Library lib = library::LoadLibrary(args.Get("library"));
    catalogue = runtime::CatalogueFromLibrary(lib);
    policies = lib.Callables(static_cast<uint64_t>(args.GetInt("seed")));
    task_name = catalogue.task;
  } else {
    catalogue = runtime::CatalogueFromSegmentation(ReadJsonFile("segmentation", args.Get("segmentation")));
    task_name = catalogue.task;
  }
  if (args.Has("task"))
    APPL_CHECK(args.Get("task") == task_name, "--task ", args.Get("task"), ": the ",
               library_mode ? "library" : "segmentation", " is of ", task_name);
  const auto& task = tasks::panda::FindLongHorizonTask(task_name);
  if (!library_mode) {
    runtime::PlannerSkills ps = runtime::MakePlannerSkills(task, std::move(catalogue));
    catalogue = std::move(ps.catalogue);
    policies = std::move(ps.policies);
  }

  const std::vector<tasks::panda::CaseSpec> cases =
      SelectCases(task, args.GetAll("case"), args.Has("suite") ? args.Get("suite") : "",
                  args.Has("cases") ? args.Get("cases") : "");
  APPL_CHECK(!cases.empty(), "appl compose: no cases (give --case ID or --suite NAME)");

  runtime::SessionOptions so;
  so.max_requests = static_cast<int>(args.GetInt("max-requests"));
  const fs::path out = args.Has("out") ? fs::path(args.Get("out")) : fs::path();
  if (!out.empty()) fs::create_directories(out);
  json summary = json::array();
  int reached = 0;
  for (const auto& c : cases) {
    tasks::panda::PandaEnv env(task, c.layout);
    tasks::panda::PrepareCase(env, c);
    exec::Executor ex(env, policies, c.goal);
    runtime::RuntimeSession session(ex, catalogue, so);
    runtime::ComposerResult r;
    json agent_run;
    if (llm) {
      runtime::LlmAgentOptions lo;
      lo.llm = backend.llm;
      lo.transcript = out / (eval::CaseFileStem(c.id) + ".llm.jsonl");
      if (!backend.replay.empty()) {
        lo.replay = backend.replay / lo.transcript.filename();
        APPL_CHECK(fs::is_regular_file(lo.replay), "--replay ", backend.replay.string(), ": holds no ",
                   lo.transcript.filename().string(), " (no transcript of case ", c.id, ")");
      }
      const runtime::LlmAgentRun run = runtime::ComposeWithLlm(session, task.name(), c.description, lo);
      r = run.result;
      agent_run = run.ToJson();
      std::printf("%-40s agent: %s, %d model requests (%d replayed), %lld+%lld tokens, %d refused calls\n", "",
                  run.stop_reason.c_str(), run.model_requests, run.replayed, static_cast<long long>(run.prompt_tokens),
                  static_cast<long long>(run.completion_tokens), run.refusals + run.rejected);
    } else {
      r = runtime::Compose(session);
    }
    reached += r.goal_reached;
    std::printf("%-40s %-12s %2d calls %4d steps %2d switches %2d regressions  %s\n", c.id.c_str(),
                r.goal_reached ? "reached" : "NOT reached", r.calls, r.episode_steps, r.switches, r.regressions,
                Join(r.called, " ").c_str());
    if (cases.size() == 1)
      for (const auto& n : session.notes()) std::printf("  note: %s\n", n.c_str());
    if (cases.size() == 1 || !r.goal_reached) std::printf("  finish: %s\n", r.finish_reason.c_str());
    summary.push_back({{"case", c.id},
                       {"goal", c.goal},
                       {"goal_reached", r.goal_reached},
                       {"goal_step", ex.goal_step()},
                       {"episode_steps", r.episode_steps},
                       {"calls", r.called},
                       {"switches", r.switches},
                       {"regressions", r.regressions},
                       {"requests", session.requests()},
                       {"finish_reason", r.finish_reason},
                       {"agent", agent_run}});
    if (!out.empty())
      WriteFileAtomic(out / (eval::CaseFileStem(c.id) + ".transcript.jsonl"), runtime::TranscriptToJsonl(session.transcript()));
  }
  std::printf("%s: goal reached in %d of %zu cases (%s)\n", task.name().c_str(), reached, cases.size(),
              library_mode ? ("library " + args.Get("library")).c_str() : "reference planner skills");
  if (!out.empty())
    WriteFileAtomic(out / "summary.json", json{{"format", "appl-compose-summary"},
                                               {"version", 1},
                                               {"task", task.name()},
                                               {"policies", library_mode ? args.Get("library") : "planner-skills"},
                                               {"agent", backend.SessionDesignerName()},
                                               {"cases", summary}}
                                              .dump(1) + "\n");
  return reached == static_cast<int>(cases.size()) ? 0 : 3;
}

}  // namespace

Command MakeComposeCommand() {
  Command c;
  c.name = "compose";
  c.summary = "compose a skill library toward long-horizon cases with a runtime agent";
  c.description =
      "Runs a runtime agent (docs/runtime.md) on each case: the embedded composer (the default, deterministic and "
      "offline) or, with --agent llm, a chat model behind an OpenAI-compatible endpoint reading prompts/runtime.md.  "
      "The agent reads the catalogue, observes the episode and calls skill policies through the runtime tools "
      "until the case's goal holds or nothing is left to try.  The LLM agent's requests and responses go to "
      "--out/<case>.llm.jsonl; --replay DIR answers them from an earlier run's --out, offline, and reproduces its "
      "episodes.  The policies are a library's (--library DIR, appl library build) or, with "
      "--segmentation FILE, the reference planner skills: the task's planner pursuing each skill's exit "
      "criterion (what the composer reaches when every skill policy does its part).  One line per case; for "
      "one case also its notebook.  --out writes each case's tool transcript (JSON lines) and summary.json.  "
      "Exits with status 3 when a goal is not reached.";
  c.examples = {"appl compose --library runs/lib/drawer-exchange --case task/red-to-pad",
                "appl compose --segmentation docs/results/exp2/drawer-exchange/segmentation.json --suite composition "
                "--out runs/compose/ref",
                "appl compose --segmentation S --suite task --agent llm --llm-model M --llm-base-url "
                "http://127.0.0.1:8080/v1 --out runs/compose/llm",
                "appl compose --segmentation S --suite task --replay runs/compose/llm --out runs/compose/llm-replayed"};
  c.flags = {{"library", "DIR", "a skill library (appl library build)", "", false},
             {"segmentation", "FILE", "a segmentation.json: compose its skills as reference planner skills", "", false},
             {"task", "NAME", "check that the library or segmentation is of this task", "", false},
             {"case", "ID", "a case id, e.g. task/red-to-pad", "", false, true},
             {"suite", "NAME", "every case of a suite: motion, task, composition or all", "", false},
             {"cases", "FILE", "read cases from this case file instead of the task's frozen cases", "", false},
             {"max-requests", "N", "runtime tool requests per episode", "128", false},
             {"seed", "N", "--library: the policies' sampling seed", "0", false},
             {"threads", "N", "--library: LibTorch threads", DefaultThreads(), false},
             {"out", "DIR", "write <case>.transcript.jsonl per case and summary.json (and <case>.llm.jsonl with "
              "--agent llm)", "", false}};
  for (auto& f : AgentBackendFlags(ComposerBackendUse())) c.flags.push_back(std::move(f));
  c.run = Run;
  return c;
}

}  // namespace appl::cli
