// covered-peg-assembly: its expectations of the checks every task passes
// (panda_task_test.h: the initial state, the planner on demonstration layouts with IK
// replay, the goals it rejects, cases), and what only it has: the sub-goal predicates and
// metrics on hand-made states, the grasp of the peg while it is carried and turned, and
// holding still at a prefix goal.
#include <gtest/gtest.h>

#include <cmath>

#include "panda_task_test.h"

namespace appl::tasks::panda {
namespace {

const LongHorizonTask& T() { return FindLongHorizonTask("covered-peg-assembly"); }

const Eigen::Vector3d kBox{-0.06, 0.23, 0.0};
const Eigen::Vector3d kHole{-0.04, -0.2, 0.0};  // hole axis on the table; fixture top 0.05

// Quaternion (w x y z) of the peg lying along world y (body x = world y).
Eigen::Vector4d Lying() { return {std::cos(M_PI / 4), 0, 0, std::sin(M_PI / 4)}; }
// Upright (body x = world z), tilted by `tilt` rad about world x.
Eigen::Vector4d Upright(double tilt = 0) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY());
  return {q.w(), q.x(), q.y(), q.z()};
}

// Hand-made state: cover at `angle`, the peg at `pos` with orientation `quat`, at rest.
void Arrange(PandaEnv& env, double angle, const Eigen::Vector3d& pos, const Eigen::Vector4d& quat) {
  env.EditState([&](const mjModel* m, mjData* d, const PandaArm&) {
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0;
    d->qpos[m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, "cover_hinge")]] = angle;
    const int adr = m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, "peg_free")];
    for (int i = 0; i < 3; ++i) d->qpos[adr + i] = pos[i];
    for (int i = 0; i < 4; ++i) d->qpos[adr + 3 + i] = quat[i];
  });
}

void HoldStill(PandaEnv& env, int steps) {
  for (int i = 0; i < steps; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
}

TaskChecks Checks() {
  TaskChecks c;
  c.task = "covered-peg-assembly";
  c.start_layouts = [](const LongHorizonTask& t) { return std::vector<PandaLayout>{t.DemoLayouts(3)[2]}; };
  c.start_true = {"cover_closed", "peg_in_box"};
  c.start_false = {"cover_open",  "handle_grasped", "peg_grasped",  "peg_in_hand",
                   "peg_upright", "peg_staged",     "peg_inserted", "success"};
  c.check_start = [](const PandaEnv& env, const PandaLayout& l) {
    // the peg lies along y where the layout put it, on the table inside the box
    const Eigen::Vector3d peg = env.FieldVec3("peg_pos");
    EXPECT_LT((peg - (kBox + Eigen::Vector3d(l.offsets[0], l.offsets[1], 0.01))).norm(), 5e-4);
    EXPECT_LT((env.FieldVec3("peg_axis").cwiseAbs() - Eigen::Vector3d(0, 1, 0)).norm(), 1e-3);
    EXPECT_NEAR(env.Metric("peg_tilt"), M_PI / 2, 1e-3);
    EXPECT_NEAR(env.Metric("cover_angle"), 0.0, 2e-3);
    EXPECT_LT((env.FieldVec3("box_pos") - kBox).norm(), 1e-12);
    EXPECT_LT((env.FieldVec3("hole_pos") - (kHole + Eigen::Vector3d(0, 0, 0.05))).norm(), 1e-12);
    // handle bar: 20 mm in front of the cover's near edge (y 0.23 - 0.083 - 0.02), 61 mm high
    EXPECT_LT((env.FieldVec3("handle_pos") - Eigen::Vector3d(-0.06, 0.127, 0.061)).norm(), 1e-3);
  };
  // nothing moves while the robot holds still for 5 s (the cover rests on its hinge limit)
  c.still_fields = {{"peg_pos", 1e-4}};
  c.check_still = [](const PandaEnv& env) { EXPECT_NEAR(env.Metric("cover_angle"), 0.0, 2e-3); };
  c.demo_layouts = 8;
  c.max_success_step = 600;  // measured: 478-480
  c.check_demo = [](const PandaLayout& l, const EpisodeRecord&, const PandaEnv& env) {
    EXPECT_GT(env.Metric("cover_angle"), 1.85) << l.id;  // released, it fell onto its stop
  };
  c.exact_replay = c.ik_replay = {1, 6};
  c.rejected_goals = {
      {{"cover_closed"}, "goal predicate 'cover_closed' is not reached along the demonstrated sequence"},
      {{"peg_in_box"}, "goal predicate 'peg_in_box'"},
  };
  // (the first two cases of each suite run in PandaCasesTest.PlannerSolvesASampleOfEverySuite)
  c.solved_cases = {"task/resume-peg-in-hand", "task/resume-peg-staged", "task/stage-peg-above-hole",
                    "composition/peg-on-table"};
  return c;
}

INSTANTIATE_TEST_SUITE_P(CoveredPegAssembly, PandaTaskTest, ::testing::Values(Checks()));

TEST(PandaCoveredPegAssemblyTest, PredicatesAndMetricsOnHandMadeStates) {
  PandaEnv env(T(), T().NominalLayout());
  const Eigen::Vector3d in_box = kBox + Eigen::Vector3d(0, 0, 0.01);
  // open cover: past vertical it stays open (rests on its upper limit)
  Arrange(env, 1.92, in_box, Lying());
  EXPECT_TRUE(env.Predicate("cover_open"));
  EXPECT_FALSE(env.Predicate("cover_closed"));
  EXPECT_TRUE(env.Predicate("peg_in_box"));
  HoldStill(env, 40);
  EXPECT_TRUE(env.Predicate("cover_open"));
  EXPECT_NEAR(env.Metric("cover_angle"), 1.92, 5e-3);
  // half open (below vertical): not open, and it falls shut
  Arrange(env, 1.2, in_box, Lying());
  EXPECT_FALSE(env.Predicate("cover_open"));
  EXPECT_FALSE(env.Predicate("cover_closed"));
  HoldStill(env, 60);
  EXPECT_TRUE(env.Predicate("cover_closed"));
  EXPECT_EQ(env.warning_count(), 0);

  // the goal: the peg stands in the hole on the table
  const Eigen::Vector3d in_hole = kHole + Eigen::Vector3d(0.001, -0.001, 0.04);
  Arrange(env, 1.92, in_hole, Upright());
  EXPECT_TRUE(env.Predicate("peg_inserted"));
  EXPECT_TRUE(env.Predicate("peg_upright"));
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.success_step(), 0);
  EXPECT_FALSE(env.Predicate("peg_in_box"));
  EXPECT_FALSE(env.Predicate("peg_staged"));  // not held, and not above the fixture
  EXPECT_NEAR(env.Metric("peg_depth"), 0.05, 1e-9);
  EXPECT_NEAR(env.Metric("peg_hole_dist"), std::sqrt(2.0) * 0.001, 1e-9);
  EXPECT_NEAR(env.Metric("peg_tilt"), 0.0, 1e-9);
  EXPECT_NEAR(env.Metric("peg_lift"), 0.0, 1e-12);  // episode memory restarts at an edit
  HoldStill(env, 20);
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.warning_count(), 0);
  // just deep enough: lower end 31 mm below the fixture top
  Arrange(env, 1.92, kHole + Eigen::Vector3d(0, 0, 0.059), Upright());
  EXPECT_TRUE(env.Predicate("peg_inserted"));
  // not deep enough (29 mm), tilted 6°, or beside the hole: not inserted
  Arrange(env, 1.92, kHole + Eigen::Vector3d(0, 0, 0.061), Upright());
  EXPECT_FALSE(env.Predicate("peg_inserted"));
  Arrange(env, 1.92, in_hole, Upright(6.0 * M_PI / 180));
  EXPECT_FALSE(env.Predicate("peg_upright"));
  EXPECT_FALSE(env.Predicate("peg_inserted"));
  Arrange(env, 1.92, kHole + Eigen::Vector3d(0.005, 0, 0.04), Upright());
  EXPECT_FALSE(env.Predicate("peg_inserted"));  // lower end 5 mm off the axis
  Arrange(env, 1.92, kHole + Eigen::Vector3d(0.1, 0, 0.04), Upright());
  EXPECT_TRUE(env.Predicate("peg_upright"));    // standing on the table beside the fixture
  EXPECT_FALSE(env.Predicate("peg_inserted"));
  EXPECT_FALSE(env.success());
  // lying on the table: "deep" below the fixture top but neither upright nor over the hole
  Arrange(env, 1.92, kHole + Eigen::Vector3d(0.1, 0, 0.01), Lying());
  EXPECT_NEAR(env.Metric("peg_depth"), 0.05, 1e-6);
  EXPECT_FALSE(env.Predicate("peg_inserted"));
  // upright above the hole but not held: not staged
  Arrange(env, 1.92, kHole + Eigen::Vector3d(0, 0, 0.05 + 0.015 + 0.04), Upright());
  EXPECT_FALSE(env.Predicate("peg_staged"));
  EXPECT_NEAR(env.Metric("peg_depth"), -0.015, 1e-9);
  // in the box means inside the walls and below their top
  Arrange(env, 0.0, kBox + Eigen::Vector3d(0.07, 0.03, 0.01), Lying());
  EXPECT_TRUE(env.Predicate("peg_in_box"));
  Arrange(env, 0.0, kBox + Eigen::Vector3d(-0.2, 0, 0.01), Lying());
  EXPECT_FALSE(env.Predicate("peg_in_box"));
  Arrange(env, 1.92, kBox + Eigen::Vector3d(0, 0, 0.06), Lying());
  EXPECT_FALSE(env.Predicate("peg_in_box"));
}

TEST(PandaCoveredPegAssemblyTest, HeldPegDoesNotSlipWhileCarriedAndTurned) {
  PandaEnv env(T(), T().DemoLayouts(5)[4]);
  auto planner = T().MakePlanner();
  planner->Reset(env);
  // the peg centre in the TCP frame, from the lift out of the box (peg_in_hand) until the
  // peg reaches the fixture top: lifted, carried, turned upright, carried, staged, aligned
  GraspDrift slip;
  double tilt_when_staged = 1;
  bool staged = false;
  while (!env.done()) {
    env.Step(planner->Act(env));
    slip.Observe(env.Predicate("peg_in_hand") && env.Metric("peg_depth") < 0, InTcpFrame(env, "peg_pos"));
    if (env.Predicate("peg_staged") && !staged) tilt_when_staged = env.Metric("peg_tilt");
    staged = staged || env.Predicate("peg_staged");
  }
  ASSERT_TRUE(env.success());
  EXPECT_TRUE(slip.carried() && staged);
  EXPECT_LT(slip.drift(), 2e-3);  // measured: 0.63 mm
  EXPECT_LT(tilt_when_staged, 0.01);
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PandaCoveredPegAssemblyTest, PlannerStopsAtItsGoal) {
  // open the cover only: once open, the planner holds still (hand on the handle)
  PandaEnv env(T(), T().NominalLayout());
  auto planner = T().MakePlanner({"cover_open"});
  planner->Reset(env);
  while (!env.Predicate("cover_open") && env.step_count() < 400) env.Step(planner->Act(env));
  ASSERT_TRUE(env.Predicate("cover_open"));
  EXPECT_TRUE(env.Predicate("peg_in_box"));
  const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
  for (int i = 0; i < 20; ++i) env.Step(planner->Act(env));
  EXPECT_LT((env.FieldVec3("tcp_pos") - tcp).norm(), 0.01);
  EXPECT_TRUE(env.Predicate("cover_open"));
  EXPECT_TRUE(env.Predicate("peg_in_box"));
  EXPECT_EQ(env.warning_count(), 0);
}

}  // namespace
}  // namespace appl::tasks::panda
