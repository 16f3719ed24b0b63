// covered-peg-assembly: the initial state, the sub-goal predicates and metrics on hand-made
// states, the grasp of the peg while it is carried and turned, the scripted planner on
// demonstration layouts and cases, and IK replay of its targets.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "appl/tasks/panda/cases.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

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

TEST(PandaCoveredPegAssemblyTest, StartsClosedWithThePegInTheBox) {
  const PandaLayout l = T().DemoLayouts(3)[2];
  PandaEnv env(T(), l);
  EXPECT_EQ(env.settle_warnings(), 0);
  EXPECT_TRUE(env.Predicate("cover_closed"));
  EXPECT_TRUE(env.Predicate("peg_in_box"));
  for (const char* p : {"cover_open", "handle_grasped", "peg_grasped", "peg_in_hand", "peg_upright",
                        "peg_staged", "peg_inserted", "success"}) {
    EXPECT_FALSE(env.Predicate(p)) << p;
  }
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
  // nothing moves while the robot holds still for 5 s (the cover rests on its hinge limit)
  HoldStill(env, 100);
  EXPECT_LT((env.FieldVec3("peg_pos") - peg).norm(), 1e-4);
  EXPECT_NEAR(env.Metric("cover_angle"), 0.0, 2e-3);
  EXPECT_EQ(env.warning_count(), 0);
}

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

TEST(PandaCoveredPegAssemblyTest, PlannerSolvesDemonstrationLayouts) {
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
    EXPECT_LT(rec.success_step, 600) << l.id;  // measured: 478-480
    EXPECT_GT(env.Metric("cover_angle"), 1.85) << l.id;  // released, it fell onto its stop
    solved += rec.success;
  }
  EXPECT_EQ(solved, static_cast<int>(layouts.size()));
}

TEST(PandaCoveredPegAssemblyTest, HeldPegDoesNotSlipWhileCarriedAndTurned) {
  PandaEnv env(T(), T().DemoLayouts(5)[4]);
  auto planner = T().MakePlanner();
  planner->Reset(env);
  // the peg centre in the TCP frame, from the lift out of the box (peg_in_hand) until the
  // peg reaches the fixture top: lifted, carried, turned upright, carried, staged, aligned
  double slip = 0, tilt_when_staged = 1;
  bool carried = false, staged = false;
  Eigen::Vector3d held = Eigen::Vector3d::Zero();
  while (!env.done()) {
    env.Step(planner->Act(env));
    const Eigen::Matrix3d r = env.arm().TcpRot(env.d());
    const Eigen::Vector3d in_tcp = r.transpose() * (env.FieldVec3("peg_pos") - env.FieldVec3("tcp_pos"));
    const bool up = env.Predicate("peg_in_hand") && env.Metric("peg_depth") < 0;
    if (up && !carried) held = in_tcp;
    if (up) slip = std::max(slip, (in_tcp - held).norm());
    carried = carried || up;
    if (env.Predicate("peg_staged") && !staged) tilt_when_staged = env.Metric("peg_tilt");
    staged = staged || env.Predicate("peg_staged");
  }
  ASSERT_TRUE(env.success());
  EXPECT_TRUE(carried && staged);
  EXPECT_LT(slip, 2e-3);  // measured: 0.63 mm
  EXPECT_LT(tilt_when_staged, 0.01);
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PandaCoveredPegAssemblyTest, ReplayingThePlannersTcpTargetsThroughTheIkSucceeds) {
  for (int i : {1, 6}) {
    const PandaLayout l = T().DemoLayouts(i + 1)[i];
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

TEST(PandaCoveredPegAssemblyTest, PlannerSolvesTaskLevelAndCompositionCases) {
  // (the first two cases of each suite run in PandaCasesTest.PlannerSolvesASampleOfEverySuite)
  for (const char* id : {"task/resume-peg-in-hand", "task/resume-peg-staged", "task/stage-peg-above-hole",
                         "composition/peg-on-table"}) {
    bool found = false;
    for (const CaseSpec& c : GenerateCases(T())) {
      if (c.id != id) continue;
      found = true;
      const CaseOutcome o = RunPlannerOnCase(T(), c);
      EXPECT_TRUE(o.success) << id << " after " << o.steps << " steps";
      EXPECT_EQ(o.warnings, 0) << id;
    }
    EXPECT_TRUE(found) << id;
  }
}

TEST(PandaCoveredPegAssemblyTest, PlannerStopsAtItsGoalAndRejectsOthers) {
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
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"cover_closed"}), Error,
                             "goal predicate 'cover_closed' is not reached along the demonstrated sequence");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"peg_in_box"}), Error, "goal predicate 'peg_in_box'");
}

}  // namespace
}  // namespace appl::tasks::panda
