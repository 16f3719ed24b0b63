// appl design — one Exp. 1 design session (task × N) with the embedded or the LLM
// designer (live or replayed) and the real training evaluator.
#include <algorithm>
#include <climits>
#include <cstdio>
#include <filesystem>
#include <string>

#include "appl/agent/backend.h"
#include "appl/agent/options.h"
#include "appl/agent/session.h"
#include "appl/agent/training_evaluator.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "common.h"

namespace appl::cli {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// A development rate of a model's feedback, or "-" when it has none.
std::string Rate(const agent::SessionSummary& state, const std::string& id, double agent::ModelFeedback::*rate) {
  const auto it = state.feedback.find(id);
  return it == state.feedback.end() || !it->second.valid ? "-" : FormatFixed(it->second.*rate, 3);
}

std::string Selection(const agent::SessionSummary& state, const char* slot) {
  const agent::SelectionRecord* s = state.selection(slot);
  if (s == nullptr) return "(not recorded)";
  return (s->candidate ? *s->candidate : "null (no eligible candidate)") + " (decided by " + s->rule.decided_by + ")";
}

// An int flag, clamped so that an out-of-range value reaches Validate() as out of range.
int IntFlag(const Args& args, const char* name) {
  return static_cast<int>(std::clamp<int64_t>(args.GetInt(name), INT_MIN, INT_MAX));
}

int Run(const Args& args) {
  const agent::DesignerBackendOptions backend = DesignerBackendFromArgs(args);
  agent::SessionOptions so;
  so.task = args.Get("task");
  so.n = IntFlag(args, "n");
  so.demos = args.Get("demos");
  so.priors = args.Get("priors");
  so.out_dir = args.Get("out");
  so.designer = backend.SessionDesignerName();
  // The library's checks, reported with the flags' names.
  agent::ValidateAsFlags([&] { so.Validate(); },
                         {{"n", "--n"}, {"demos", "--demos"}, {"priors", "--priors"}, {"out_dir", "--out"}});

  policy::Recipe recipe = policy::Recipe::Preset(args.Get("recipe"));
  for (const auto& o : args.GetAll("set")) recipe.Override(o);
  const int64_t seed = args.GetInt("seed");
  APPL_CHECK(seed >= 0, "--seed ", seed, ": expected an integer >= 0");

  agent::TrainingEvaluatorOptions eo;
  eo.demos = so.demos;
  eo.cache_dir = args.Has("cache") ? fs::path(args.Get("cache")) : so.out_dir / "cache";
  eo.recipe = recipe;
  eo.threads = args.Get("threads") == "auto" ? 0 : ThreadsFlag(args);
  eo.rollout_seed = static_cast<uint64_t>(seed);
  eo.progress = !args.Has("quiet");
  agent::ValidateAsFlags([&] { eo.Validate(); }, {{"demos", "--demos"}, {"cache_dir", "--cache"}, {"threads", "--threads"}});
  agent::TrainingEvaluator evaluator(eo);
  so.evaluator = &evaluator;
  agent::DesignSession session(so);
  const agent::DesignerSummary run = agent::RunDesigner(session, backend);
  const agent::SessionSummary state = session.Summary();
  const fs::path& out = so.out_dir;
  const std::string& task = so.task;

  std::printf("design session %s, N = %d, recipe %s: %s\n", task.c_str(), so.n, recipe.name.c_str(),
              out.string().c_str());
  std::printf("%s %s %s %s %s %s %s %s\n", Pad("model", 5).c_str(), Pad("family", 32).c_str(),
              Pad("check", 24).c_str(), Pad("iid", 6).c_str(), Pad("c", 6).c_str(), Pad("e", 6).c_str(),
              Pad("score", 6).c_str(), "title");
  for (const char* id : {"B0", "B1", "A1", "A2", "A3", "A4"}) {
    std::string family = "baseline", title, check = "baseline (no check)";
    if (id[0] == 'A') {
      family = run.families.count(id) ? run.families.at(id) : "(" + run.agent + ")";
      const fs::path design = out / "candidates" / id / "design.json";
      if (fs::exists(design)) {
        const json d = json::parse(ReadFile(design));
        if (d.is_object() && d.contains("title") && d.at("title").is_string()) title = d.at("title").get<std::string>();
      }
      if (state.candidates.count(id)) {
        const agent::CandidateSummary& c = state.candidates.at(id);
        check = c.status + ", " + std::to_string(c.checks_used) + " check" + (c.checks_used == 1 ? "" : "s");
      } else {
        family = "-";
        check = "not written";
      }
    } else {
      title = (so.priors / task / (std::string(id) + ".json")).string();
    }
    // The frozen rule's score: 0.5 dev_c + 0.5 dev_e (= ood).
    std::printf("%s %s %s %s %s %s %s %s\n", Pad(id, 5).c_str(), Pad(family, 32).c_str(), Pad(check, 24).c_str(),
                Pad(Rate(state, id, &agent::ModelFeedback::iid), 6).c_str(),
                Pad(Rate(state, id, &agent::ModelFeedback::c), 6).c_str(),
                Pad(Rate(state, id, &agent::ModelFeedback::e), 6).c_str(),
                Pad(Rate(state, id, &agent::ModelFeedback::ood), 6).c_str(), title.c_str());
  }
  std::printf("q3: %s\n", Selection(state, "q3").c_str());
  std::printf("q4: %s\n", Selection(state, "q4").c_str());
  std::printf("%d trainings, %d evaluations (cache %s); transcript %s\n", evaluator.trainings(),
              evaluator.evaluations(), eo.cache_dir.string().c_str(), session.transcript_path().string().c_str());
  if (run.agent == "llm")
    std::printf("designer %s: %d requests (%d replayed, %d retries), %lld input and %lld output tokens (%s USD), "
                "stopped: %s; model transcript %s%s\n",
                so.designer.c_str(), run.requests, run.replayed, run.retries, static_cast<long long>(run.input_tokens),
                static_cast<long long>(run.output_tokens), FormatFixed(run.usd, 4).c_str(), run.stop_reason.c_str(), run.llm_transcript.string().c_str(),
                backend.replay.empty() ? "" : (" (replayed from " + backend.replay.string() + ")").c_str());
  if (run.refusals > 0) std::printf("warning: %d tool calls were refused (see the transcript)\n", run.refusals);
  APPL_CHECK(state.complete(), "appl design: the session ended in phase '", agent::PhaseName(state.phase),
             "', not 'complete' (designer stopped: ", run.stop_reason,
             run.stop_detail.empty() ? "" : ": " + run.stop_detail, "; see ", session.transcript_path().string(), ")");
  return 0;
}

}  // namespace

Command MakeDesignCommand() {
  Command c;
  c.name = "design";
  c.summary = "run one Exp. 1 design session (task x N) with the embedded or an LLM designer";
  c.description =
      "Runs one design session of Exp. 1 (docs/agent.md) for --task and N = --n: the designer (--agent: the "
      "deterministic embedded one, or a chat model behind an OpenAI-compatible endpoint, whose every request and "
      "response goes to llm.jsonl and can be replayed offline with --replay) reads the bundle and D_N (the first N "
      "demonstrations of --demos) through the session's tools, proposes A1-A3, gets development feedback from the training evaluator (which trains B0, B1 and every valid "
      "candidate on D_N with --recipe, overridable with --set, and rolls each out on the dev layouts only), records "
      "q3, derives and submits A4 and records q4.  The session's artifacts go to --out (candidates/, session.json, "
      "transcript.jsonl, and llm.jsonl for --agent llm); trained packages and results are cached under --cache, so a rerun with the same inputs "
      "trains nothing.  Prints per model its family, check status, dev iid/c/e success and the frozen rule's score "
      "(0.5 c + 0.5 e), then q3 and q4.  A full session trains six models and takes minutes of CPU.";
  c.examples = {"appl design --task drawer-open --n 2 --demos runs/demos/drawer-open.h5 --out runs/design/drawer-2",
                "appl design --task stick-push --n 5 --demos d.h5 --recipe exp1 --set updates=2000 --out s/ --cache runs/cache",
                "appl design --task drawer-open --n 2 --demos d.h5 --agent llm --llm-model gpt-4o --out runs/design/llm-2",
                "appl design --task drawer-open --n 2 --demos d.h5 --replay runs/design/llm-2/llm.jsonl --out runs/design/llm-2r"};
  c.flags = {{"task", "NAME", "a single-skill task", "", true},
             {"n", "N", "demonstrations in D_N: 2, 5, 10 or 20", "", true},
             {"demos", "FILE", "demonstration file of the task holding at least N demonstrations", "", true},
             {"out", "DIR", "session directory (must not hold a session yet)", "", true},
             {"priors", "DIR", "directory holding <task>/B0.json and B1.json", "priors", false},
             {"recipe", "NAME", "training recipe of the evaluator: quick or exp1 (also exp2, exp2-skill)", "quick", false},
             {"set", "KEY=VALUE", "override a recipe field, e.g. updates=500", "", false, true},
             {"cache", "DIR", "training evaluator cache (default: DIR/cache under --out)", "", false},
             {"threads", "N", "intra-op threads (auto: one per hardware thread)", DefaultThreads(), false},
             {"seed", "S", "rollout seed of the dev evaluations", "0", false}};
  for (auto& f : DesignerBackendFlags()) c.flags.push_back(std::move(f));
  c.run = Run;
  return c;
}

}  // namespace appl::cli
