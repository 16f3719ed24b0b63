// appl render — a filmstrip PNG (and per-frame PNGs) of an episode.
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/strings.h"
#include "appl/data/demos.h"
#include "appl/sim/image.h"
#include "appl/sim/renderer.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/registry.h"
#include "appl/tasks/scene.h"
#include "common.h"

namespace appl::cli {
namespace {
namespace fs = std::filesystem;

constexpr const char* kManifest = "render.json";

// The states to draw and a scene to draw them in: read from a demonstration file, or
// recorded by running a single-skill expert, a long-horizon planner from a demonstration
// layout, or a long-horizon planner on an evaluation case.
struct Source {
  std::string task;
  nlohmann::json layout;
  std::vector<std::vector<double>> states;  // states[t] before action t, plus the final state
  std::string description;
  std::unique_ptr<tasks::Env> env;  // the scene

  const mjModel* model() const { return env->m(); }
  const mjData* Show(const std::vector<double>& state) {
    env->SetState(state);
    return env->d();
  }
};

Source FromDemos(const Args& args) {
  data::DemoReader reader(args.Get("demos"));
  const int k = static_cast<int>(args.GetInt("episode"));
  const data::DemoEpisode e = reader.Read(k);
  Source s;
  s.task = reader.info().task;
  s.layout = e.layout;
  for (int t = 0; t < e.steps(); ++t)
    s.states.emplace_back(e.states.Row(t), e.states.Row(t) + e.states.cols);
  s.states.push_back(e.final_state);
  s.description = reader.info().path + " episode " + std::to_string(k);
  s.env = reader.task().MakeEnv(e.layout);
  return s;
}

Source FromLongHorizon(const tasks::panda::LongHorizonTask& task, const Args& args) {
  Source s;
  s.task = task.name();
  tasks::EpisodeRecord rec;
  if (args.Has("case")) {
    const std::string id = args.Get("case");
    std::vector<tasks::panda::CaseSpec> cases = tasks::panda::GenerateCases(task);
    auto it = std::find_if(cases.begin(), cases.end(), [&](const auto& c) { return c.id == id; });
    if (it == cases.end()) {
      std::vector<std::string> ids;
      for (const auto& c : cases) ids.push_back(c.id);
      throw Error("--case '" + id + "': task '" + task.name() + "' has no such case (known: " + Join(ids, ", ") + ")");
    }
    s.layout = it->layout.ToJson();
    auto panda = std::make_unique<tasks::panda::PandaEnv>(task, it->layout);
    tasks::panda::PandaEnv& env = *panda;
    s.env = std::move(panda);
    tasks::panda::PrepareCase(env, *it);
    auto planner = task.MakePlanner(it->goal);
    // the case ends at first attainment of its goal: stop there
    planner->Reset(env);
    while (!tasks::panda::GoalHolds(env, it->goal) && env.step_count() < task.info().max_steps) {
      rec.states.push_back(env.GetState());
      env.Step(planner->Act(env));
    }
    rec.final_state = env.GetState();
    rec.success = tasks::panda::GoalHolds(env, it->goal);
    rec.success_step = rec.success ? env.step_count() : -1;
    s.description = "planner on " + task.name() + " case " + id;
  } else {
    const int64_t i = args.GetInt("index");
    APPL_CHECK(i >= 0 && i < 1000, "--index: expected an integer in [0, 999], got ", i);
    const auto layout = task.DemoLayouts(static_cast<int>(i) + 1).back();
    s.layout = layout.ToJson();
    s.env = std::make_unique<tasks::panda::PandaEnv>(task, layout);
    auto planner = task.MakePlanner();
    rec = tasks::RunEpisode(*s.env, *planner, tasks::DemoRecording());
    s.description = "planner on " + task.name() + " " + layout.id;
  }
  s.states = rec.states;
  s.states.push_back(rec.final_state);
  s.description += rec.success ? " (success at step " + std::to_string(rec.success_step) + ")" : " (no success)";
  return s;
}

Source FromExpert(const Args& args) {
  const tasks::Task& any = tasks::FindTask(args.Get("task"));
  if (any.suite() == tasks::Suite::kLongHorizon)
    return FromLongHorizon(static_cast<const tasks::panda::LongHorizonTask&>(any), args);
  APPL_CHECK(!args.Has("case"), "--case: task '", args.Get("task"), "' is a single-skill task; cases belong to the long-horizon suite");
  Source s;
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(args.Get("task"));
  s.task = task.name();
  const std::string split = args.Get("split");
  tasks::CheckSplitName(split);
  const auto layouts = task.Layouts(split);
  const int64_t i = args.GetInt("index");
  APPL_CHECK(i >= 0 && i < static_cast<int64_t>(layouts.size()), "--index: expected an integer in [0, ",
             layouts.size() - 1, "] for split '", split, "', got ", i);
  s.layout = layouts[i].ToJson();
  s.env = std::make_unique<tasks::SingleSkillEnv>(task, layouts[i]);
  auto expert = task.MakeExpert();
  const tasks::EpisodeRecord rec = tasks::RunEpisode(*s.env, *expert, tasks::DemoRecording());
  s.states = rec.states;
  s.states.push_back(rec.final_state);
  s.description = "expert on " + task.name() + " " + layouts[i].Id() +
                  (rec.success ? " (success at step " + std::to_string(rec.success_step) + ")"
                               : " (no success)");
  return s;
}

// Output goes to a sibling temporary directory that replaces --out only when complete.
// An existing --out is replaced only if it is a previous render (holds render.json).
void CheckOutDir(const fs::path& out) {
  std::error_code ec;
  if (!fs::exists(out, ec)) return;
  APPL_CHECK(fs::is_directory(out, ec) && fs::exists(out / kManifest, ec), "--out ", out.string(),
             " exists and is not an appl render directory (no ", kManifest,
             "); choose a new path");
}

int Run(const Args& args) {
  APPL_CHECK(args.Has("demos") != args.Has("task"),
             "give either --demos FILE (with --episode) or --task NAME (with --split, --index)");
  Source src = args.Has("demos") ? FromDemos(args) : FromExpert(args);
  const fs::path out = args.Get("out");
  CheckOutDir(out);
  const int width = static_cast<int>(args.GetInt("width"));
  const int height = static_cast<int>(args.GetInt("height"));
  const int frames = static_cast<int>(args.GetInt("frames"));
  APPL_CHECK(frames >= 1 && frames <= 64, "--frames: expected an integer in [1, 64], got ", frames);
  const std::vector<std::string> cameras = Split(args.Get("cameras"), ',');
  int every = 0;
  if (args.Has("every")) {
    every = static_cast<int>(args.GetInt("every"));
    APPL_CHECK(every >= 1, "--every: expected a positive integer, got ", every);
  }

  sim::Renderer renderer(src.model(), width, height);
  for (const auto& c : cameras) {
    APPL_CHECK(std::find(tasks::kCameraNames.begin(), tasks::kCameraNames.end(), c) !=
                   tasks::kCameraNames.end(),
               "--cameras: unknown camera '", c, "' (known: ", Join(tasks::kCameraNames, ", "), ")");
  }

  const fs::path tmp = out.string() + ".tmp-" + std::to_string(::getpid());
  fs::remove_all(tmp);
  fs::create_directories(tmp / "frames");
  struct Cleanup {
    fs::path p;
    bool keep = false;
    ~Cleanup() {
      std::error_code ec;
      if (!keep) fs::remove_all(p, ec);
    }
  } cleanup{tmp};

  const int last = static_cast<int>(src.states.size()) - 1;  // index of the final state
  std::vector<int> strip;
  for (int f = 0; f < frames; ++f)
    strip.push_back(frames == 1 ? last : static_cast<int>(std::lround(1.0 * f * last / (frames - 1))));
  std::vector<int> steps = strip;
  if (every > 0)
    for (int t = 0; t <= last; t += every) steps.push_back(t);
  std::sort(steps.begin(), steps.end());
  steps.erase(std::unique(steps.begin(), steps.end()), steps.end());

  ProgressBar bar("render", static_cast<int64_t>(steps.size() * cameras.size()));
  std::map<std::pair<int, std::string>, sim::Image> images;
  for (int t : steps) {
    const mjData* d = src.Show(src.states[t]);
    for (const auto& cam : cameras) {
      sim::Image im = renderer.Render(d, cam, "step " + std::to_string(t));
      char name[64];
      std::snprintf(name, sizeof(name), "%s_%04d.png", cam.c_str(), t);
      sim::WritePng(im, tmp / "frames" / name);
      images[{t, cam}] = std::move(im);
      bar.Tick();
    }
  }
  bar.Finish();
  std::vector<sim::Image> tiles;
  for (const auto& cam : cameras)
    for (int t : strip) tiles.push_back(images[{t, cam}]);
  sim::WritePng(sim::Tile(tiles, frames), tmp / "filmstrip.png");
  const nlohmann::json manifest = {{"source", src.description},
                                   {"task", src.task},
                                   {"layout", src.layout},
                                   {"cameras", cameras},
                                   {"width", width},
                                   {"height", height},
                                   {"filmstrip_steps", strip},
                                   {"frame_steps", steps}};
  WriteFileAtomic(tmp / kManifest, manifest.dump(2) + "\n");

  std::error_code ec;
  if (fs::exists(out, ec)) fs::remove_all(out);
  fs::rename(tmp, out, ec);
  APPL_CHECK(!ec, "cannot move the render to ", out.string(), ": ", ec.message());
  cleanup.keep = true;
  std::printf("wrote %s/filmstrip.png (%zu camera(s) x %d frames) and %zu frame PNGs for %s\n",
              out.string().c_str(), cameras.size(), frames, steps.size() * cameras.size(),
              src.description.c_str());
  return 0;
}

}  // namespace

Command MakeRenderCommand() {
  Command c;
  c.name = "render";
  c.summary = "render an episode to a filmstrip PNG and per-frame PNGs (headless, EGL)";
  c.description =
      "Draws an episode from a demonstration file (--demos, --episode) or from a fresh expert "
      "run (--task, --split, --index) with MuJoCo's renderer on Mesa's surfaceless EGL "
      "platform — no display needed.  Writes OUT/filmstrip.png (one row per camera, "
      "--frames evenly spaced steps from the first to the final state), OUT/frames/"
      "<camera>_<step>.png for every drawn step, and OUT/render.json.  OUT is replaced only "
      "when it is a previous render.";
  c.examples = {"appl render --demos runs/demos/drawer-open.h5 --episode 0 --out runs/render/drawer-open",
                "appl render --task door-open --split test --index 42 --cameras front,top --out /tmp/door",
                "appl render --task drawer-exchange --case motion/3 --out /tmp/drawer-exchange"};
  c.flags = {{"demos", "FILE", "demonstration file to draw from", "", false},
             {"episode", "K", "episode of --demos (0-based)", "0", false},
             {"task", "NAME", "draw a fresh expert episode of this task instead", "", false},
             {"split", "SPLIT", "split of the --task layout", "dev", false},
             {"index", "I", "index of the layout in --split (long-horizon: of the demonstration layouts)", "0", false},
             {"case", "ID", "long-horizon task: draw the planner on this evaluation case (see appl cases)", "", false},
             {"out", "DIR", "output directory", "", true},
             {"cameras", "LIST", "comma-separated cameras: front, top, side, corner", "front", false},
             {"frames", "N", "frames in the filmstrip", "8", false},
             {"every", "K", "also write a frame PNG every K steps", "", false},
             {"width", "PX", "frame width", "320", false},
             {"height", "PX", "frame height", "240", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
