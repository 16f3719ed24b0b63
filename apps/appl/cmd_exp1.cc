// appl exp1 — the Exp. 1 protocol over tasks x N, and `appl exp1 report DIR`.
#include <algorithm>
#include <climits>
#include <cstdio>
#include <filesystem>
#include <string>

#include "appl/agent/backend.h"
#include "appl/agent/options.h"
#include "appl/agent/selection.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/eval/exp1.h"
#include "appl/eval/exp1_report.h"
#include "common.h"

namespace appl::cli {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// An int flag, clamped so that an out-of-range value reaches Validate() as out of range.
int IntFlag(const Args& args, const char* name) {
  return static_cast<int>(std::clamp<int64_t>(args.GetInt(name), INT_MIN, INT_MAX));
}

eval::Exp1ReportOptions ReportOptions(const Args& args) {
  eval::Exp1ReportOptions r;
  r.resamples = IntFlag(args, "resamples");
  agent::ValidateAsFlags([&] { r.Validate(); }, {{"resamples", "--resamples"}});
  return r;
}

// Test OOD success of one model: mean of C and E, each weighting its cells equally.
double TestOod(const eval::Exp1ModelRecord& model) {
  return 0.5 * (agent::GroupSuccess(model.test.cells, "c") + agent::GroupSuccess(model.test.cells, "e"));
}

void PrintReport(const eval::Exp1Report& report, const fs::path& out) {
  std::printf("test success (%%), macro over tasks:\n\n%s\n", report.main_markdown.c_str());
  std::printf("wrote %zu files under %s: results.json, tables/{main,per_task,intervals}.{md,csv}, ood_vs_n.svg, "
              "report.md\n",
              report.files.size(), out.string().c_str());
}

int Report(const Args& args) {
  APPL_CHECK(args.Has("DIR"), "appl exp1 report: missing DIR (usage: appl exp1 report DIR)");
  for (const char* f : {"tasks", "out"})
    APPL_CHECK(!args.Has(f), "appl exp1 report: --", f, " belongs to a run, not to a report (usage: appl exp1 report DIR)");
  const fs::path out = args.Get("DIR");
  PrintReport(eval::WriteExp1Report(out, ReportOptions(args)), out);
  return 0;
}

int Run(const Args& args) {
  if (args.Has("ACTION")) {
    APPL_CHECK(args.Get("ACTION") == "report", "appl exp1: unknown action '", args.Get("ACTION"),
               "' (the only action is 'report DIR'; a run takes flags only)");
    return Report(args);
  }
  APPL_CHECK(args.Has("tasks"), "appl exp1: --tasks LIST is required (e.g. --tasks drawer-open,door-open)");
  APPL_CHECK(args.Has("out"), "appl exp1: --out DIR is required");
  eval::Exp1Options o;
  o.tasks = eval::ParseExp1Tasks(args.Get("tasks"));
  o.ns = eval::ParseExp1Ns(args.Get("n"));
  o.preset = args.Get("preset");
  const eval::Exp1Preset& preset = eval::FindExp1Preset(o.preset);
  o.recipe = policy::Recipe::Preset(preset.recipe);
  std::string command = "appl exp1 --tasks " + args.Get("tasks") + " --n " + args.Get("n") + " --preset " + o.preset;
  for (const auto& s : args.GetAll("set")) {
    o.recipe.Override(s);
    command += " --set " + s;
  }
  o.out = args.Get("out");
  o.demos_dir = args.Get("demos");
  if (args.Has("cache")) o.cache_dir = args.Get("cache");
  o.priors = args.Get("priors");
  o.jobs = IntFlag(args, "jobs");
  o.threads = args.Get("threads") == "auto" ? 0 : ThreadsFlag(args);
  const int64_t seed = args.GetInt("seed");
  APPL_CHECK(seed >= 0, "--seed ", seed, ": expected an integer >= 0");
  o.seed = static_cast<uint64_t>(seed);
  o.dev_layouts_per_cell = IntFlag(args, "dev-per-cell");
  o.test_layouts_per_cell = IntFlag(args, "test-per-cell");
  o.progress = !args.Has("quiet");
  // The library's checks, reported with the flags' names (RunExp1 repeats them).
  agent::ValidateAsFlags([&] { o.Validate(); }, {{"out", "--out"},
                                                 {"priors", "--priors"},
                                                 {"jobs", "--jobs"},
                                                 {"threads", "--threads"},
                                                 {"dev_layouts_per_cell", "--dev-per-cell"},
                                                 {"test_layouts_per_cell", "--test-per-cell"}});
  for (const auto& [flag, k] : {std::pair<const char*, int>{"dev-per-cell", o.dev_layouts_per_cell},
                                {"test-per-cell", o.test_layouts_per_cell}})
    if (k > 0) command += std::string(" --") + flag + " " + std::to_string(k);

  // Who designs: the embedded designer, or a model (live, or replayed per session from
  // <replay>/<task>/n<N>/session/llm.jsonl of an earlier run).
  agent::DesignerBackendOptions backend = DesignerBackendFromArgs(args, /*replay_is_run_dir=*/true);
  const fs::path replay_dir = backend.replay;
  const auto session_transcript = [replay_dir](const std::string& task, int n) {
    return eval::ConditionDir(replay_dir, task, n) / "session" / "llm.jsonl";
  };
  if (backend.agent == "llm") {
    if (!replay_dir.empty()) {
      for (const auto& t : o.tasks)
        for (int n : o.ns) {
          std::error_code ec;
          APPL_CHECK(fs::is_regular_file(session_transcript(t, n), ec), "--replay '", replay_dir.string(),
                     "': holds no recorded session for ", t, " N=", n, " (", session_transcript(t, n).string(), ")");
        }
      if (backend.llm.model.empty()) backend.llm.model = agent::RecordedModel(session_transcript(o.tasks[0], o.ns[0]));
      command += " --replay " + replay_dir.string();
    } else {
      command += " --agent llm --llm-model " + backend.llm.model;
    }
    backend.replay.clear();
    backend.Validate();
    o.agent = backend.SessionDesignerName();
    o.designer = [backend, replay_dir, session_transcript](agent::DesignSession& session) {
      agent::DesignerBackendOptions b = backend;
      if (!replay_dir.empty()) b.replay = session_transcript(session.options().task, session.options().n);
      const agent::DesignerSummary run = agent::RunDesigner(session, b);
      APPL_CHECK(run.stop_reason == "complete", "the ", b.agent, " designer stopped early: ", run.stop_reason,
                 run.stop_detail.empty() ? "" : " (" + run.stop_detail + ")");
      eval::DesignerReport r;
      r.family = run.families;
      r.refusals = run.refusals;
      r.extra = run.ToJson();
      return r;
    };
  }
  command += " --out " + o.out.string();
  o.command = command;
  const eval::Exp1ReportOptions ro = ReportOptions(args);

  const eval::Exp1Summary s = eval::RunExp1(o);
  std::printf("exp1: %zu condition(s) finished, %zu failed, in %s min (preset %s, recipe %s)\n", s.conditions.size(),
              s.failures.size(), FormatFixed(s.seconds / 60.0, 1).c_str(), o.preset.c_str(), o.recipe.name.c_str());
  std::printf("%s %s %s %s %s\n", Pad("condition", 24).c_str(), Pad("q3", 4).c_str(), Pad("q4", 4).c_str(),
              Pad("minutes", 8).c_str(), "test OOD % (B0 B1 q1 q3 q4)");
  for (const auto& c : s.conditions) {
    std::string ood;
    for (const char* k : eval::kExp1Systems) {
      const eval::Exp1ModelRecord* m = c.condition.SystemModel(k);
      ood += Pad(m != nullptr ? FormatFixed(100.0 * TestOod(*m), 1) : "-", 6);
    }
    const auto name = [&](const char* q) { return c.condition.systems.at(q).value_or("null"); };
    std::printf("%s %s %s %s %s\n", Pad(c.task + " N=" + std::to_string(c.n), 24).c_str(), Pad(name("q3"), 4).c_str(),
                Pad(name("q4"), 4).c_str(),
                Pad(c.cached ? "cached" : FormatFixed(c.seconds / 60.0, 1), 8).c_str(), ood.c_str());
  }
  for (const auto& f : s.failures) std::printf("failed: %s\n", f.c_str());
  if (!s.failures.empty()) {
    std::printf("the report needs every condition; rerun the same command to retry the failed ones\n");
    return 1;
  }
  if (args.Has("no-report")) return 0;
  PrintReport(eval::WriteExp1Report(o.out, ro), o.out);
  return 0;
}

}  // namespace

Command MakeExp1Command() {
  Command c;
  c.name = "exp1";
  c.summary = "run Exp. 1 (design sessions, training, dev and test evaluation) over tasks x N; or report a run";
  c.description =
      "Runs the Exp. 1 protocol (docs/exp1.md) for every task of --tasks and every N of --n: a design session with "
      "the embedded designer, or with --agent llm a chat model behind an OpenAI-compatible endpoint (replayable "
      "offline from the run's transcripts with --replay DIR), in which the designer writes A1-A3, gets development "
      "feedback, records q3, writes A4 and records q4 (docs/agent.md); B0, B1 and every "
      "valid candidate are trained on D_N with the preset's recipe and evaluated on the 50 development states; then, "
      "outside the session, every trained model is rolled out on the task's 100 test states.  Conditions run on "
      "--jobs worker threads; every training and evaluation is cached under --out by the hash of its inputs, so an "
      "interrupted run resumes where it stopped and a rerun (or one adding tasks or N) skips finished work.  "
      "Demonstrations come from --demos DIR/<task>.h5, or are recorded into --out/demos when that file is missing.  "
      "At the end the report is written (as by `appl exp1 report DIR`): results.json, the main table (IID and OOD "
      "per N and the mean OOD for B0, B1, q1, q3, q4), per-task and bootstrap-interval tables as Markdown and CSV, "
      "the plot ood_vs_n.svg and report.md.  `appl exp1 report DIR` rebuilds them from a run directory.";
  c.examples = {"appl exp1 --tasks drawer-open,door-open --n 2,5 --preset quick --out runs/exp1/q",
                "appl exp1 report runs/exp1/q",
                "appl exp1 --tasks drawer-open --n 2 --agent llm --llm-model M --llm-base-url http://127.0.0.1:8080/v1 --out runs/exp1/llm",
                "appl exp1 --tasks drawer-open --n 2 --replay runs/exp1/llm --out runs/exp1/llm-replayed",
                "appl exp1 --tasks stick-push --n 2 --preset quick --set updates=200 --jobs 2 --threads 1 --out runs/exp1/s"};
  c.positionals = {{"ACTION", "'report' to rebuild the tables of a run directory (leave out to run)", true},
                   {"DIR", "with report: the run directory (--out of the run)", true}};
  std::string presets;
  for (const auto& p : eval::Exp1Presets()) presets += (presets.empty() ? "" : "; ") + p.name + ": " + p.description;
  c.flags = {{"tasks", "LIST", "comma-separated single-skill tasks (required to run)", "", false},
             {"n", "LIST", "comma-separated demonstration counts among 2, 5, 10, 20", "2,5,10,20", false},
             {"preset", "NAME", presets, "quick", false},
             {"set", "KEY=VALUE", "override a field of the preset's recipe, e.g. updates=500", "", false, true},
             {"out", "DIR", "run directory (required to run; a rerun resumes it)", "", false},
             {"demos", "DIR", "directory of <task>.h5 demonstration files (missing ones are recorded)", "runs/demos",
              false},
             {"priors", "DIR", "directory holding <task>/B0.json and B1.json", "priors", false},
             {"cache", "DIR", "trained packages and dev results, shareable between runs (default: DIR/cache under --out; "
              "a --replay needs the recorded run's, whose measured latencies its feedback quotes)", "", false},
             {"jobs", "J", "conditions run at once (each uses --threads intra-op threads)", "1", false},
             {"threads", "N", "LibTorch intra-op threads (auto: one per hardware thread)", DefaultThreads(), false},
             {"seed", "S", "rollout seed of the dev and test evaluations", "0", false},
             {"dev-per-cell", "K", "smoke runs only: evaluate the first K dev states of each cell (0 = all)", "0", false},
             {"test-per-cell", "K", "smoke runs only: evaluate the first K test states of each cell (0 = all)", "0",
              false},
             {"resamples", "R", "bootstrap resamples of the report", "20000", false},
             {"no-report", "", "do not write the report at the end of a run", "", false}};
  AgentBackendUse use;
  use.replay_is_run_dir = true;
  for (auto& f : AgentBackendFlags(use)) c.flags.push_back(std::move(f));
  c.run = Run;
  return c;
}

}  // namespace appl::cli
