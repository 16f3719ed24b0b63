// appl replay — re-simulate stored demonstrations and report the deviation.
#include <cstdio>

#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/data/replay.h"
#include "common.h"

namespace appl::cli {
namespace {

constexpr int kExitDeviates = 3;

int Run(const Args& args) {
  data::DemoReader reader(args.Get("demos"));
  std::vector<int> episodes;
  if (args.Has("episode")) {
    const int64_t k = args.GetInt("episode");
    reader.Read(static_cast<int>(k));  // range check with a clear message
    episodes.push_back(static_cast<int>(k));
  } else {
    for (int k = 0; k < reader.info().num_demos; ++k) episodes.push_back(k);
  }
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
      "status 3 when any episode deviates or its scene changed.";
  c.examples = {"appl replay --demos runs/demos/drawer-open.h5"};
  c.flags = {{"demos", "FILE", "demonstration file written by appl demos", "", true},
             {"episode", "K", "replay only episode K (0-based)", "", false},
             {"threads", "N", "worker threads (auto: one per hardware thread)", DefaultThreads(), false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
