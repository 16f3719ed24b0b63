// appl replay — re-simulate stored demonstrations and report the deviation.
#include <algorithm>
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/data/replay.h"
#include "common.h"

namespace appl::cli {
namespace {

constexpr int kExitDeviates = 3;

// --through-ik: every episode's reached TCP poses through the shared IK, with the posture
// set of all episodes in the file (as a policy trained on them acts).
int RunThroughIk(const Args& args, const data::DemoReader& reader, const std::vector<int>& episodes) {
  std::vector<data::DemoEpisode> all;
  for (int k = 0; k < reader.info().num_demos; ++k) all.push_back(reader.Read(k));
  const auto postures = data::DemoPostures(all, static_cast<int>(args.GetInt("posture-stride")));
  std::vector<data::IkReplayResult> results(episodes.size());
  ProgressBar bar("IK replay", static_cast<int64_t>(episodes.size()));
  ParallelFor(static_cast<int>(episodes.size()), ThreadsFlag(args), [&](int i) {
    results[i] = data::ReplayThroughIk(reader.long_horizon_task(), all[episodes[i]], postures);
    bar.Tick();
  });
  bar.Finish();
  int failed = 0, warnings = 0;
  double worst = 0;
  for (const auto& r : results) {
    std::printf("demo_%-3d steps %4d  success step %5d (stored %d)  max joint dev %.4f rad  "
                "IK misses %d  warnings %d%s\n",
                r.episode, r.steps, r.success_step, r.stored_success_step, r.max_joint_dev, r.ik_not_converged,
                r.warnings, r.success() && r.warnings == 0 ? "" : "  FAILED");
    failed += r.success() && r.warnings == 0 ? 0 : 1;
    warnings += r.warnings;
    worst = std::max(worst, r.max_joint_dev);
  }
  std::printf("%s: %zu episode(s) through the IK, %zu succeeded, max joint deviation %.4f rad, %d warnings\n",
              reader.info().path.c_str(), results.size(), results.size() - failed, worst, warnings);
  return failed == 0 ? 0 : kExitDeviates;
}

int Run(const Args& args) {
  data::DemoReader reader(args.Get("demos"));
  if (args.Has("through-ik"))
    APPL_CHECK(reader.long_horizon(), "--through-ik: '", reader.info().path,
               "' holds single-skill demonstrations; only long-horizon (Panda) episodes act through the IK");
  std::vector<int> episodes;
  if (args.Has("episode")) {
    const int64_t k = args.GetInt("episode");
    reader.Read(static_cast<int>(k));  // range check with a clear message
    episodes.push_back(static_cast<int>(k));
  } else {
    for (int k = 0; k < reader.info().num_demos; ++k) episodes.push_back(k);
  }
  if (args.Has("through-ik")) return RunThroughIk(args, reader, episodes);
  std::vector<data::ReplayResult> results(episodes.size());
  ProgressBar bar("replay", static_cast<int64_t>(episodes.size()));
  // HDF5 reads stay on this thread; the re-simulation runs in parallel.
  std::vector<data::DemoEpisode> loaded;
  for (int k : episodes) loaded.push_back(reader.Read(k));
  ParallelFor(static_cast<int>(episodes.size()), ThreadsFlag(args), [&](int i) {
    results[i] = data::Replay(reader, loaded[i]);
    bar.Tick();
  });
  bar.Finish();
  double worst = 0;
  int inexact = 0;
  for (const auto& r : results) {
    std::printf("demo_%-3d steps %4d  max state dev %-10g  max obs dev %-10g  success step %d "
                "(stored %d)%s%s\n",
                r.episode, r.steps, r.max_state_dev, r.max_obs_dev, r.success_step,
                r.stored_success_step, r.scene_matches ? "" : "  SCENE CHANGED",
                r.exact() ? "" : "  DEVIATES");
    worst = std::max(worst, r.max_state_dev);
    inexact += r.exact() ? 0 : 1;
  }
  std::printf("%s: %zu episode(s), max state deviation %g, %d not exact\n",
              reader.info().path.c_str(), results.size(), worst, inexact);
  return inexact == 0 ? 0 : kExitDeviates;
}

}  // namespace

Command MakeReplayCommand() {
  Command c;
  c.name = "replay";
  c.summary = "re-simulate stored actions and report the maximum state deviation";
  c.description =
      "Rebuilds each episode's scene from its stored layout, restores the stored initial "
      "simulator state and applies the stored actions.  Prints, per episode, the largest "
      "absolute difference between re-simulated and stored states and observations.  On the "
      "build that recorded the file every deviation is exactly 0; the command exits with "
      "status 3 when any episode deviates or its scene changed.  With --through-ik (long-horizon "
      "files) each episode is instead replayed as a policy acts: the TCP poses its joint "
      "commands reached go through the shared IK, biased toward the postures of all the "
      "file's episodes; the episode must still succeed without simulator warnings (exit 3 "
      "otherwise).";
  c.examples = {"appl replay --demos runs/demos/drawer-open.h5",
                "appl replay --demos runs/demos/drawer-exchange.h5 --through-ik"};
  c.flags = {{"demos", "FILE", "demonstration file written by appl demos", "", true},
             {"episode", "K", "replay only episode K (0-based)", "", false},
             {"through-ik", "", "long-horizon: replay the reached TCP poses through the shared IK", "", false},
             {"posture-stride", "N", "--through-ik: posture set from every N-th stored joint command", "5", false},
             {"threads", "N", "worker threads (auto: one per hardware thread)", DefaultThreads(), false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
