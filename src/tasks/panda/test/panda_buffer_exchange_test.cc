// buffer-exchange: its expectations of the checks every task passes (panda_task_test.h:
// the initial state, the planner on demonstration layouts with IK replay, the goals it
// rejects, cases), and what only it has: the sub-goal predicates and metrics on hand-made
// states, the demonstrated order, grasp hold during transport, the stages its task-level
// cases resume from, and the placement order of its compositions.
#include <gtest/gtest.h>

#include <cmath>

#include "panda_task_test.h"

namespace appl::tasks::panda {
namespace {

const LongHorizonTask& T() { return FindLongHorizonTask("buffer-exchange"); }

const Eigen::Vector3d kRedRegion(-0.04, 0.20, 0.02), kBlueRegion(-0.04, -0.20, 0.02),
    kBuffer(0.12, 0.0, 0.02);

// Hand-made state: the blocks' centres at `red` / `blue` (unrotated), everything at rest.
// SetState restarts the episode memory (start positions, the placement order).
void Arrange(PandaEnv& env, const Eigen::Vector3d& red, const Eigen::Vector3d& blue) {
  std::vector<double> s = env.GetState();
  const int nq = env.m()->nq;
  for (int i = 0; i < env.m()->nv; ++i) s[1 + nq + i] = 0.0;
  auto place = [&](const char* joint, const Eigen::Vector3d& p) {
    const int adr = 1 + env.model().JointQposAdr(joint);
    const double pose[7] = {p.x(), p.y(), p.z(), 1, 0, 0, 0};
    std::copy(pose, pose + 7, s.begin() + adr);
  };
  place("red_free", red);
  place("blue_free", blue);
  env.SetState(s);
}

CaseSpec Case(const std::string& id) { return FindCase(T(), id); }

// Steps at which red first lay in the buffer and blue first in the red region.
int FirstStep(const EpisodeRecord& rec, const char* predicate) {
  const int k = T().info().PredicateIndex(predicate);
  for (size_t t = 0; t < rec.predicates.size(); ++t)
    if (rec.predicates[t][k]) return static_cast<int>(t) + 1;
  return -1;
}

TaskChecks Checks() {
  TaskChecks c;
  c.task = "buffer-exchange";
  c.start_layouts = [](const LongHorizonTask& t) { return t.DemoLayouts(1); };
  c.start_true = {"red_in_red_region", "blue_in_blue_region", "buffer_free", "red_at_start", "blue_at_start"};
  c.start_false = {"red_grasped",        "blue_grasped",       "red_held",        "blue_held",
                   "red_in_blue_region", "red_in_buffer",      "blue_in_red_region", "blue_in_buffer",
                   "red_region_free",    "blue_region_free",   "red_placed_first", "success"};
  c.check_start = [](const PandaEnv& env, const PandaLayout& l) {
    const Eigen::Vector3d red = env.FieldVec3("red_pos"), blue = env.FieldVec3("blue_pos");
    EXPECT_LT((red - (kRedRegion + Eigen::Vector3d(l.offsets[0], l.offsets[1], 0))).norm(), 5e-4);
    EXPECT_LT((blue - (kBlueRegion + Eigen::Vector3d(l.offsets[2], l.offsets[3], 0))).norm(), 5e-4);
    EXPECT_LT((env.FieldVec3("red_region_pos") - Eigen::Vector3d(-0.04, 0.20, 0)).norm(), 1e-12);
    EXPECT_LT((env.FieldVec3("blue_region_pos") - Eigen::Vector3d(-0.04, -0.20, 0)).norm(), 1e-12);
    EXPECT_LT((env.FieldVec3("buffer_pos") - Eigen::Vector3d(0.12, 0, 0)).norm(), 1e-12);
    EXPECT_NEAR(env.Metric("red_lift"), 0.0, 1e-12);
    EXPECT_NEAR(env.Metric("red_start_dist"), 0.0, 1e-12);
    EXPECT_NEAR(env.Metric("gripper_width"), 0.08, 1e-3);
  };
  // nothing moves while the robot holds still for 5 s
  c.still_fields = {{"red_pos", 1e-4}, {"blue_pos", 1e-4}};
  c.demo_layouts = 6;
  c.max_success_step = 650;  // measured: 573-589
  c.check_demo = [](const PandaLayout& l, const EpisodeRecord& rec, const PandaEnv& env) {
    // the demonstrated order: buffer_red, place_blue, place_red
    const int red_buffered = FirstStep(rec, "red_in_buffer"), blue_placed = FirstStep(rec, "blue_in_red_region");
    EXPECT_GT(red_buffered, 0) << l.id;
    EXPECT_GT(blue_placed, red_buffered) << l.id;
    EXPECT_FALSE(env.Predicate("red_placed_first")) << l.id;
    EXPECT_TRUE(env.Predicate("buffer_free")) << l.id;
  };
  c.exact_replay = c.ik_replay = {2, 9};
  c.accepted_goals = {{"red_in_buffer", "blue_held"}, {"success", "red_placed_first"}};
  c.rejected_goals = {
      {{"buffer_free"}, "cannot pursue goal predicate 'buffer_free'"},
      {{"success", "red_in_buffer"}, "'red_in_buffer' contradicts another goal predicate for the red block"},
      {{"red_held", "blue_held"}, "cannot hold both blocks"},
      {{"red_in_buffer", "blue_in_buffer"}, "both blocks cannot lie in the buffer"},
  };
  c.solved_cases = {"task/resume-red-in-hand", "task/resume-blue-placed", "task/prefix-red-to-buffer",
                    "task/prefix-hold-blue", "composition/red-before-blue", "composition/red-in-buffer"};
  return c;
}

INSTANTIATE_TEST_SUITE_P(BufferExchange, PandaTaskTest, ::testing::Values(Checks()));

TEST(PandaBufferExchangeTest, PredicatesAndMetricsOnHandMadeStates) {
  PandaEnv env(T(), T().NominalLayout());
  // the goal arrangement, blocks a little off the region centres
  Arrange(env, kBlueRegion + Eigen::Vector3d(0.01, -0.02, 0), kRedRegion + Eigen::Vector3d(-0.03, 0.03, 0));
  EXPECT_TRUE(env.Predicate("red_in_blue_region"));
  EXPECT_TRUE(env.Predicate("blue_in_red_region"));
  EXPECT_TRUE(env.Predicate("buffer_free"));
  EXPECT_FALSE(env.Predicate("red_region_free"));
  EXPECT_FALSE(env.Predicate("blue_region_free"));
  EXPECT_FALSE(env.Predicate("red_in_red_region"));
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.success_step(), 0);
  EXPECT_FALSE(env.Predicate("red_placed_first"));  // both held at once: red was not first
  EXPECT_NEAR(env.Metric("red_blue_region_dist"), std::hypot(0.01, 0.02), 1e-9);
  EXPECT_NEAR(env.Metric("blue_red_region_dist"), std::hypot(0.03, 0.03), 1e-9);
  EXPECT_NEAR(env.Metric("red_buffer_dist"), (kBlueRegion + Eigen::Vector3d(0.01, -0.02, 0) - kBuffer).head<2>().norm(), 1e-9);
  for (int i = 0; i < 20; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
  EXPECT_TRUE(env.success());
  EXPECT_TRUE(env.Predicate("red_at_start"));
  EXPECT_EQ(env.warning_count(), 0);

  // each part of the goal matters
  Arrange(env, kBlueRegion + Eigen::Vector3d(0.04, 0, 0), kRedRegion);
  EXPECT_FALSE(env.Predicate("red_in_blue_region"));  // centre 4 cm off: beyond 3.5 cm
  EXPECT_FALSE(env.Predicate("blue_region_free"));    // but its footprint overlaps the mark
  EXPECT_FALSE(env.success());
  Arrange(env, kBlueRegion + Eigen::Vector3d(0, 0, 0.05), kRedRegion);
  EXPECT_FALSE(env.Predicate("red_in_blue_region"));  // above the region, not on it
  EXPECT_TRUE(env.Predicate("blue_region_free"));     // 7 cm up: carried over it
  Arrange(env, kBuffer + Eigen::Vector3d(0.02, -0.01, 0), kBlueRegion);
  EXPECT_TRUE(env.Predicate("red_in_buffer"));
  EXPECT_FALSE(env.Predicate("buffer_free"));
  EXPECT_TRUE(env.Predicate("red_region_free"));
  EXPECT_TRUE(env.Predicate("blue_in_blue_region"));
  Arrange(env, kBuffer, kBuffer + Eigen::Vector3d(0.0, 0.2, 0));
  EXPECT_FALSE(env.Predicate("blue_in_buffer"));
  EXPECT_TRUE(env.Predicate("red_region_free"));
  EXPECT_TRUE(env.Predicate("blue_region_free"));
  // region occupancy reaches the square's edge: footprints overlapping by 5 mm count
  Arrange(env, kRedRegion + Eigen::Vector3d(0.065, 0, 0), kBlueRegion + Eigen::Vector3d(0, 0.075, 0));
  EXPECT_FALSE(env.Predicate("red_region_free"));
  EXPECT_TRUE(env.Predicate("blue_region_free"));
  EXPECT_FALSE(env.Predicate("red_in_red_region"));
}

TEST(PandaBufferExchangeTest, HeldBlocksDoNotSlipInTheGrasp) {
  PandaEnv env(T(), T().DemoLayouts(4)[3]);
  auto planner = T().MakePlanner();
  planner->Reset(env);
  // block centre in the TCP frame while it is carried (grasped and lifted > 2 cm), per carry
  GraspDrift drift[2] = {GraspDrift(true), GraspDrift(true)};
  while (!env.done()) {
    env.Step(planner->Act(env));
    for (int b = 0; b < 2; ++b) {
      const std::string name = b == 0 ? "red" : "blue";
      const bool up = env.Predicate(name + "_grasped") && env.Metric(name + "_lift") > 0.02;
      drift[b].Observe(up, InTcpFrame(env, name + "_pos"));
    }
  }
  ASSERT_TRUE(env.success());
  EXPECT_EQ(drift[0].carries(), 2);  // red: to the buffer, then to the blue region
  EXPECT_EQ(drift[1].carries(), 1);
  EXPECT_LT(drift[0].drift(), 2e-3);
  EXPECT_LT(drift[1].drift(), 2e-3);
}

// The stages the task-level cases resume from hold at the case's start.
TEST(PandaBufferExchangeTest, TaskLevelCasesStartAtTheirStages) {
  // the resumed stages hold at the case's start
  {
    PandaEnv env(T(), Case("task/resume-red-in-hand").layout);
    PrepareCase(env, Case("task/resume-red-in-hand"));
    EXPECT_TRUE(env.Predicate("red_held"));
    EXPECT_TRUE(env.Predicate("blue_in_blue_region"));
  }
  {
    PandaEnv env(T(), Case("task/resume-blue-placed").layout);
    PrepareCase(env, Case("task/resume-blue-placed"));
    EXPECT_TRUE(env.Predicate("red_in_buffer"));
    EXPECT_TRUE(env.Predicate("blue_in_red_region"));
    const auto q = env.Field("joint_pos");
    for (int i = 0; i < 7; ++i) EXPECT_NEAR(q[i], PandaSpec::Rest()[i], 1e-3) << i;
  }
}

TEST(PandaBufferExchangeTest, PlannerSolvesTheCompositions) {
  // red straight into the blue region; the blue block, set aside, is never touched
  {
    const CaseSpec& c = Case("composition/red-to-blue-region");
    PandaEnv env(T(), c.layout);
    PrepareCase(env, c);
    EXPECT_TRUE(env.Predicate("blue_region_free"));
    EXPECT_TRUE(env.Predicate("buffer_free"));
    EXPECT_FALSE(env.Predicate("red_region_free"));
    auto planner = T().MakePlanner(c.goal);
    planner->Reset(env);
    bool buffer_used = false;
    while (!GoalHolds(env, c.goal) && env.step_count() < 2000) {
      env.Step(planner->Act(env));
      buffer_used = buffer_used || !env.Predicate("buffer_free");
      EXPECT_LT(env.Metric("blue_start_dist"), 1e-3);
    }
    EXPECT_TRUE(GoalHolds(env, c.goal));
    EXPECT_FALSE(buffer_used);
    EXPECT_EQ(env.warning_count(), 0);
  }
  // red before blue (the case itself runs in PandaTaskTest.PlannerSolvesCases): the order
  // predicate holds only when red went first
  {
    const CaseSpec& c = Case("composition/red-before-blue");
    // the plain success planner from the same start also goes red first (the blue region
    // is free, so no buffer is needed); the demonstrated skill order (red to the buffer,
    // then blue) would leave red_placed_first false, see RedPlacedFirstNeedsRedToGoFirst
    PandaEnv env(T(), c.layout);
    PrepareCase(env, c);
    auto planner = T().MakePlanner({"success"});
    planner->Reset(env);
    while (!env.done()) env.Step(planner->Act(env));
    EXPECT_TRUE(env.success());
    EXPECT_TRUE(env.Predicate("red_placed_first"));  // with blue aside, red goes straight first
  }
}

TEST(PandaBufferExchangeTest, RedPlacedFirstNeedsRedToGoFirst) {
  // from the standard start the order constraint makes the planner park the blue block
  // in the buffer, place red, then blue
  PandaEnv env(T(), T().NominalLayout());
  auto planner = T().MakePlanner({"success", "red_placed_first"});
  planner->Reset(env);
  int blue_buffered = -1;
  while (!(env.success() && env.Predicate("red_placed_first")) && env.step_count() < 2000) {
    env.Step(planner->Act(env));
    if (blue_buffered < 0 && env.Predicate("blue_in_buffer")) blue_buffered = env.step_count();
  }
  EXPECT_TRUE(env.success());
  EXPECT_TRUE(env.Predicate("red_placed_first"));
  EXPECT_GT(blue_buffered, 0);
  // the plain planner (demonstrated order) reaches success with red_placed_first false
  PandaEnv env2(T(), T().NominalLayout());
  auto plain = T().MakePlanner();
  RunEpisode(env2, *plain, RunOptions{false});
  EXPECT_TRUE(env2.success());
  EXPECT_FALSE(env2.Predicate("red_placed_first"));
}

}  // namespace
}  // namespace appl::tasks::panda
