// appl library segment|check|verify — the skill library's construction (Exp. 2): the
// segmentation session by the embedded backend, the submission checker every backend
// passes, and a skill policy's verification from the demonstrated entry states.
#include <cstdio>
#include <filesystem>
#include <optional>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/exec/policy.h"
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
  const std::string demos = args.Get("demos");
  std::vector<library::DemoEvents> events;
  const library::Segmentation seg = library::SegmentDemoFile(demos, args.Get("task"), opt, &events);
  const std::filesystem::path out = args.Get("out");
  nlohmann::json ev = nlohmann::json::array();
  for (const auto& e : events) ev.push_back(e.ToJson());
  const nlohmann::json sub = seg.ToJson();
  library::WriteSegmentation(out / "segmentation.json", sub, library::ContextOfDemoFile(demos));
  WriteFileAtomic(out / "events.json", nlohmann::json({{"task", seg.task},
                                                       {"demos_sha256", seg.demos_sha256},
                                                       {"settings", opt.events.ToJson()},
                                                       {"demos", ev}})
                                               .dump(1) +
                                           "\n");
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

int Verify(const Args& args) {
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
  std::optional<ProgressBar> bar;
  if (!args.Has("quiet")) opt.progress = &bar.emplace("verify " + skill, static_cast<int64_t>(seg.at("demos").size()));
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
  throw Error("appl library: unknown action '" + action + "' (known: segment, check, verify)");
}

}  // namespace

Command MakeLibraryCommand() {
  Command c;
  c.name = "library";
  c.summary = "build the skill library: segment demonstrations into skills, check a segmentation, verify a skill policy";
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
      "--out (VERIFICATION.json).  The rules and the formats are in docs/library.md and docs/formats.md.";
  c.examples = {"appl demos --task drawer-exchange --n 12 --out runs/demos/drawer-exchange.h5",
                "appl library segment --task drawer-exchange --demos runs/demos/drawer-exchange.h5 --out runs/library/drawer-exchange",
                "appl library check --demos runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json",
                "appl library verify --demos runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json --skill red_to_pad --policy p/ --out p/VERIFICATION.json"};
  c.positionals = {{"ACTION", "segment, check or verify"}};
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
             {"seed", "N", "verify: the policy's sampling seed", "0", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
