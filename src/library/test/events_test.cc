// Event extraction: debouncing, what a task's description resolves to, and the events of
// a hand-made episode at exactly the steps it was written with.
#include <gtest/gtest.h>

#include <algorithm>

#include "appl/core/error.h"
#include "appl/library/events.h"
#include "appl/tasks/registry.h"
#include "recorded.h"
#include "synthetic.h"

namespace appl::library {
namespace {

const tasks::TaskSpec& Drawer() { return tasks::FindTask("drawer-exchange").spec(); }

TEST(EventsTest, DebounceBridgesShortRunsAndDatesChangesAtTheirStart) {
  EXPECT_EQ(Debounce({0, 0, 1, 1, 1, 0, 1, 1, 1, 1}, 3, 2), (std::vector<uint8_t>{0, 0, 1, 1, 1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(Debounce({0, 1, 1, 0, 0, 0}, 3, 2), (std::vector<uint8_t>{0, 0, 0, 0, 0, 0}));
  // A run that reaches the end switches however short it is (the episode ended so).
  EXPECT_EQ(Debounce({1, 1, 0, 0, 0, 1}, 2, 2), (std::vector<uint8_t>{1, 1, 0, 0, 0, 1}));
  EXPECT_TRUE(Debounce({}, 2, 2).empty());
}

TEST(EventsTest, SignalsComeFromTheTasksNamesAndKinds) {
  const TaskSignals s(Drawer());
  EXPECT_EQ(s.gripper_field, "gripper");
  EXPECT_EQ(s.gripper_column, 7);
  std::vector<std::string> objects;
  for (const auto& o : s.objects) objects.push_back(o.name);
  EXPECT_EQ(objects, (std::vector<std::string>{"handle", "red", "blue"}));
  EXPECT_EQ(s.objects[1].pos_offset, Drawer().schema.OffsetOf("red_pos"));
  EXPECT_EQ(s.objects[1].quat_offset, Drawer().schema.OffsetOf("red_quat"));
  EXPECT_EQ(s.objects[0].quat_offset, -1);  // the handle has a position, no orientation
  std::vector<std::string> moving;
  for (const auto& m : s.moving) moving.push_back(m.field);
  EXPECT_EQ(std::count(moving.begin(), moving.end(), "tcp_pos"), 0);   // the controlled body
  EXPECT_EQ(std::count(moving.begin(), moving.end(), "tcp_quat"), 0);
  EXPECT_EQ(std::count(moving.begin(), moving.end(), "red_quat"), 1);
  EXPECT_EQ(std::count(moving.begin(), moving.end(), "drawer_disp"), 1);  // an articulation (m)
  EXPECT_EQ(std::count(moving.begin(), moving.end(), "joint_pos"), 0);    // not one-dimensional
  for (int p : s.subgoals) EXPECT_EQ(Drawer().predicates[p].name.find("_grasped"), std::string::npos);
  EXPECT_EQ(s.ObjectOfPredicate(Drawer().PredicateIndex("red_grasped")), 1);
  EXPECT_EQ(s.ObjectOfPredicate(Drawer().PredicateIndex("red_on_pad")), -1);

  // The covered peg's cover angle is an articulation in rad.
  const TaskSignals peg(tasks::FindTask("covered-peg-assembly").spec());
  bool cover = false;
  for (const auto& m : peg.moving) cover = cover || (m.field == "cover_angle" && m.unit == "rad");
  EXPECT_TRUE(cover);
}

TEST(EventsTest, EventsOfAHandMadeEpisodeFallOnTheirSteps) {
  testing::SyntheticEpisode e(Drawer(), 60);
  e.Gripper(10, 30, 1)
      .Predicate("red_grasped", 12, 20)
      .Predicate("red_grasped", 21, 32)  // a one-step contact flicker at 20 is bridged
      .Move("red_pos", 14, 28, {0, 0, 0.04}, {0.1, 0, 0.04})
      .Predicate("red_on_pad", 34, 60)
      .Predicate("blue_on_pad", 45, 47)  // two steps: too short
      .Ramp("drawer_disp", 40, 50, 0, 0.1)
      .Predicate("success", 59, 60);     // true on the last row only: kept
  const DemoEvents ev = ExtractEvents(TaskSignals(Drawer()), e.episode());
  std::vector<std::string> got;
  for (const auto& x : ev.events) got.push_back(std::to_string(x.step) + " " + std::string(EventKindName(x.kind)) + " " + x.subject);
  const std::vector<std::string> want = {
      "10 gripper_close gripper",     "12 grasp_on red",
      "14 motion_onset red_pos",      "28 motion_offset red_pos",
      "30 gripper_open gripper",      "32 grasp_off red",
      "34 predicate_on red_on_pad",   "40 articulation_onset drawer_disp",
      "50 articulation_offset drawer_disp", "59 predicate_on success"};
  EXPECT_EQ(got, want);
  EXPECT_EQ(ev.steps, 60);
  EXPECT_EQ(ev.ToJson()["events"][0], (nlohmann::json{{"step", 10}, {"kind", "gripper_close"}, {"subject", "gripper"}}));
}

TEST(EventsTest, ThresholdsDecideWhatCountsAsMotion) {
  testing::SyntheticEpisode e(Drawer(), 40);
  // 0.005 m/s: below the default 0.01 m/s threshold.
  e.Move("blue_pos", 5, 25, {0, 0, 0}, {0.005, 0, 0});
  EXPECT_TRUE(ExtractEvents(TaskSignals(Drawer()), e.episode()).events.empty());
  EventOptions opt;
  opt.translation_speed = 0.001;
  const DemoEvents ev = ExtractEvents(TaskSignals(Drawer()), e.episode(), opt);
  ASSERT_EQ(ev.events.size(), 2u);
  EXPECT_EQ(ev.events[0].step, 5);
  EXPECT_EQ(ev.events[1].step, 25);
}

TEST(EventsTest, AnEpisodeWithoutPredicatesIsRefused) {
  testing::SyntheticEpisode e(Drawer(), 20, 3);
  e.episode().predicates = {};
  try {
    ExtractEvents(TaskSignals(Drawer()), e.episode());
    FAIL() << "expected appl::Error";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("demo_3: predicates have shape (0, 0)"), std::string::npos) << err.what();
  }
}

// ---- recorded demonstrations --------------------------------------------------------

// The first step at or after `from` of an event (kind, subject) in a demo, or -1.
int FirstStep(const DemoEvents& ev, EventKind kind, const std::string& subject, int from = 0) {
  for (const auto& e : ev.events)
    if (e.kind == kind && e.subject == subject && e.step >= from) return e.step;
  return -1;
}

// Drawer exchange as its planner demonstrates it: the handle is grasped and the drawer
// pulled open, the red block taken from the drawer to the pad, the blue block from the
// table into the drawer.  The events must show exactly that order in all 12 demos.
TEST(EventsRecordedTest, DrawerExchangeDemosShowTheirGraspsMotionsAndSubGoalsInOrder) {
  const data::DemoReader reader(testing::RecordedDemos("drawer-exchange").string());
  const TaskSignals sig(reader.task().spec());
  ASSERT_EQ(reader.info().num_demos, 12);
  for (int k = 0; k < reader.info().num_demos; ++k) {
    const data::DemoEpisode ep = reader.Read(k);
    const DemoEvents ev = ExtractEvents(sig, ep);
    SCOPED_TRACE("demo_" + std::to_string(k));
    ASSERT_EQ(ev.steps, ep.steps());
    for (size_t i = 1; i < ev.events.size(); ++i) EXPECT_LE(ev.events[i - 1].step, ev.events[i].step);
    // Contact only ever begins while the gripper command closes.
    for (const auto& e : ev.events)
      if (e.kind == EventKind::kGraspOn) EXPECT_TRUE(ev.closing[e.step]) << e.subject << " at " << e.step;
    const int handle = FirstStep(ev, EventKind::kGraspOn, "handle");
    const int red = FirstStep(ev, EventKind::kGraspOn, "red");
    const int blue = FirstStep(ev, EventKind::kGraspOn, "blue");
    ASSERT_GE(handle, 0);
    EXPECT_LT(handle, red);
    EXPECT_LT(red, blue);
    EXPECT_LE(FirstStep(ev, EventKind::kGripperClose, "gripper"), handle);
    // The drawer moves while its handle is held, and opens before the red block is taken.
    const int drawer = FirstStep(ev, EventKind::kArticulationOnset, "drawer_disp");
    EXPECT_GT(drawer, handle);
    EXPECT_LT(drawer, FirstStep(ev, EventKind::kGraspOff, "handle"));
    const int opened = FirstStep(ev, EventKind::kPredicateOn, "drawer_open");
    EXPECT_GT(opened, drawer);
    EXPECT_LT(opened, red);
    // The red block rides out with the drawer, then moves again once it is held; the
    // blue block rests on the table until it is held.  Each reaches its goal after its
    // release.
    EXPECT_LT(FirstStep(ev, EventKind::kMotionOnset, "red_pos"), red);
    const int red_moves = FirstStep(ev, EventKind::kMotionOnset, "red_pos", red);
    EXPECT_GE(red_moves, red);
    EXPECT_LT(red_moves, FirstStep(ev, EventKind::kGraspOff, "red"));
    EXPECT_GE(FirstStep(ev, EventKind::kMotionOnset, "blue_pos"), blue);
    EXPECT_GT(FirstStep(ev, EventKind::kPredicateOn, "red_on_pad"), FirstStep(ev, EventKind::kGraspOff, "red") - 1);
    EXPECT_GT(FirstStep(ev, EventKind::kPredicateOn, "blue_in_drawer"), blue);
    // The episode ends with the task done; nothing the tracker follows is the TCP.
    EXPECT_TRUE(ev.predicates[reader.task().spec().PredicateIndex("success")].back());
    EXPECT_EQ(FirstStep(ev, EventKind::kMotionOnset, "tcp_pos"), -1);
  }
}

}  // namespace
}  // namespace appl::library
