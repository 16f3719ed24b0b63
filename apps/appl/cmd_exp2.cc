// appl exp2 — Experiment 2 (docs/exp2.md): each method composes a task's skill library on
// the task's cases; cached per episode, resumable; per-task tables and paired tests, and
// `appl exp2 report DIR` summing the tasks of a run directory.
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>

#include <nlohmann/json.hpp>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/log.h"
#include "appl/core/strings.h"
#include "appl/eval/exp2.h"
#include "appl/exec/policy.h"
#include "appl/library/library.h"
#include "appl/policy/trainer.h"
#include "appl/runtime/catalogue.h"
#include "appl/runtime/planner_skills.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {
namespace fs = std::filesystem;
using json = nlohmann::json;

std::vector<std::string> ParseMethods(const std::string& list) {
  std::vector<std::string> out;
  for (const auto& m : Split(list, ',')) {
    APPL_CHECK(!m.empty(), "--methods '", list, "': an empty name");
    eval::CheckExp2Method(m);
    APPL_CHECK(std::find(out.begin(), out.end(), m) == out.end(), "--methods '", list, "': '", m, "' is given twice");
    out.push_back(m);
  }
  return out;
}

void PrintTask(const eval::Exp2TaskResult& r) {
  std::printf("%s (%s): %zu cases, %zu methods, %d episodes reused\n\n%s\n%s\n", r.task.c_str(), r.library.c_str(),
              r.cases.size(), r.methods.size(), r.reused, r.TableMarkdown().c_str(), r.PairedMarkdown().c_str());
}

AgentBackendUse Exp2BackendUse(bool llm) {
  AgentBackendUse use;
  use.agent_flag = false;
  use.agent = llm ? "llm" : "embedded";
  use.llm_condition = "when --methods includes appl-llm";
  use.no_model_note = "the other methods ask no model";
  use.unit = "episode";
  use.replay_is_run_dir = true;
  return use;
}

int Report(const Args& args) {
  APPL_CHECK(args.Has("DIR"), "appl exp2 report: missing DIR (usage: appl exp2 report DIR)");
  for (const char* f : {"library", "segmentation", "out", "methods", "case", "suite", "cases", "dp", "single-prior", "standin"})
    APPL_CHECK(!args.Has(f), "appl exp2 report: --", f, " belongs to a run, not to a report (usage: appl exp2 report DIR)");
  const fs::path dir = args.Get("DIR");
  APPL_CHECK(fs::is_directory(dir), "appl exp2 report ", dir.string(), ": not a directory");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && fs::is_regular_file(e.path() / "results.json")) files.push_back(e.path() / "results.json");
  std::sort(files.begin(), files.end());
  APPL_CHECK(!files.empty(), "appl exp2 report ", dir.string(), ": holds no <task>/results.json (appl exp2 --out writes them)");
  std::vector<json> docs;
  for (const auto& f : files) {
    try {
      docs.push_back(json::parse(ReadFile(f)));
    } catch (const json::exception& e) {
      throw Error(f.string() + ": not JSON (" + e.what() + ")");
    }
  }
  const std::string table = eval::Exp2SummaryMarkdown(docs);
  WriteFileAtomic(dir / "table.md", "# Exp. 2 summary\n\n" + table);
  std::printf("%s\nwrote %s\n", table.c_str(), (dir / "table.md").string().c_str());
  return 0;
}

int Run(const Args& args) {
  if (args.Has("ACTION")) {
    APPL_CHECK(args.Get("ACTION") == "report", "appl exp2: unknown action '", args.Get("ACTION"),
               "' (the only action is 'report DIR'; a run takes flags only)");
    return Report(args);
  }
  const std::vector<std::string> libraries = args.GetAll("library");
  APPL_CHECK(libraries.empty() != !args.Has("segmentation"),
             "appl exp2: give --library DIR (repeatable: one per task) or --segmentation FILE (the reference planner "
             "skills), not both");
  APPL_CHECK(args.Has("out"), "appl exp2: --out DIR is required");
  eval::Exp2Options o;
  o.methods = ParseMethods(args.Get("methods"));
  const bool llm = std::find(o.methods.begin(), o.methods.end(), "appl-llm") != o.methods.end();
  const agent::DesignerBackendOptions backend = AgentBackendFromArgs(args, Exp2BackendUse(llm));
  o.llm = backend.llm;
  APPL_CHECK(backend.replay.empty() || fs::path(args.Get("out")) != backend.replay,
             "appl exp2: --out and --replay are the same directory; write the replayed run elsewhere");
  o.seed = static_cast<uint64_t>(args.GetInt("seed"));
  o.max_requests = static_cast<int>(args.GetInt("max-requests"));
  const std::string suite = args.Get("suite");
  CheckSuiteFlag(suite);
  const std::string cases_file = args.Has("cases") ? args.Get("cases") : "";
  const fs::path out = args.Get("out");

  // One source of policies per task: a library, or the planner skills of a segmentation.
  struct Source {
    std::string label;
    runtime::Catalogue catalogue;
    exec::PolicySet policies;
    std::string identity;
  };
  std::vector<Source> sources;
  if (!libraries.empty() || args.Has("dp") || args.Has("single-prior") || args.Has("standin"))
    policy::ConfigureTorch(ThreadsFlag(args));
  if (!libraries.empty()) {
    for (const auto& dir : libraries) {
      const library::Library lib = library::LoadLibrary(dir);
      Source s;
      s.label = dir;
      s.catalogue = runtime::CatalogueFromLibrary(lib);
      s.policies = lib.Callables(o.seed);
      s.identity = Sha256Hex(ReadFile(fs::path(dir) / "catalogue.json")) + " seed " + std::to_string(o.seed);
      sources.push_back(std::move(s));
    }
  } else {
    const std::string path = args.Get("segmentation");
    const json seg = ReadJsonFile("segmentation", path);
    runtime::Catalogue cat = runtime::CatalogueFromSegmentation(seg);
    const auto& task = tasks::panda::FindLongHorizonTask(cat.task);
    runtime::PlannerSkills ps = runtime::MakePlannerSkills(task, std::move(cat));
    Source s;
    s.label = "reference planner skills of " + path;
    s.catalogue = std::move(ps.catalogue);
    s.policies = std::move(ps.policies);
    s.identity = "planner-skills " + Sha256Hex(seg.dump());
    sources.push_back(std::move(s));
  }
  for (size_t i = 0; i < sources.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      APPL_CHECK(sources[i].catalogue.task != sources[j].catalogue.task, "appl exp2: two libraries of ",
                 sources[i].catalogue.task, " (", sources[j].label, ", ", sources[i].label, ")");

  // The packages of dp, single-prior and standin, by task (each package's manifest names its task).
  std::map<std::string, exec::PolicySet> full_task;
  std::map<std::string, std::map<std::string, std::string>> full_task_identity;
  std::map<std::string, std::pair<std::string, json>> standin_interface;  // task -> PRIOR.md, SUPPORT.json
  for (const char* method : {"dp", "single-prior", "standin"}) {
    const std::vector<std::string> dirs = args.GetAll(method);
    const bool wanted = std::find(o.methods.begin(), o.methods.end(), method) != o.methods.end();
    APPL_CHECK(dirs.empty() || wanted, "--", method, ": only when --methods includes ", method);
    for (const auto& dir : dirs) {
      const json manifest = ReadJsonFile(std::string("--") + method, (fs::path(dir) / "manifest.json").string());
      const std::string task = manifest.value("task", "");
      APPL_CHECK(std::any_of(sources.begin(), sources.end(), [&](const Source& s) { return s.catalogue.task == task; }),
                 "--", method, " ", dir, ": a policy of task '", task, "', and no --library or --segmentation is of it");
      APPL_CHECK(full_task[task].Find(method) == nullptr, "--", method, ": two policies of ", task);
      full_task[task].Add(exec::LoadPackagePolicy(dir, method, o.seed));
      full_task_identity[task][method] = Sha256Hex(manifest.dump()) + " seed " + std::to_string(o.seed);
      if (std::string(method) == "standin")
        standin_interface[task] = {ReadFile(fs::path(dir) / "PRIOR.md"),
                                   ReadJsonFile("--standin", (fs::path(dir) / "SUPPORT.json").string())};
    }
  }

  for (auto& src : sources) {
    const auto& task = tasks::panda::FindLongHorizonTask(src.catalogue.task);
    o.full_task = full_task.count(task.name()) ? &full_task.at(task.name()) : nullptr;
    o.full_task_identity = full_task_identity[task.name()];
    if (standin_interface.count(task.name())) {
      o.standin_description = standin_interface.at(task.name()).first;
      o.standin_support = standin_interface.at(task.name()).second;
    }
    const std::vector<std::string> ids = args.GetAll("case");
    const std::vector<tasks::panda::CaseSpec> cases = SelectCases(task, ids, ids.empty() ? suite : "", cases_file);
    APPL_CHECK(!cases.empty(), "appl exp2: no ", suite, " cases of ", task.name(), cases_file.empty() ? "" : " in ",
               cases_file);
    o.policies_identity = src.identity;
    o.cache_dir = out / task.name() / "episodes";
    if (!backend.replay.empty()) o.llm_replay = backend.replay / task.name() / "episodes";
    std::optional<ProgressBar> bar;
    if (!args.Has("quiet"))
      o.progress = &bar.emplace("exp2 " + task.name(), static_cast<int64_t>(cases.size() * o.methods.size()));
    const eval::Exp2TaskResult r = eval::RunExp2Task(task, src.catalogue, src.policies, src.label, cases, o);
    if (bar) bar->Finish();
    o.progress = nullptr;
    eval::WriteExp2Report(out / task.name(), r);
    PrintTask(r);
  }
  std::printf("wrote %s/<task>/{results.json, table.md, paired.md, cases.md, episodes/}\n", out.string().c_str());
  return 0;
}

}  // namespace

Command MakeExp2Command() {
  Command c;
  c.name = "exp2";
  c.summary = "run Exp. 2: each method composes a task's skill library on its cases; or sum a run's tasks";
  const std::string methods = Join(eval::Exp2DefaultMethods(), ",");
  c.description =
      "Runs the Exp. 2 methods (docs/exp2.md) on the cases of each library's task: appl (the embedded composer on "
      "the full interface), no-hl (the fixed demonstrated-order rule), no-interface, no-prior and no-verification "
      "(the embedded composer on those views of the catalogue, docs/runtime.md), and appl-llm (the LLM runtime "
      "agent on the full interface: give --llm-model and --llm-base-url, or --replay DIR to answer every request "
      "from an earlier run's transcripts offline), dp and single-prior (one policy trained on the complete "
      "demonstrations, B0 or one designed full-task prior, called from the start without a runtime agent until "
      "the goal or the episode cap: give its package with --dp DIR or --single-prior DIR), and standin (the "
      "embedded composer calling the language-conditioned multi-task stand-in for Agent+VLA, appl train "
      "--standin, through each skill's instruction: --standin DIR).  The last four are "
      "not among the default methods.  Every (method, case) episode is "
      "cached under --out/<task>/episodes by the hash of its inputs (the library's catalogue.json, the view, the "
      "case, the seeds), so an interrupted run resumes and a rerun with more methods or cases runs only what is "
      "new.  Per task it writes results.json, table.md (successes per suite), paired.md (exact two-sided McNemar "
      "tests against appl) and cases.md (the outcome of every case per method).  With --segmentation FILE the "
      "policies are the reference planner skills (an upper bound for the composition, not a method).  `appl exp2 "
      "report DIR` sums the tasks of a run directory into DIR/table.md.";
  c.examples = {"appl exp2 --library runs/library/drawer-exchange-quick --out runs/exp2/q",
                "appl exp2 --segmentation docs/results/exp2/drawer-exchange/segmentation.json --suite composition "
                "--methods appl,no-hl --out runs/exp2/ref",
                "appl exp2 report runs/exp2/q"};
  c.positionals = {{"ACTION", "'report' to sum the tasks of a run directory (leave out to run)", true},
                   {"DIR", "with report: the run directory (--out of the runs)", true}};
  c.flags = {{"library", "DIR", "a skill library (appl library build); repeat for more tasks", "", false, true},
             {"segmentation", "FILE", "instead of --library: the reference planner skills of this segmentation.json",
              "", false},
             {"methods", "LIST", "comma-separated methods (" + Join(eval::Exp2MethodNames(), ", ") + ")", methods,
              false},
             {"suite", "NAME", "motion, task, composition or all", "all", false},
             {"case", "ID", "only this case (repeatable), e.g. task/red-to-pad", "", false, true},
             {"cases", "FILE", "read cases from this case file instead of the task's frozen cases", "", false},
             {"dp", "DIR", "with method dp: a policy package trained on a task's complete demonstrations (appl train, "
              "no --skill); repeat for more tasks", "", false, true},
             {"single-prior", "DIR", "with method single-prior: the same, trained with one full-task prior", "", false,
              true},
             {"standin", "DIR", "with method standin: the multi-task stand-in (appl train --standin); repeat for more "
              "tasks", "", false, true},
             {"seed", "N", "the policies' sampling seed and the views' labels", "0", false},
             {"max-requests", "N", "runtime tool requests per episode", "128", false},
             {"threads", "N", "LibTorch threads", DefaultThreads(), false},
             {"out", "DIR", "run directory (required to run; a rerun resumes it)", "", false}};
  for (auto& f : AgentBackendFlags(Exp2BackendUse(true))) c.flags.push_back(std::move(f));
  c.run = Run;
  return c;
}

}  // namespace appl::cli
