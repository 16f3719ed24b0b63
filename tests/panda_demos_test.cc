// The long-horizon demonstrations end to end, per task: the planner records the 12
// demonstrations of the seeded demonstration layouts (as `appl demos --task T --n 12`),
// the file replays bit-exactly from its joint commands, and every episode also succeeds
// when its reached TCP poses are replayed through the shared IK with the posture set of
// all 12 (as a policy acts), without simulator warnings.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <thread>

#include "appl/core/parallel.h"
#include "appl/data/demos.h"
#include "appl/data/replay.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"

namespace appl {
namespace {
namespace fs = std::filesystem;
namespace panda = tasks::panda;

int Threads() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency())); }

class PandaTwelveDemosTest : public ::testing::TestWithParam<std::string> {};

TEST_P(PandaTwelveDemosTest, TwelveDemosReplayExactlyAndThroughTheIk) {
  const panda::LongHorizonTask& task = panda::FindLongHorizonTask(GetParam());
  constexpr int kDemos = 12;
  const auto layouts = task.DemoLayouts(kDemos);
  std::vector<tasks::EpisodeRecord> records(kDemos);
  ParallelFor(kDemos, Threads(), [&](int i) {
    panda::PandaEnv env(task, layouts[i]);
    auto planner = task.MakePlanner();
    tasks::RunOptions opt;
    opt.record_states = true;
    records[i] = tasks::RunEpisode(env, *planner, opt);
  });
  for (const auto& r : records) {
    ASSERT_TRUE(r.success) << r.layout_id;
    EXPECT_EQ(r.warnings, 0) << r.layout_id;
  }
  const fs::path file = fs::temp_directory_path() / ("appl_panda_demos_" + task.name() + ".h5");
  data::WriteDemos(file, task, records, "panda_demos_test");

  const data::DemoReader reader(file);
  ASSERT_EQ(reader.info().num_demos, kDemos);
  std::vector<data::DemoEpisode> episodes;
  for (int k = 0; k < kDemos; ++k) episodes.push_back(reader.Read(k));
  const panda::PostureSet postures = data::DemoPostures(episodes, 5);
  std::vector<data::ReplayResult> exact(kDemos);
  std::vector<data::IkReplayResult> ik(kDemos);
  ParallelFor(kDemos, Threads(), [&](int k) {
    exact[k] = data::Replay(task, episodes[k]);
    ik[k] = data::ReplayThroughIk(task, episodes[k], postures);
  });
  for (int k = 0; k < kDemos; ++k) {
    EXPECT_TRUE(exact[k].exact()) << "demo_" << k << ": max state dev " << exact[k].max_state_dev;
    EXPECT_TRUE(ik[k].success()) << "demo_" << k << " failed through the IK";
    EXPECT_EQ(ik[k].warnings, 0) << "demo_" << k;
    // The joints need not match the stored ones: the posture set of all twelve episodes
    // may resolve the redundant degree of freedom differently (pour-and-return's tilted
    // cup: up to 1.2 rad on one joint) while the TCP follows the same poses.
    RecordProperty("demo_" + std::to_string(k) + "_success_step", ik[k].success_step);
  }
  fs::remove(file);
}

INSTANTIATE_TEST_SUITE_P(Tasks, PandaTwelveDemosTest, ::testing::ValuesIn(panda::LongHorizonTaskNames()),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

}  // namespace
}  // namespace appl
