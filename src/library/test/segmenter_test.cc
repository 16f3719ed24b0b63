// The embedded segmenter: on hand-made episodes (exact handoffs, names, a reorientation
// split, a merged regrasp, disagreeing demos refused) and on demonstrations recorded by
// two tasks' planners (one skill sequence over all 12, coverage, overlap at every
// handoff, byte-identical output for the same file).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/library/segmenter.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "recorded.h"
#include "synthetic.h"

namespace appl::library {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const tasks::TaskSpec& Spec(const std::string& task) { return tasks::FindTask(task).spec(); }

SubmissionContext ContextOf(const std::string& task, const std::vector<data::DemoEpisode>& eps) {
  SubmissionContext c;
  c.spec = &Spec(task);
  for (const auto& e : eps) c.demo_steps.push_back(e.steps());
  return c;
}

std::vector<std::string> Names(const Segmentation& s) {
  std::vector<std::string> out;
  for (const auto& k : s.skills) out.push_back(k.name);
  return out;
}

// Open the drawer by its handle, then carry the red block to the pad; demo j is shifted
// by j steps.  `regrasp`: the red block is let go and taken again midway.
data::DemoEpisode DrawerThenRed(int j, bool regrasp = false, bool red = true) {
  testing::SyntheticEpisode e(Spec("drawer-exchange"), 200, j);
  e.Gripper(20 + j, 70 + j, 1)
      .Predicate("handle_grasped", 22 + j, 71 + j)
      .Ramp("drawer_disp", 25 + j, 65 + j, 0, 0.29)
      .Predicate("drawer_closed", 0, 26 + j)
      .Predicate("drawer_open", 60 + j, 200);
  if (!red) return e.episode();
  if (regrasp) {
    e.Gripper(100 + j, 120 + j, 1).Gripper(125 + j, 150 + j, 1);
    e.Predicate("red_grasped", 102 + j, 121 + j).Predicate("red_grasped", 127 + j, 152 + j);
  } else {
    e.Gripper(100 + j, 150 + j, 1).Predicate("red_grasped", 102 + j, 152 + j);
  }
  e.Move("red_pos", 105 + j, 148 + j, {0.24, 0, 0.04}, {-0.06, 0.24, 0.02})
      .Predicate("red_in_drawer", 0, 106 + j)
      .Predicate("red_on_pad", 154 + j, 200);
  return e.episode();
}

TEST(SegmenterTest, OneSkillPerGraspCycleWithHandoffWhereTheAchievedPredicatesHold) {
  std::vector<data::DemoEpisode> eps;
  for (int j = 0; j < 3; ++j) eps.push_back(DrawerThenRed(j));
  const Segmentation s = SegmentEpisodes(Spec("drawer-exchange"), eps);
  ASSERT_EQ(Names(s), (std::vector<std::string>{"drawer_open", "red_to_pad"}));
  EXPECT_EQ(s.skills[0].grasped, "handle");
  EXPECT_EQ(s.skills[0].criterion, (std::vector<std::string>{"drawer_open"}));
  EXPECT_EQ(s.skills[0].handoff_event, "release");
  EXPECT_EQ(s.skills[1].handoff_event, "end");
  EXPECT_EQ(s.skills[1].criterion, (std::vector<std::string>{"red_on_pad"}));
  // drawer_open holds from 60 + j: 60..62 steps into the skill.
  EXPECT_EQ(s.skills[0].criterion_steps, std::make_pair(60, 62));
  EXPECT_NE(std::count(s.skills[0].entry.holds.begin(), s.skills[0].entry.holds.end(), "drawer_closed"), 0);
  EXPECT_DOUBLE_EQ(s.skills[0].exit.metrics.at("drawer_disp").second, 0.29);
  for (int j = 0; j < 3; ++j) {
    const auto& r = s.demos[j].ranges;
    // drawer_open already holds when the handle is let go (row 71 + j): the handoff is
    // the next step.
    EXPECT_EQ(r[0].core_start, 0);
    EXPECT_EQ(r[0].core_stop, 72 + j);
    EXPECT_EQ(r[1].core_start, 72 + j);
    EXPECT_EQ(r[1].core_stop, 200);
    // A quarter of the neighbour's core on each side of the handoff.
    EXPECT_EQ(r[1].start, 72 + j - static_cast<int>(std::lround(0.25 * (72 + j))));
    EXPECT_EQ(r[0].stop, 72 + j + static_cast<int>(std::lround(0.25 * (128 - j))));
  }
  EXPECT_TRUE(CheckSegmentation(s.ToJson(), ContextOf("drawer-exchange", eps)).empty());
  EXPECT_NE(s.skills[0].description.find("`drawer_disp` goes from 0.000 to 0.290 m"), std::string::npos)
      << s.skills[0].description;
  EXPECT_NE(s.skills[1].description.find("Moves `red_pos`"), std::string::npos) << s.skills[1].description;
}

TEST(SegmenterTest, ARegraspOfTheSameObjectIsMergedToTheSequenceTheOthersAgreeOn) {
  std::vector<data::DemoEpisode> eps;
  for (int j = 0; j < 3; ++j) eps.push_back(DrawerThenRed(j, j == 1));
  const Segmentation s = SegmentEpisodes(Spec("drawer-exchange"), eps);
  ASSERT_EQ(Names(s), (std::vector<std::string>{"drawer_open", "red_to_pad"}));
  EXPECT_EQ(s.demos[1].ranges[1].core_start, 73);
  EXPECT_TRUE(CheckSegmentation(s.ToJson(), ContextOf("drawer-exchange", eps)).empty());
}

TEST(SegmenterTest, DemonstrationsThatDisagreeAreRefusedNamingTheDemo) {
  std::vector<data::DemoEpisode> eps;
  for (int j = 0; j < 3; ++j) eps.push_back(DrawerThenRed(j));
  eps.push_back(DrawerThenRed(3, false, false));
  try {
    SegmentEpisodes(Spec("drawer-exchange"), eps);
    FAIL() << "expected appl::Error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("demo_3 (demo/3): its pieces (handle:transfer) differ from those 3 of 4 demonstrations agree on "
                     "(handle:transfer, red:transfer)"),
              std::string::npos)
        << m;
  }
}

// Open the cover, then take the peg, turn it upright in the hand and insert it (held to
// the end, as the task's success allows).
data::DemoEpisode CoverThenPeg(int j) {
  testing::SyntheticEpisode e(Spec("covered-peg-assembly"), 300 + j, j);
  e.Gripper(20, 80, 1)
      .Predicate("handle_grasped", 22, 81)
      .Ramp("cover_angle", 25, 75, 0, 1.8)
      .Predicate("cover_closed", 0, 27)
      .Predicate("cover_open", 70, 300 + j)
      .Gripper(110, 300 + j, 1)
      .Predicate("peg_grasped", 112, 300 + j)
      .Predicate("peg_in_hand", 120, 270)
      .Move("peg_pos", 115, 160, {-0.06, 0.23, 0.01}, {-0.04, -0.03, 0.2})
      .Turn("peg_quat", 170 + j, 210 + j, M_PI / 2)
      .Predicate("peg_upright", 205 + j, 300 + j)
      .Predicate("peg_staged", 240, 270)
      .Predicate("peg_inserted", 280 + j, 300 + j)
      .Predicate("success", 280 + j, 300 + j);
  return e.episode();
}

TEST(SegmenterTest, AReorientationOfTheHeldObjectSplitsItsGraspCycle) {
  std::vector<data::DemoEpisode> eps;
  for (int j = 0; j < 3; ++j) eps.push_back(CoverThenPeg(j));
  const Segmentation s = SegmentEpisodes(Spec("covered-peg-assembly"), eps);
  ASSERT_EQ(Names(s), (std::vector<std::string>{"cover_open", "peg_in_hand", "peg_upright", "peg_inserted"}));
  std::vector<std::string> events;
  for (const auto& k : s.skills) events.push_back(k.handoff_event);
  EXPECT_EQ(events, (std::vector<std::string>{"release", "reorientation_onset", "reorientation_offset", "end"}));
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(s.demos[j].ranges[2].core_start, 170 + j);
    EXPECT_EQ(s.demos[j].ranges[2].core_stop, 210 + j);
  }
  EXPECT_NE(s.skills[2].description.find("turns it in the hand (90° of turning"), std::string::npos) << s.skills[2].description;
  EXPECT_TRUE(CheckSegmentation(s.ToJson(), ContextOf("covered-peg-assembly", eps)).empty());
}

TEST(SegmenterTest, BadOptionsAreRefused) {
  SegmenterOptions o;
  o.overlap_fraction = 1.0;
  EXPECT_THROW(o.Validate(), Error);
  o = SegmenterOptions();
  o.min_skill_steps = 1;
  EXPECT_THROW(o.Validate(), Error);
}

// The embedded segmenter reads everything from the task's description: no source file of
// the module spells a long-horizon task's name, or a predicate or field name that only
// some of the tasks have.
TEST(SegmenterTest, NoTaskSpecificNameAppearsInTheModulesCode) {
  std::map<std::string, int> tasks_with;  // quoted name -> how many tasks have it
  const auto names = tasks::TaskNames(tasks::Suite::kLongHorizon);
  for (const auto& t : names) {
    const tasks::TaskSpec& s = Spec(t);
    std::set<std::string> own = {t};
    std::string snake = t;
    std::replace(snake.begin(), snake.end(), '-', '_');
    own.insert(snake);
    for (const auto& p : s.predicates) own.insert(p.name);
    for (const auto& m : s.metrics) own.insert(m.name);
    for (const auto& f : s.schema.fields()) own.insert(f.name);
    for (const auto& n : own) ++tasks_with[n];
  }
  ASSERT_EQ(names.size(), 5u);
  std::vector<fs::path> files;
  for (const char* dir : {"src/library", "include/appl/library"})
    for (const auto& e : fs::directory_iterator(fs::path(APPL_SOURCE_DIR) / dir))
      if (e.is_regular_file()) files.push_back(e.path());
  ASSERT_GE(files.size(), 8u);
  for (const auto& f : files) {
    const std::string text = ReadFile(f);
    for (const auto& [name, count] : tasks_with)
      if (count < static_cast<int>(names.size()))
        EXPECT_EQ(text.find("\"" + name + "\""), std::string::npos) << f.filename() << " names \"" << name << "\"";
  }
}

// ---- recorded demonstrations --------------------------------------------------------

struct RecordedCase {
  std::string task;
  std::vector<std::string> skills;
};

class SegmenterRecordedTest : public ::testing::TestWithParam<RecordedCase> {};

TEST_P(SegmenterRecordedTest, TwelveDemosShareOneSkillSequenceCoveredWithOverlapAndTheOutputIsDeterministic) {
  const RecordedCase& c = GetParam();
  const fs::path file = testing::RecordedDemos(c.task);
  const fs::path dir = fs::temp_directory_path() / ("appl_library_out_" + c.task + "_" + std::to_string(::getpid()));
  const SubmissionContext ctx = ContextOfDemoFile(file.string());
  const Segmentation s = SegmentDemoFile(file.string(), c.task);
  EXPECT_EQ(Names(s), c.skills);
  const json doc = s.ToJson();
  for (const auto& v : CheckSegmentation(doc, ctx)) ADD_FAILURE() << v.ToString();
  ASSERT_EQ(s.demos.size(), 12u);
  for (const auto& d : s.demos) {
    ASSERT_EQ(d.ranges.size(), c.skills.size());
    EXPECT_EQ(d.ranges.front().core_start, 0);
    EXPECT_EQ(d.ranges.back().core_stop, d.steps);
    for (size_t k = 0; k + 1 < d.ranges.size(); ++k) {
      const SkillRange &a = d.ranges[k], &b = d.ranges[k + 1];
      EXPECT_EQ(a.core_stop, b.core_start);
      // Substantial overlap on both sides: at least the configured minimum.
      EXPECT_GE(a.stop - a.core_stop, SegmenterOptions().min_overlap_steps) << d.layout_id << " skill " << k;
      EXPECT_GE(b.core_start - b.start, SegmenterOptions().min_overlap_steps) << d.layout_id << " skill " << k;
    }
  }
  for (const auto& k : s.skills) {
    EXPECT_FALSE(k.criterion.empty()) << k.name << " achieves nothing";
    // Every skill's exit criterion is measured to hold at its exit in every demo.
    for (const auto& p : k.criterion)
      EXPECT_NE(std::count(k.exit.holds.begin(), k.exit.holds.end(), p), 0) << k.name << ": " << p;
  }
  EXPECT_NE(std::count(s.skills.back().criterion.begin(), s.skills.back().criterion.end(), "success"), 0);

  // The same file gives byte-identical output.
  WriteSegmentation(dir / "a.json", doc, ctx);
  WriteSegmentation(dir / "b.json", SegmentDemoFile(file.string(), c.task).ToJson(), ctx);
  EXPECT_EQ(ReadFile(dir / "a.json"), ReadFile(dir / "b.json"));
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Tasks, SegmenterRecordedTest,
                         ::testing::Values(RecordedCase{"drawer-exchange", {"drawer_open", "red_to_pad", "blue_to_drawer"}},
                                           RecordedCase{"buffer-exchange",
                                                        {"red_to_buffer", "blue_to_red_region", "red_to_blue_region"}}),
                         [](const auto& info) {
                           std::string n = info.param.task;
                           for (char& ch : n)
                             if (ch == '-') ch = '_';
                           return n;
                         });

}  // namespace
}  // namespace appl::library
