// appl library segment|check|verify — the skill library's construction (Exp. 2): the
// segmentation session by the embedded backend, the submission checker every backend
// passes, and a skill policy's verification from the demonstrated entry states.
#include <cstdio>
#include <filesystem>
#include <optional>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/strings.h"
#include "appl/exec/policy.h"
#include "appl/library/library.h"
#include "appl/library/segmenter.h"
#include "appl/library/skill_data.h"
#include "appl/library/verify.h"
#include "common.h"

namespace appl::cli {
namespace {

int Segment(const Args& args) {
  APPL_CHECK(args.Has("task"), "appl library segment: --task is required");
  APPL_CHECK(args.Has("demos"), "appl library segment: --demos is required (a file from appl demos)");
  APPL_CHECK(args.Has("out"), "appl library segment: --out is required (the directory to write)");
  library::SegmenterOptions opt;
  opt.overlap_fraction = args.GetDouble("overlap");
  const std::filesystem::path out = args.Get("out");
  const nlohmann::json sub = library::SegmentToDirectory(args.Get("demos"), args.Get("task"), opt, out);
  std::printf("%s", library::SummaryTable(sub).c_str());
  LogInfo("wrote ", (out / "segmentation.json").string(), " and events.json");
  return 0;
}

int Check(const Args& args) {
  APPL_CHECK(args.Has("demos"), "appl library check: --demos is required (the file the submission segments)");
  APPL_CHECK(args.Has("segmentation"), "appl library check: --segmentation is required (a segmentation.json)");
  const std::string path = args.Get("segmentation");
  nlohmann::json sub;
  try {
    sub = nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::parse_error& e) {
    throw Error("--segmentation: '" + path + "' is not valid JSON: " + e.what());
  }
  library::RequireValidSegmentation(sub, library::ContextOfDemoFile(args.Get("demos")), path);
  std::printf("%s: valid\n%s", path.c_str(), library::SummaryTable(sub).c_str());
  return 0;
}

int Build(const Args& args) {
  for (const char* f : {"task", "demos", "out"}) APPL_CHECK(args.Has(f), "appl library build: --", f, " is required");
  library::LibraryBuildOptions o;
  o.task = args.Get("task");
  o.demos = args.Get("demos");
  o.out = args.Get("out");
  o.preset = args.Get("preset");
  o.recipe_overrides = args.GetAll("set");
  o.priors = Split(args.Get("priors"), ',');
  o.threads = args.Get("threads") == "auto" ? 0 : ThreadsFlag(args);
  o.progress = !args.Has("quiet");
  o.created_by = "appl library build --task " + o.task + " --demos " + o.demos.string() + " --preset " + o.preset;
  const library::LibraryBuildSummary s = library::BuildLibrary(o);
  std::printf("%s", library::LoadLibrary(o.out).Table().c_str());
  if (!s.up_to_date)
    std::printf("built in %.0f s: %d policies trained, %d verified in this run\n", s.seconds, s.trained, s.verified);
  return 0;
}

// The library's directory: the positional DIR, or --library.
std::string LibraryDir(const Args& args, const char* action) {
  if (args.Has("DIR")) return args.Get("DIR");
  APPL_CHECK(args.Has("library"), "appl library ", action, ": the library directory is required (DIR)");
  return args.Get("library");
}

int Show(const Args& args) {
  const library::Library lib = library::LoadLibrary(LibraryDir(args, "show"));
  std::printf("%s", lib.Table().c_str());
  if (args.Has("json")) std::printf("%s\n", lib.catalogue.dump(1).c_str());
  return 0;
}

// verify DIR: the frozen library's hashes, then every policy's recorded verification
// rerun and compared run by run.
int VerifyLibrary(const Args& args) {
  const std::string dir = LibraryDir(args, "verify");
  const library::Library lib = library::LoadLibrary(dir);
  std::printf("%s: every file matches the catalogue (%zu policies)\n", dir.c_str(), lib.policies.size());
  if (!args.Has("rerun")) return 0;
  const nlohmann::json seg = library::ReadSegmentationFile(std::filesystem::path(dir) / "segmentation.json");
  APPL_CHECK(args.Has("demos"), "appl library verify DIR --rerun: --demos is required (the library's demonstrations)");
  library::RequireValidSegmentation(seg, library::ContextOfDemoFile(args.Get("demos")), dir + "/segmentation.json");
  const data::DemoReader reader(args.Get("demos"));
  int differing = 0;
  for (const auto& p : lib.policies) {
    const library::Verification recorded = library::VerificationFromJson(
        nlohmann::json::parse(ReadFile(p.dir / "VERIFICATION.json")));
    const auto callable = exec::LoadPackagePolicy(p.dir, p.name, 0);
    const library::Verification now = library::VerifySkill(reader, seg, p.skill, *callable, recorded.args, {});
    nlohmann::json a = now.ToJson(), b = recorded.ToJson();
    a.erase("package_sha256");
    b.erase("package_sha256");
    const bool same = a == b;
    differing += same ? 0 : 1;
    std::printf("  %-32s %d/%zu passed  %s\n", p.name.c_str(), now.passed(), now.runs.size(),
                same ? "reproduces the recorded verification" : "DIFFERS from the recorded verification");
  }
  APPL_CHECK(differing == 0, differing, " of ", lib.policies.size(), " verifications did not reproduce");
  return 0;
}

int Verify(const Args& args) {
  if (!args.Has("policy")) return VerifyLibrary(args);
  for (const char* f : {"demos", "segmentation", "skill", "policy"})
    APPL_CHECK(args.Has(f), "appl library verify: --", f, " is required");
  const std::string seg_path = args.Get("segmentation");
  const nlohmann::json seg = library::ReadSegmentationFile(seg_path);
  library::RequireValidSegmentation(seg, library::ContextOfDemoFile(args.Get("demos")), seg_path);
  nlohmann::json call_args = nlohmann::json::object();
  if (args.Has("args")) {
    try {
      call_args = nlohmann::json::parse(args.Get("args"));
    } catch (const nlohmann::json::parse_error& e) {
      throw Error("--args '" + args.Get("args") + "': not valid JSON: " + e.what());
    }
    APPL_CHECK(call_args.is_object(), "--args '", args.Get("args"), "': must be a JSON object");
  }
  const data::DemoReader reader(args.Get("demos"));
  const std::string skill = args.Get("skill");
  const auto policy = exec::LoadPackagePolicy(args.Get("policy"), skill, static_cast<uint64_t>(args.GetInt("seed")));
  library::VerifyOptions opt;
  opt.duration_factor = args.GetDouble("duration-factor");
  if (args.Has("first")) {
    opt.n_demos = static_cast<int>(args.GetInt("first"));
    APPL_CHECK(opt.n_demos >= 1 && opt.n_demos <= static_cast<int>(seg.at("demos").size()), "--first ",
               opt.n_demos, ": expected a count in [1, ", seg.at("demos").size(), "] (the segmentation's demonstrations)");
  }
  if (args.Has("trace")) opt.trace_dir = args.Get("trace");
  std::optional<ProgressBar> bar;
  const int64_t n_runs = opt.n_demos > 0 ? opt.n_demos : static_cast<int64_t>(seg.at("demos").size());
  if (!args.Has("quiet")) opt.progress = &bar.emplace("verify " + skill, n_runs);
  const library::Verification v = library::VerifySkill(reader, seg, skill, *policy, call_args, opt);
  if (bar) bar->Finish();
  if (args.Has("out")) {
    library::WriteVerification(args.Get("out"), v);
    LogInfo("wrote ", args.Get("out"));
  }
  std::printf("%s", v.Table().c_str());
  return 0;
}

int Run(const Args& args) {
  const std::string action = args.Get("ACTION");
  if (action == "segment") return Segment(args);
  if (action == "check") return Check(args);
  if (action == "verify") return Verify(args);
  if (action == "build") return Build(args);
  if (action == "show") return Show(args);
  throw Error("appl library: unknown action '" + action + "' (known: segment, check, build, show, verify)");
}

}  // namespace

Command MakeLibraryCommand() {
  Command c;
  c.name = "library";
  c.summary = "the skill library: segment demonstrations, check a segmentation, build, show and verify a library";
  c.description =
      "segment --task T --demos F --out DIR: the segmentation session with the embedded (deterministic, offline) "
      "backend.  Reads the long-horizon demonstrations of F (appl demos), extracts events per demonstration "
      "(gripper command open/close, grasp predicates on/off, object motion and rotation onset/offset, articulation "
      "motion, sub-goal predicate changes), groups them into skills by responsibility (one per grasp-manipulate-"
      "release cycle, split where the held object is reoriented), and writes DIR/segmentation.json (skills with "
      "entry/exit cues and handoffs; per demonstration each skill's core and supervised range, overlapping at every "
      "handoff) and DIR/events.json; prints a summary table.  The submission is checked before it is written.  "
      "check --demos F --segmentation FILE: checks any backend's segmentation.json against F (every trajectory "
      "covered, ranges in bounds and ordered, names unique and lower_snake_case, overlap at every handoff without "
      "swallowing a neighbour, every demo has every skill); exit code 1 listing every broken rule.  "
      "verify --demos F --segmentation FILE --skill NAME --policy DIR: from the entry state of the skill's core in "
      "every demonstration, reached by replaying its stored commands exactly, runs the policy package DIR (appl "
      "train --skill) for --duration-factor times the core's length with --args, scores the skill's exit "
      "criterion on the final state (a transient pass is reported and does not count), prints a table and writes "
      "--out (VERIFICATION.json).  build --task T --demos F --out DIR: the whole construction with the embedded "
      "backend — segmentation, one policy per skill and prior (--priors: B0, the plain state history, and "
      "designed, the embedded prior designer's A1 tcp-relative, A2 object-frame and A3 destination-frame "
      "programs, each passing the interface check) trained with --preset on the skill's segments, its interface files (HANDOFF.json, VERIFICATION.json, "
      "USAGE.md beside the package's PRIOR.md, SUPPORT.json, args.schema.json), each package frozen, and "
      "DIR/catalogue.json with every file's SHA-256; a rerun reuses every finished step whose inputs are unchanged "
      "and resumes an interrupted training.  show DIR: the catalogue as a table (--json: the document).  verify DIR: "
      "checks every file against the catalogue; --rerun --demos F reruns each policy's verification and compares it "
      "run by run with the recorded one.  The rules and the formats are in docs/library.md and docs/formats.md.";
  c.examples = {"appl demos --task drawer-exchange --n 12 --out runs/demos/drawer-exchange.h5",
                "appl library segment --task drawer-exchange --demos runs/demos/drawer-exchange.h5 --out runs/library/drawer-exchange",
                "appl library check --demos runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json",
                "appl library verify --demos runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json --skill red_to_pad --policy p/ --out p/VERIFICATION.json",
                "appl library build --task drawer-exchange --demos runs/demos/drawer-exchange.h5 --out runs/library/drawer-exchange",
                "appl library show runs/library/drawer-exchange",
                "appl library verify runs/library/drawer-exchange --rerun --demos runs/demos/drawer-exchange.h5"};
  c.positionals = {{"ACTION", "segment, check, build, show or verify"},
                   {"DIR", "show, verify: the library directory (appl library build --out)", true}};
  c.flags = {{"task", "NAME", "segment: the long-horizon task of the demonstrations", "", false},
             {"demos", "FILE", "the demonstration file (appl demos)", "", false},
             {"out", "PATH", "segment: directory for segmentation.json and events.json; verify: the VERIFICATION.json to write",
              "", false},
             {"overlap", "FRACTION", "segment: share of each neighbour's core a skill's range takes, in (0, 1)", "0.25",
              false},
             {"segmentation", "FILE", "check, verify: the segmentation.json of --demos", "", false},
             {"skill", "NAME", "verify: the skill of the segmentation the policy performs", "", false},
             {"policy", "DIR", "verify: the policy package (appl train --skill)", "", false},
             {"args", "JSON", "verify: the policy's call arguments, a JSON object", "{}", false},
             {"duration-factor", "X", "verify: steps the policy gets, as a multiple of the core's length", "1.5", false},
             {"seed", "N", "verify: the policy's sampling seed", "0", false},
             {"first", "N", "verify: only the segmentation's first N demonstrations", "", false},
             {"trace", "DIR", "verify: write one CSV per run there (trace-demoNN.csv: per step the policy's, the realized and the demonstrated action, metrics, predicates)", "", false},
             {"preset", "NAME", "build: recipe preset of every policy (exp2-cpu: the paper's widths, 6,000 updates, DDPM-sampled; exp2-quick: quick's widths and 3,000 updates, too small for grasping; exp2-skill: the paper's)", "exp2-cpu", false},
             {"set", "KEY=VALUE", "build: override a recipe field, e.g. updates=1500", "", false, true},
             {"priors", "LIST", "build: comma-separated priors per skill (B0, designed)", "B0,designed", false},
             {"threads", "N", "build: intra-op threads (auto: one per hardware thread)", DefaultThreads(), false},
             {"library", "DIR", "show, verify: the library directory (instead of DIR)", "", false},
             {"rerun", "", "verify DIR: rerun every policy's verification and compare", "", false},
             {"json", "", "show: print the catalogue document too", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
