#include "appl/data/demos.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "appl/core/atomic_file.h"

#include "appl/data/replay.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::data {
namespace {
namespace fs = std::filesystem;

fs::path Tmp(const std::string& name) { return fs::temp_directory_path() / ("appl_demos_" + name); }

const tasks::SingleSkillTask& T() { return tasks::FindSingleSkillTask("pick-place-wall"); }

std::vector<tasks::EpisodeRecord> Record(int n) {
  std::vector<tasks::EpisodeRecord> out;
  const auto layouts = T().Layouts("demo");
  for (int i = 0; i < n; ++i) {
    tasks::SingleSkillEnv env(T(), layouts[i]);
    auto expert = T().MakeExpert();
    out.push_back(tasks::RunEpisode(env, *expert, tasks::DemoRecording()));
  }
  return out;
}

class DemosTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { episodes_ = new std::vector<tasks::EpisodeRecord>(Record(3)); }
  static void TearDownTestSuite() { delete episodes_; }
  static std::vector<tasks::EpisodeRecord>* episodes_;
};
std::vector<tasks::EpisodeRecord>* DemosTest::episodes_ = nullptr;

TEST_F(DemosTest, RoundTripIsBitExact) {
  const fs::path p = Tmp("roundtrip.h5");
  WriteDemos(p, T(), *episodes_, "demos_test");
  DemoReader r(p);
  EXPECT_EQ(r.info().task, "pick-place-wall");
  EXPECT_EQ(r.info().num_demos, 3);
  EXPECT_EQ(r.info().schema, T().info().schema);
  EXPECT_EQ(r.info().masks, (std::vector<std::string>{"D2"}));
  int64_t total = 0;
  for (int k = 0; k < 3; ++k) {
    const auto& want = (*episodes_)[k];
    const DemoEpisode e = r.Read(k);
    total += e.steps();
    ASSERT_EQ(e.steps(), want.steps);
    EXPECT_EQ(e.success_step, want.success_step);
    EXPECT_EQ(tasks::Layout::FromJson(e.layout).factors, tasks::Layout::FromJson(want.layout).factors);
    EXPECT_EQ(tasks::Layout::FromJson(e.layout).seed, tasks::Layout::FromJson(want.layout).seed);
    EXPECT_EQ(e.scene_sha256, want.scene_hash);
    for (int t = 0; t < e.steps(); ++t) {
      ASSERT_EQ(std::vector<double>(e.obs.Row(t), e.obs.Row(t) + e.obs.cols), want.obs[t]);
      ASSERT_EQ(std::vector<double>(e.states.Row(t), e.states.Row(t) + e.states.cols),
                want.states[t]);
      for (int i = 0; i < 4; ++i) ASSERT_EQ(e.actions.Row(t)[i], want.actions[t][i]);
    }
    EXPECT_EQ(e.final_state, want.final_state);
  }
  EXPECT_EQ(r.info().total_samples, total);
}

TEST_F(DemosTest, TheSameEpisodesWriteTheSameBytes) {
  // No modification times in the file: its SHA-256 names its content (segmentations and
  // libraries record it), so writing the same episodes again must give the same bytes.
  const fs::path a = Tmp("bytes_a.h5"), b = Tmp("bytes_b.h5");
  WriteDemos(a, T(), *episodes_, "demos_test");
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // a later second, were times stored
  WriteDemos(b, T(), *episodes_, "demos_test");
  EXPECT_EQ(ReadFile(a), ReadFile(b));
  fs::remove(a);
  fs::remove(b);
}

TEST_F(DemosTest, ReplayIsExact) {
  const fs::path p = Tmp("replay.h5");
  WriteDemos(p, T(), *episodes_, "demos_test");
  DemoReader r(p);
  for (int k = 0; k < r.info().num_demos; ++k) {
    const ReplayResult res = Replay(r.task(), r.Read(k));
    EXPECT_TRUE(res.exact()) << "episode " << k << " state dev " << res.max_state_dev;
    EXPECT_EQ(res.max_state_dev, 0.0);
    EXPECT_EQ(res.success_step, res.stored_success_step);
  }
}

TEST_F(DemosTest, ReplayDetectsTamperedActions) {
  const fs::path p = Tmp("tampered.h5");
  auto eps = *episodes_;
  eps[0].commands[5][0] += 0.5;  // stored states no longer follow from the actions
  WriteDemos(p, T(), eps, "demos_test");
  DemoReader r(p);
  const ReplayResult res = Replay(r.task(), r.Read(0));
  EXPECT_FALSE(res.exact());
  EXPECT_GT(res.max_state_dev, 0.0);
  EXPECT_EQ(res.first_deviating_step, 6);
}

TEST_F(DemosTest, UnsuccessfulEpisodeIsRefusedAndNoFileIsLeft) {
  const fs::path p = Tmp("refused.h5");
  fs::remove(p);
  auto eps = *episodes_;
  eps[1].success = false;
  APPL_EXPECT_THROWS_MESSAGE(WriteDemos(p, T(), eps, "t"), Error,
                             "episode 1 (layout demo/HH/01) is unsuccessful");
  EXPECT_FALSE(fs::exists(p));
  for (const auto& entry : fs::directory_iterator(p.parent_path()))
    EXPECT_EQ(entry.path().filename().string().find("appl_demos_refused.h5.tmp"), std::string::npos);
}

TEST_F(DemosTest, WrongFilesGiveClearErrors) {
  APPL_EXPECT_THROWS_MESSAGE(DemoReader(Tmp("absent.h5")), Error, "does not exist");
  // an HDF5 file that is not ours
  const fs::path other = Tmp("other.h5");
  {
    h5::File f = h5::File::Create(other);
    f.root().CreateGroup("data").SetAttr("total", int64_t{0});
    f.Close();
  }
  APPL_EXPECT_THROWS_MESSAGE(DemoReader{other}, Error, "is not an APPL demonstration file");
  // a truncated demonstration file
  const fs::path good = Tmp("good.h5");
  WriteDemos(good, T(), *episodes_, "t");
  const fs::path cut = Tmp("cut.h5");
  fs::copy_file(good, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, fs::file_size(good) / 2);
  EXPECT_THROW(
      {
        DemoReader r(cut);
        for (int k = 0; k < r.info().num_demos; ++k) r.Read(k);
      },
      Error);
  DemoReader r(good);
  APPL_EXPECT_THROWS_MESSAGE(r.Read(3), Error, "episode 3 is out of range");
}

TEST_F(DemosTest, SchemaMismatchIsRejected) {
  const fs::path p = Tmp("schema.h5");
  {
    h5::File f = h5::File::Create(p);
    const h5::Group data = f.root().CreateGroup("data");
    data.SetAttr("appl_format", kDemoFormat);
    data.SetAttr("appl_version", static_cast<int64_t>(kDemoFormatVersion));
    data.SetAttr("suite", kSingleSkillSuite);
    data.SetAttr("task", "pick-place-wall");
    ObservationSchema wrong("pick-place-wall", {{"hand_pos", 3, FieldKind::kPoint, "world", "m", "x"}});
    data.SetAttr("schema", wrong.ToJson().dump());
    f.Close();
  }
  APPL_EXPECT_THROWS_MESSAGE(DemoReader{p}, Error,
                             "differs from this build's schema (stored D = 3, expected D = 45)");
}

}  // namespace
}  // namespace appl::data

#include "appl/tasks/episode.h"
#include "appl/tasks/panda/env.h"

namespace appl::data {
namespace {

TEST(PandaDemosTest, LongHorizonRoundTripAndExactReplay) {
  const auto& task = tasks::panda::FindLongHorizonTask("drawer-exchange");
  std::vector<tasks::EpisodeRecord> eps;
  for (const auto& layout : task.DemoLayouts(2)) {
    tasks::panda::PandaEnv env(task, layout);
    auto planner = task.MakePlanner();
    tasks::RunOptions opt;
    opt.record_states = true;
    eps.push_back(tasks::RunEpisode(env, *planner, opt));
    ASSERT_TRUE(eps.back().success);
  }
  const fs::path p = Tmp("panda.h5");
  WriteDemos(p, task, eps, "demos_test");
  DemoReader r(p);
  EXPECT_TRUE(r.long_horizon());
  EXPECT_EQ(r.info().suite, kLongHorizonSuite);
  EXPECT_EQ(r.info().action_names.size(), 10u);
  APPL_EXPECT_THROWS_MESSAGE(r.single_skill_task(), Error,
                             "holds demonstrations of the long-horizon task 'drawer-exchange'");
  for (int k = 0; k < 2; ++k) {
    const DemoEpisode e = r.Read(k);
    ASSERT_EQ(e.steps(), eps[k].steps);
    EXPECT_EQ(e.layout_id, eps[k].layout_id);
    EXPECT_EQ(tasks::panda::PandaLayout::FromJson(e.layout).offsets,
              tasks::panda::PandaLayout::FromJson(eps[k].layout).offsets);
    EXPECT_EQ(e.extra.at("joint_commands").cols, 8);
    EXPECT_EQ(e.extra.at("tcp_targets").cols, 10);
    // actions are the reached TCP poses; joint commands the IK's output
    for (int i = 0; i < 10; ++i) EXPECT_EQ(e.actions.Row(7)[i], eps[k].realized[7][i]);
    for (int i = 0; i < 7; ++i) EXPECT_EQ(e.extra.at("joint_commands").Row(7)[i], eps[k].commands[7][i]);
    const ReplayResult res = Replay(r, e);
    EXPECT_TRUE(res.exact()) << "episode " << k << " state dev " << res.max_state_dev;
    EXPECT_EQ(res.success_step, eps[k].success_step);
  }
  // an episode recorded without states is refused
  auto no_states = eps;
  no_states[0].states.clear();
  APPL_EXPECT_THROWS_MESSAGE(WriteDemos(Tmp("panda_bad.h5"), task, no_states, "t"), Error,
                             "was run without recording per-step rows and states");
}

}  // namespace
}  // namespace appl::data
