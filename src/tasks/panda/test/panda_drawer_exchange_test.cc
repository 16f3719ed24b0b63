// drawer-exchange: geometry of the initial state, the sub-goal predicates and metrics on
// hand-made states, the goal-conditioned planner on demonstration layouts, prefix goals,
// mid-task starts and compositions, goals it rejects, and IK replay of its targets.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "appl/core/rng.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::tasks::panda {
namespace {

const LongHorizonTask& T() { return FindLongHorizonTask("drawer-exchange"); }

PandaLayout Seeded(int i) {
  return T().SampleLayout(DeriveSeed("drawer-exchange/test", i), "test/" + std::to_string(i));
}

// Hand-made state: drawer at `disp`, the blocks' centres at `red` / `blue` (unrotated),
// everything at rest.
void Arrange(PandaEnv& env, double disp, const Eigen::Vector3d& red, const Eigen::Vector3d& blue) {
  std::vector<double> s = env.GetState();
  const int nq = env.m()->nq;
  for (int i = 0; i < env.m()->nv; ++i) s[1 + nq + i] = 0.0;
  s[1 + env.model().JointQposAdr("drawer_slide")] = disp;
  auto place = [&](const char* joint, const Eigen::Vector3d& p) {
    const int adr = 1 + env.model().JointQposAdr(joint);
    const double pose[7] = {p.x(), p.y(), p.z(), 1, 0, 0, 0};
    std::copy(pose, pose + 7, s.begin() + adr);
  };
  place("red_free", red);
  place("blue_free", blue);
  env.SetState(s);
}

// Tray centre (block resting on the floor) for drawer displacement `disp`.
Eigen::Vector3d InTray(double disp, double dx = 0, double dy = 0) {
  return {0.112 - disp + 0.136 + dx, dy, 0.036};
}

TEST(PandaDrawerExchangeTest, StartsClosedWithTheRedBlockInside) {
  const PandaLayout l = Seeded(0);
  PandaEnv env(T(), l);
  EXPECT_EQ(env.settle_warnings(), 0);
  EXPECT_TRUE(env.Predicate("drawer_closed"));
  EXPECT_TRUE(env.Predicate("red_in_drawer"));
  for (const char* p : {"drawer_open", "handle_grasped", "red_grasped", "blue_grasped",
                        "blue_in_drawer", "red_on_pad", "blue_on_pad", "red_lifted", "blue_lifted",
                        "success"}) {
    EXPECT_FALSE(env.Predicate(p)) << p;
  }
  // blocks where the layout put them, resting (red on the tray floor, blue on the table)
  const Eigen::Vector3d red = env.FieldVec3("red_pos"), blue = env.FieldVec3("blue_pos");
  EXPECT_LT((red - Eigen::Vector3d(0.242 + l.offsets[0], l.offsets[1], 0.036)).norm(), 5e-4);
  const Eigen::Vector3d blue0(-0.06 + l.offsets[2], -0.24 + l.offsets[3], 0.02);
  EXPECT_LT((blue - blue0).norm(), 5e-4);
  EXPECT_NEAR(env.Metric("drawer_disp"), 0.0, 1e-4);
  EXPECT_NEAR(env.Metric("red_lift"), 0.0, 1e-12);
  EXPECT_LT((env.FieldVec3("pad_pos") - Eigen::Vector3d(-0.06, 0.24, 0)).norm(), 1e-12);
  EXPECT_LT((env.FieldVec3("handle_pos") - Eigen::Vector3d(0.07, 0, 0.06)).norm(), 1e-4);
  // nothing moves while the robot holds still for 5 s (no sinking on the tray floor)
  for (int i = 0; i < 100; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
  EXPECT_LT((env.FieldVec3("red_pos") - red).norm(), 1e-4);
  EXPECT_LT((env.FieldVec3("blue_pos") - blue).norm(), 1e-4);
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PandaDrawerExchangeTest, PredicatesAndMetricsOnHandMadeStates) {
  PandaEnv env(T(), T().NominalLayout());
  const Eigen::Vector3d pad(-0.06, 0.24, 0.02);
  // the goal arrangement
  Arrange(env, 0.28, pad + Eigen::Vector3d(0.01, -0.02, 0), InTray(0.28, 0.03, -0.02));
  EXPECT_TRUE(env.Predicate("drawer_open"));
  EXPECT_TRUE(env.Predicate("red_on_pad"));
  EXPECT_TRUE(env.Predicate("blue_in_drawer"));
  EXPECT_FALSE(env.Predicate("red_in_drawer"));
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.success_step(), 0);
  EXPECT_NEAR(env.Metric("drawer_disp"), 0.28, 1e-12);
  EXPECT_NEAR(env.Metric("red_pad_dist"), std::hypot(0.01, 0.02), 1e-9);
  EXPECT_NEAR(env.Metric("blue_tray_dist"), std::hypot(0.03, 0.02), 1e-9);
  const Eigen::Vector3d tray(0.112 - 0.28 + 0.136, 0, 0.016);
  EXPECT_LT((env.FieldVec3("drawer_tray_pos") - tray).norm(), 1e-9);
  // and it stays so (drawer held by its friction, blocks at rest)
  for (int i = 0; i < 20; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.warning_count(), 0);
  // each part of the goal matters
  Arrange(env, 0.25, pad, InTray(0.25));
  EXPECT_FALSE(env.Predicate("drawer_open"));
  EXPECT_TRUE(env.Predicate("blue_in_drawer"));
  EXPECT_FALSE(env.success());
  Arrange(env, 0.28, pad + Eigen::Vector3d(0.05, 0, 0), InTray(0.28));
  EXPECT_FALSE(env.Predicate("red_on_pad"));  // centre 5 cm off the pad centre: beyond 4.5
  EXPECT_FALSE(env.success());
  Arrange(env, 0.28, pad + Eigen::Vector3d(0, 0, 0.05), InTray(0.28));
  EXPECT_FALSE(env.Predicate("red_on_pad"));  // above the pad, not on it
  Arrange(env, 0.28, pad, InTray(0.28, 0.13, 0));
  EXPECT_FALSE(env.Predicate("blue_in_drawer"));  // footprint over the back wall
  Arrange(env, 0.28, pad, Eigen::Vector3d(-0.06, -0.24, 0.02));
  EXPECT_FALSE(env.Predicate("blue_in_drawer"));
  EXPECT_FALSE(env.success());
  // the tray moves with the drawer: a block inside a closed drawer is still in the drawer
  Arrange(env, 0.0, InTray(0.0), InTray(0.0, 0.06, 0));
  EXPECT_TRUE(env.Predicate("red_in_drawer"));
  EXPECT_TRUE(env.Predicate("blue_in_drawer"));
  EXPECT_TRUE(env.Predicate("drawer_closed"));
}

TEST(PandaDrawerExchangeTest, PlannerSolvesDemonstrationLayouts) {
  int solved = 0;
  const auto layouts = T().DemoLayouts(8);
  for (const PandaLayout& l : layouts) {
    PandaEnv env(T(), l);
    auto planner = T().MakePlanner();
    RunOptions run;
    run.record = false;
    const EpisodeRecord rec = RunEpisode(env, *planner, run);
    EXPECT_TRUE(rec.success) << l.id;
    EXPECT_EQ(rec.warnings, 0) << l.id << ": " << env.warning_summary();
    EXPECT_EQ(rec.inexact_steps, 0) << l.id;
    EXPECT_LT(rec.success_step, 600) << l.id;  // measured: 486-491
    solved += rec.success;
  }
  EXPECT_EQ(solved, static_cast<int>(layouts.size()));
}

TEST(PandaDrawerExchangeTest, HeldBlocksDoNotSlipInTheGrasp) {
  PandaEnv env(T(), Seeded(3));
  auto planner = T().MakePlanner();
  planner->Reset(env);
  // block centre in the TCP frame while it is carried (grasped and lifted > 2 cm)
  double slip[2] = {0, 0};
  bool carried[2] = {false, false};
  Eigen::Vector3d held[2];
  bool lifted[2] = {false, false};
  while (!env.done()) {
    env.Step(planner->Act(env));
    lifted[0] = lifted[0] || env.Predicate("red_lifted");
    lifted[1] = lifted[1] || env.Predicate("blue_lifted");
    const Eigen::Matrix3d r = env.arm().TcpRot(env.d());
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    for (int b = 0; b < 2; ++b) {
      const char* name = b == 0 ? "red" : "blue";
      const bool up = env.Predicate(b == 0 ? "red_grasped" : "blue_grasped") &&
                      env.Metric(b == 0 ? "red_lift" : "blue_lift") > 0.02;
      const Eigen::Vector3d pos = env.FieldVec3(std::string(name) + "_pos");
      const Eigen::Vector3d in_tcp = r.transpose() * (pos - tcp);
      if (up && !carried[b]) held[b] = in_tcp;
      if (up) slip[b] = std::max(slip[b], (in_tcp - held[b]).norm());
      carried[b] = carried[b] || up;
    }
  }
  ASSERT_TRUE(env.success());
  EXPECT_TRUE(carried[0] && carried[1]);
  EXPECT_TRUE(lifted[0] && lifted[1]);
  EXPECT_LT(slip[0], 2e-3);
  EXPECT_LT(slip[1], 2e-3);
}

TEST(PandaDrawerExchangeTest, ReplayingThePlannersTcpTargetsThroughTheIkSucceeds) {
  const auto layouts = T().DemoLayouts(8);
  for (int i : {1, 7}) {
    const PandaLayout& l = layouts[i];
    PandaEnv env(T(), l);
    auto planner = T().MakePlanner();
    const EpisodeRecord rec = RunEpisode(env, *planner);
    ASSERT_TRUE(rec.success) << l.id;
    // the commanded targets, replayed: the same episode, bit for bit
    ActionReplay targets(rec.actions);
    const EpisodeRecord again = RunEpisode(env, targets);
    EXPECT_TRUE(again.success);
    EXPECT_EQ(again.success_step, rec.success_step);
    EXPECT_EQ(0, std::memcmp(again.final_state.data(), rec.final_state.data(),
                             sizeof(double) * rec.final_state.size()));
    // the TCP poses the joint commands reach, replayed through the IK with the recorded
    // joint commands as its posture set (how demonstrations are replayed)
    PandaEnv fresh(T(), l);
    fresh.set_postures(PostureSet(JointTargets(rec.commands)));
    ActionReplay reached(rec.realized);
    const EpisodeRecord rep = RunEpisode(fresh, reached);
    EXPECT_TRUE(rep.success) << l.id;
    EXPECT_EQ(rep.warnings, 0);
    EXPECT_LT(std::abs(rep.success_step - rec.success_step), 10);
  }
}

TEST(PandaDrawerExchangeTest, LiftedNeedsAGraspAndHeight) {
  PandaEnv env(T(), T().NominalLayout());
  // a block in the air but not held is not lifted
  Arrange(env, 0.0, Eigen::Vector3d(-0.06, 0.0, 0.15), Eigen::Vector3d(-0.06, -0.24, 0.15));
  EXPECT_FALSE(env.Predicate("red_lifted"));
  EXPECT_FALSE(env.Predicate("blue_lifted"));
  // held and carried: lifted above 0.10 m only
  auto planner = T().MakePlanner({"drawer_open", "red_lifted"});
  env.Reset();
  planner->Reset(env);
  bool grasped_low = false;
  while (!env.Predicate("red_lifted") && env.step_count() < 1000) {
    env.Step(planner->Act(env));
    if (env.Predicate("red_grasped") && env.FieldVec3("red_pos").z() < 0.09) grasped_low = true;
  }
  EXPECT_TRUE(grasped_low);
  ASSERT_TRUE(env.Predicate("red_lifted"));
  EXPECT_GT(env.FieldVec3("red_pos").z(), 0.10);
  EXPECT_TRUE(env.Predicate("red_grasped"));
  EXPECT_TRUE(env.Predicate("red_in_drawer") == false);
}

TEST(PandaDrawerExchangeTest, PlannerRejectsGoalsItCannotPursue) {
  EXPECT_NO_THROW(T().MakePlanner({"drawer_closed", "red_in_drawer", "blue_in_drawer"}));
  EXPECT_NO_THROW(T().MakePlanner({"blue_on_pad"}));
  EXPECT_NO_THROW(T().MakePlanner({"handle_grasped", "drawer_open"}));
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"drawer_opened"}), Error,
                             "has no predicate 'drawer_opened'");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({}), Error, "needs at least one predicate");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"drawer_open", "drawer_closed"}), Error,
                             "cannot be open and closed at once");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"red_on_pad", "red_in_drawer"}), Error,
                             "'red_on_pad' and 'red_in_drawer' want the red block on the pad and "
                             "in the drawer");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"success", "blue_on_pad"}), Error,
                             "want the blue block in the drawer and on the pad");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"red_lifted", "blue_grasped"}), Error,
                             "holds one thing at a time");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"handle_grasped", "red_grasped"}), Error,
                             "holds one thing at a time");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"drawer_closed", "blue_lifted"}), Error,
                             "no block can be held when it is closed");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"red_on_pad", "blue_on_pad"}), Error,
                             "one block on the pad");
}

TEST(PandaDrawerExchangeTest, PlannerStopsPursuingOnceThePrefixGoalHolds) {
  const PandaLayout l = T().DemoLayouts(1)[0];
  PandaEnv env(T(), l);
  const Eigen::Vector3d blue0 = env.FieldVec3("blue_pos");
  auto planner = T().MakePlanner({"drawer_open", "red_on_pad"});
  planner->Reset(env);
  while (!(env.Predicate("drawer_open") && env.Predicate("red_on_pad")) && env.step_count() < 1000)
    env.Step(planner->Act(env));
  ASSERT_TRUE(env.Predicate("red_on_pad"));
  const int reached = env.step_count();
  // it keeps holding: the goal stays, the blue block is never touched
  for (int i = 0; i < 60; ++i) env.Step(planner->Act(env));
  EXPECT_TRUE(env.Predicate("drawer_open"));
  EXPECT_TRUE(env.Predicate("red_on_pad"));
  EXPECT_LT((env.FieldVec3("blue_pos") - blue0).norm(), 1e-4);
  EXPECT_LT(reached, 400);
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PandaDrawerExchangeTest, PlannerPicksUpABlockLostDuringTheCarry) {
  PandaEnv env(T(), T().DemoLayouts(1)[0]);
  auto planner = T().MakePlanner();
  planner->Reset(env);
  int dropped_at = -1, regrasped_at = -1;
  while (!env.success() && env.step_count() < 1500) {
    env.Step(planner->Act(env));
    if (dropped_at < 0 && env.Predicate("red_lifted") && env.FieldVec3("red_pos").z() > 0.14) {
      // the carried red block suddenly lies on the table elsewhere (beside the pad)
      std::vector<double> s = env.GetState();
      const int adr = 1 + env.model().JointQposAdr("red_free");
      const double pose[7] = {-0.16, 0.25, 0.02, 1, 0, 0, 0};
      std::copy(pose, pose + 7, s.begin() + adr);
      env.SetState(s);  // restarts the step counter
      dropped_at = 0;
    }
    if (dropped_at >= 0 && regrasped_at < 0 && env.Predicate("red_lifted"))
      regrasped_at = env.step_count();
  }
  ASSERT_GE(dropped_at, 0);
  EXPECT_GT(regrasped_at, 0);
  EXPECT_TRUE(env.success()) << "after " << env.step_count() << " steps";
  EXPECT_LT(env.step_count(), 600);  // measured: 368 after the drop
  EXPECT_EQ(env.warning_count(), 0);
}

// Mid-task starts and new compositions: a sample of the frozen cases (appl planner runs
// them all).
TEST(PandaDrawerExchangeTest, PlannerSolvesTaskLevelAndCompositionCases) {
  const auto task_cases = CasesOf(T(), "task");
  const auto comp_cases = CasesOf(T(), "composition");
  ASSERT_EQ(task_cases.size(), 8u);
  ASSERT_EQ(comp_cases.size(), 4u);
  auto find = [](const std::vector<CaseSpec>& cases, const std::string& id) {
    for (const auto& c : cases)
      if (c.id == id) return c;
    ADD_FAILURE() << "no case " << id;
    return cases.front();
  };
  for (const auto& c :
       {find(task_cases, "task/resume-red-lifted"), find(task_cases, "task/red-to-pad-lift-blue"),
        find(comp_cases, "composition/store-blue-keep-red-close"),
        find(comp_cases, "composition/both-in-open-drawer")}) {
    PandaEnv env(T(), c.layout);
    PrepareCase(env, c);
    EXPECT_FALSE(GoalHolds(env, c.goal)) << c.id;
    const Eigen::Vector3d red0 = env.FieldVec3("red_pos");
    auto planner = T().MakePlanner(c.goal);
    planner->Reset(env);
    bool red_left_drawer = false;
    while (!GoalHolds(env, c.goal) && env.step_count() < 2500) {
      env.Step(planner->Act(env));
      red_left_drawer = red_left_drawer || !env.Predicate("red_in_drawer");
    }
    EXPECT_TRUE(GoalHolds(env, c.goal)) << c.id << " after " << env.step_count() << " steps";
    EXPECT_EQ(env.warning_count(), 0) << c.id << ": " << env.warning_summary();
    if (c.id == "composition/store-blue-keep-red-close") {
      // the red block rode along in the drawer: it never left the tray
      EXPECT_FALSE(red_left_drawer);
      EXPECT_NEAR(env.FieldVec3("red_pos").x() - red0.x(), 0.29, 0.01);
    }
  }
}

}  // namespace
}  // namespace appl::tasks::panda
