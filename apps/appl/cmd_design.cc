// appl design — one Exp. 1 design session (task × N) with the embedded or the LLM
// designer (live or replayed) and the real training evaluator.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <string>

#include "appl/agent/backend.h"
#include "appl/agent/session.h"
#include "appl/agent/training_evaluator.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/data/demos.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

std::string Rate(const json& entry, const char* key) {
  if (!entry.is_object() || !entry.value("valid", false) || !entry.contains(key)) return "-";
  return FormatFixed(entry.at(key).get<double>(), 3);
}

std::string Selection(const json& s) {
  if (!s.is_object() || !s.contains("candidate")) return "(not recorded)";
  const json& c = s.at("candidate");
  std::string out = c.is_null() ? "null (no eligible candidate)" : c.get<std::string>();
  if (s.contains("rule") && s.at("rule").contains("decided_by"))
    out += " (decided by " + s.at("rule").at("decided_by").get<std::string>() + ")";
  return out;
}

int Run(const Args& args) {
  const std::string task = args.Get("task");
  tasks::FindSingleSkillTask(task);  // throws naming the known tasks
  const int64_t n = args.GetInt("n");
  APPL_CHECK(std::find(std::begin(agent::kSessionNs), std::end(agent::kSessionNs), n) != std::end(agent::kSessionNs),
             "--n ", n, ": expected 2, 5, 10 or 20 (the nested demonstration sets of Exp. 1)");
  const agent::DesignerBackendOptions backend = DesignerBackendFromArgs(args);
  const fs::path demos = args.Get("demos");
  std::error_code ec;
  APPL_CHECK(fs::is_regular_file(demos, ec), "--demos '", demos.string(), "': does not exist or is not a file");
  {
    const data::DemoReader reader(demos);
    APPL_CHECK(!reader.long_horizon() && reader.info().task == task, "--demos '", demos.string(),
               "': holds demonstrations of '", reader.info().task, "', not of --task '", task, "'");
    APPL_CHECK(reader.info().num_demos >= n, "--demos '", demos.string(), "': holds ", reader.info().num_demos,
               " demonstrations, fewer than --n ", n);
  }
  const fs::path out = args.Get("out");
  APPL_CHECK(!fs::exists(out / "session.json") && !fs::exists(out / "transcript.jsonl"), "--out '", out.string(),
             "': already holds a session (choose a fresh directory)");
  const fs::path priors = args.Get("priors");
  for (const char* b : {"B0", "B1"})
    APPL_CHECK(fs::exists(priors / task / (std::string(b) + ".json")), "--priors '", priors.string(), "': ",
               (priors / task / (std::string(b) + ".json")).string(), " is missing (the baselines B0 and B1)");

  policy::Recipe recipe = policy::Recipe::Preset(args.Get("recipe"));
  for (const auto& o : args.GetAll("set")) recipe.Override(o);
  const int64_t seed = args.GetInt("seed");
  APPL_CHECK(seed >= 0, "--seed ", seed, ": expected an integer >= 0");

  agent::TrainingEvaluatorOptions eo;
  eo.demos = demos;
  eo.cache_dir = args.Has("cache") ? fs::path(args.Get("cache")) : out / "cache";
  eo.recipe = recipe;
  eo.threads = args.Get("threads") == "auto" ? 0 : ThreadsFlag(args);
  eo.rollout_seed = static_cast<uint64_t>(seed);
  eo.progress = !args.Has("quiet");
  agent::TrainingEvaluator evaluator(eo);

  agent::SessionOptions so;
  so.task = task;
  so.n = static_cast<int>(n);
  so.demos = demos;
  so.priors = priors;
  so.out_dir = out;
  so.evaluator = &evaluator;
  so.designer = backend.SessionDesignerName();
  agent::DesignSession session(so);
  const agent::DesignerSummary run = agent::RunDesigner(session, backend);
  const json state = session.StateJson();

  const json& fb = state.at("feedback");
  const json& cands = state.at("candidates");
  std::printf("design session %s, N = %lld, recipe %s: %s\n", task.c_str(), static_cast<long long>(n),
              recipe.name.c_str(), out.string().c_str());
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
      if (cands.contains(id)) {
        const json& c = cands.at(id);
        check = c.at("status").get<std::string>() + ", " + std::to_string(c.at("checks_used").get<int>()) + " check" +
                (c.at("checks_used").get<int>() == 1 ? "" : "s");
      } else {
        family = "-";
        check = "not written";
      }
    } else {
      title = (priors / task / (std::string(id) + ".json")).string();
    }
    const json entry = fb.contains(id) ? fb.at(id) : json(nullptr);
    // The frozen rule's score: 0.5 dev_c + 0.5 dev_e (= ood).
    std::printf("%s %s %s %s %s %s %s %s\n", Pad(id, 5).c_str(), Pad(family, 32).c_str(), Pad(check, 24).c_str(),
                Pad(Rate(entry, "iid"), 6).c_str(), Pad(Rate(entry, "c"), 6).c_str(), Pad(Rate(entry, "e"), 6).c_str(),
                Pad(Rate(entry, "ood"), 6).c_str(), title.c_str());
  }
  const json& sel = state.at("selections");
  std::printf("q3: %s\n", Selection(sel.contains("q3") ? sel.at("q3") : json(nullptr)).c_str());
  std::printf("q4: %s\n", Selection(sel.contains("q4") ? sel.at("q4") : json(nullptr)).c_str());
  std::printf("%d trainings, %d evaluations (cache %s); transcript %s\n", evaluator.trainings(),
              evaluator.evaluations(), eo.cache_dir.string().c_str(), session.transcript_path().string().c_str());
  if (run.agent == "llm")
    std::printf("designer %s: %d requests (%d replayed, %d retries), %lld input and %lld output tokens (%s USD), "
                "stopped: %s; model transcript %s%s\n",
                so.designer.c_str(), run.requests, run.replayed, run.retries, static_cast<long long>(run.input_tokens),
                static_cast<long long>(run.output_tokens), FormatFixed(run.usd, 4).c_str(), run.stop_reason.c_str(), run.llm_transcript.string().c_str(),
                backend.replay.empty() ? "" : (" (replayed from " + backend.replay.string() + ")").c_str());
  if (run.refusals > 0) std::printf("warning: %d tool calls were refused (see the transcript)\n", run.refusals);
  APPL_CHECK(state.at("phase") == "complete", "appl design: the session ended in phase '",
             state.at("phase").get<std::string>(), "', not 'complete' (designer stopped: ", run.stop_reason,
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
