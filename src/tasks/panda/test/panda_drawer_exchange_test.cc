// drawer-exchange: its expectations of the checks every task passes (panda_task_test.h:
// the initial state, the planner on demonstration layouts with IK replay, the goals it
// rejects, cases), and what only it has: the sub-goal predicates and metrics on hand-made
// states, the grasp during transport, lifting, holding still at a prefix goal, and a block
// lost during the carry.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "appl/core/rng.h"
#include "panda_task_test.h"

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

TaskChecks Checks() {
  TaskChecks c;
  c.task = "drawer-exchange";
  c.start_layouts = [](const LongHorizonTask&) { return std::vector<PandaLayout>{Seeded(0)}; };
  c.start_true = {"drawer_closed", "red_in_drawer"};
  c.start_false = {"drawer_open", "handle_grasped", "red_grasped", "blue_grasped", "blue_in_drawer",
                   "red_on_pad",  "blue_on_pad",    "red_lifted",  "blue_lifted",  "success"};
  c.check_start = [](const PandaEnv& env, const PandaLayout& l) {
    // blocks where the layout put them, resting (red on the tray floor, blue on the table)
    const Eigen::Vector3d red = env.FieldVec3("red_pos"), blue = env.FieldVec3("blue_pos");
    EXPECT_LT((red - Eigen::Vector3d(0.242 + l.offsets[0], l.offsets[1], 0.036)).norm(), 5e-4);
    const Eigen::Vector3d blue0(-0.06 + l.offsets[2], -0.24 + l.offsets[3], 0.02);
    EXPECT_LT((blue - blue0).norm(), 5e-4);
    EXPECT_NEAR(env.Metric("drawer_disp"), 0.0, 1e-4);
    EXPECT_NEAR(env.Metric("red_lift"), 0.0, 1e-12);
    EXPECT_LT((env.FieldVec3("pad_pos") - Eigen::Vector3d(-0.06, 0.24, 0)).norm(), 1e-12);
    EXPECT_LT((env.FieldVec3("handle_pos") - Eigen::Vector3d(0.07, 0, 0.06)).norm(), 1e-4);
  };
  // nothing moves while the robot holds still for 5 s (no sinking on the tray floor)
  c.still_fields = {{"red_pos", 1e-4}, {"blue_pos", 1e-4}};
  c.demo_layouts = 8;
  c.max_success_step = 600;  // measured: 486-491
  c.exact_replay = c.ik_replay = {1, 7};
  c.accepted_goals = {{"drawer_closed", "red_in_drawer", "blue_in_drawer"}, {"blue_on_pad"},
                      {"handle_grasped", "drawer_open"}};
  c.rejected_goals = {
      {{"drawer_opened"}, "has no predicate 'drawer_opened'"},
      {{}, "needs at least one predicate"},
      {{"drawer_open", "drawer_closed"}, "cannot be open and closed at once"},
      {{"red_on_pad", "red_in_drawer"},
       "'red_on_pad' and 'red_in_drawer' want the red block on the pad and in the drawer"},
      {{"success", "blue_on_pad"}, "want the blue block in the drawer and on the pad"},
      {{"red_lifted", "blue_grasped"}, "holds one thing at a time"},
      {{"handle_grasped", "red_grasped"}, "holds one thing at a time"},
      {{"drawer_closed", "blue_lifted"}, "no block can be held when it is closed"},
      {{"red_on_pad", "blue_on_pad"}, "one block on the pad"},
  };
  c.task_cases = 8;
  c.composition_cases = 4;
  // mid-task starts and new compositions: a sample of the frozen cases (appl planner runs
  // them all)
  c.solved_cases = {"task/resume-red-lifted", "task/red-to-pad-lift-blue",
                    "composition/store-blue-keep-red-close", "composition/both-in-open-drawer"};
  c.case_steps = 2500;
  // the red block riding along in the drawer: it never leaves the tray
  struct Ride {
    Eigen::Vector3d red0 = Eigen::Vector3d::Zero();
    bool left = false;
  };
  auto ride = std::make_shared<Ride>();
  c.start_case = [ride](const CaseSpec&, const PandaEnv& env) {
    *ride = Ride();
    ride->red0 = env.FieldVec3("red_pos");
  };
  c.during_case = [ride](const CaseSpec&, const PandaEnv& env) {
    ride->left = ride->left || !env.Predicate("red_in_drawer");
  };
  c.after_case = [ride](const CaseSpec& cs, const PandaEnv& env) {
    if (cs.id != "composition/store-blue-keep-red-close") return;
    EXPECT_FALSE(ride->left);
    EXPECT_NEAR(env.FieldVec3("red_pos").x() - ride->red0.x(), 0.29, 0.01);
  };
  return c;
}

INSTANTIATE_TEST_SUITE_P(DrawerExchange, PandaTaskTest, ::testing::Values(Checks()));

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

TEST(PandaDrawerExchangeTest, HeldBlocksDoNotSlipInTheGrasp) {
  PandaEnv env(T(), Seeded(3));
  auto planner = T().MakePlanner();
  planner->Reset(env);
  // block centre in the TCP frame while it is carried (grasped and lifted > 2 cm)
  GraspDrift drift[2];
  bool lifted[2] = {false, false};
  while (!env.done()) {
    env.Step(planner->Act(env));
    lifted[0] = lifted[0] || env.Predicate("red_lifted");
    lifted[1] = lifted[1] || env.Predicate("blue_lifted");
    for (int b = 0; b < 2; ++b) {
      const std::string name = b == 0 ? "red" : "blue";
      const bool up = env.Predicate(name + "_grasped") && env.Metric(name + "_lift") > 0.02;
      drift[b].Observe(up, InTcpFrame(env, name + "_pos"));
    }
  }
  ASSERT_TRUE(env.success());
  EXPECT_TRUE(drift[0].carried() && drift[1].carried());
  EXPECT_TRUE(lifted[0] && lifted[1]);
  EXPECT_LT(drift[0].drift(), 2e-3);
  EXPECT_LT(drift[1].drift(), 2e-3);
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

}  // namespace
}  // namespace appl::tasks::panda
