// appl library segment|check — the skill library's construction (Exp. 2): the segmentation
// session by the embedded backend, and the submission checker every backend passes.
#include <cstdio>
#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/library/segmenter.h"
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

int Run(const Args& args) {
  const std::string action = args.Get("ACTION");
  if (action == "segment") return Segment(args);
  if (action == "check") return Check(args);
  throw Error("appl library: unknown action '" + action + "' (known: segment, check)");
}

}  // namespace

Command MakeLibraryCommand() {
  Command c;
  c.name = "library";
  c.summary = "build the skill library: segment demonstrations into skills, check a segmentation";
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
      "swallowing a neighbour, every demo has every skill); exit code 1 listing every broken rule.  The rules and "
      "the format are in docs/library.md and docs/formats.md.";
  c.examples = {"appl demos --task drawer-exchange --n 12 --out runs/demos/drawer-exchange.h5",
                "appl library segment --task drawer-exchange --demos runs/demos/drawer-exchange.h5 --out runs/library/drawer-exchange",
                "appl library check --demos runs/demos/drawer-exchange.h5 --segmentation runs/library/drawer-exchange/segmentation.json"};
  c.positionals = {{"ACTION", "segment or check"}};
  c.flags = {{"task", "NAME", "segment: the long-horizon task of the demonstrations", "", false},
             {"demos", "FILE", "the demonstration file (appl demos)", "", false},
             {"out", "DIR", "segment: directory for segmentation.json and events.json", "", false},
             {"overlap", "FRACTION", "segment: share of each neighbour's core a skill's range takes, in (0, 1)", "0.25",
              false},
             {"segmentation", "FILE", "check: the segmentation.json to check", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
