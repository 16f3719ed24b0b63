// retrieve-and-store: its expectations of the checks every task passes (panda_task_test.h:
// the initial state, the planner on the twelve demonstration layouts with IK replay, the
// goals it rejects, cases), and what only it has: a blocked top-down grasp under the
// tunnel roof, the sub-goal predicates and metrics on hand-made states, the grasp while the
// block is slid out and carried, the far mouth, hand-over at every stage, and closing the
// drawer alone.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "panda_task_test.h"

namespace appl::tasks::panda {
namespace {

const LongHorizonTask& T() { return FindLongHorizonTask("retrieve-and-store"); }

const Eigen::Vector3d kTunnel(-0.10, 0.28, 0.0);
const Eigen::Vector3d kNominalBlock(-0.115, 0.28, 0.02);

// World centre of the tray floor for drawer displacement `disp`.
Eigen::Vector3d TrayCentre(double disp) { return {0.112 - disp + 0.136, 0.0, 0.016}; }

// Hand-made state: drawer at `disp`, the block's centre at `block` turned by `yaw` about z,
// everything at rest, the arm where it is.
void Arrange(PandaEnv& env, double disp, const Eigen::Vector3d& block, double yaw = 0) {
  env.EditState([&](const mjModel* m, mjData* d, const PandaArm&) {
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0;
    d->qpos[env.model().JointQposAdr("drawer_slide")] = disp;
    const int adr = env.model().JointQposAdr("block_free");
    const double pose[7] = {block.x(), block.y(), block.z(), std::cos(yaw / 2), 0, 0,
                            std::sin(yaw / 2)};
    std::copy(pose, pose + 7, d->qpos + adr);
  });
}

// The block does not slip in the grasp (TCP frame) while its end is gripped and slid out of
// the tunnel, nor while it is carried lifted (grasped, more than 2 cm up).
void CheckGraspDuringDemo(const PandaLayout& l, const EpisodeRecord& rec, const PandaEnv&) {
  const auto& schema = T().info().schema;
  const int tcp = schema.OffsetOf("tcp_pos"), quat = schema.OffsetOf("tcp_quat"),
            block = schema.OffsetOf("block_pos");
  const int grasped = T().info().PredicateIndex("block_grasped"),
            in_tunnel = T().info().PredicateIndex("block_in_tunnel");
  // slip: the block centre in the TCP frame after step t is in obs[t + 1]
  GraspDrift slip[2];  // sliding, carrying
  const double z0 = rec.obs[0][block + 2];
  for (size_t t = 0; t + 1 < rec.obs.size(); ++t) {
    const auto& o = rec.obs[t + 1];
    const Eigen::Quaterniond q(o[quat], o[quat + 1], o[quat + 2], o[quat + 3]);
    const Eigen::Vector3d p_block(o[block], o[block + 1], o[block + 2]);
    const Eigen::Vector3d p_tcp(o[tcp], o[tcp + 1], o[tcp + 2]);
    const Eigen::Vector3d in_tcp = q.toRotationMatrix().transpose() * (p_block - p_tcp);
    const bool g = rec.predicates[t][grasped];
    slip[0].Observe(g && rec.predicates[t][in_tunnel], in_tcp);
    slip[1].Observe(g && p_block.z() - z0 > 0.02, in_tcp);
  }
  EXPECT_TRUE(slip[0].carried() && slip[1].carried()) << l.id;
  EXPECT_LT(slip[0].drift(), 2e-3) << l.id << " sliding";
  EXPECT_LT(slip[1].drift(), 2e-3) << l.id << " carrying";
  std::printf("%s: success at step %d, slip sliding %.2f mm, carrying %.2f mm\n", l.id.c_str(),
              rec.success_step, 1e3 * slip[0].drift(), 1e3 * slip[1].drift());
}

TaskChecks Checks() {
  TaskChecks c;
  c.task = "retrieve-and-store";
  c.start_layouts = [](const LongHorizonTask& t) { return t.DemoLayouts(3); };
  c.start_true = {"drawer_closed", "block_in_tunnel"};
  c.start_false = {"drawer_open",    "handle_grasped", "block_grasped",   "block_out_of_tunnel",
                   "block_on_table", "block_held",     "block_in_drawer", "success"};
  c.check_start = [](const PandaEnv& env, const PandaLayout& l) {
    const Eigen::Vector3d block = env.FieldVec3("block_pos");
    EXPECT_LT((block - (kNominalBlock + Eigen::Vector3d(l.offsets[0], l.offsets[1], 0))).norm(), 5e-4);
    EXPECT_NEAR(env.Metric("block_height"), 0.0, 5e-4);
    // 55 mm (minus the axial offset) stick out of the near mouth, 25 mm (plus it) out of the
    // far one: the clearance is minus the part under and beyond the roof on the other side
    const double dx = l.offsets[0];
    EXPECT_NEAR(env.Metric("block_tunnel_clearance"), std::max(-0.125 + dx, -0.095 - dx), 5e-4);
    EXPECT_LT((env.FieldVec3("tunnel_pos") - kTunnel).norm(), 1e-12);
    EXPECT_LT((env.FieldVec3("handle_pos") - Eigen::Vector3d(0.07, 0, 0.06)).norm(), 1e-4);
  };
  // nothing moves while the robot holds still for 5 s
  c.still_fields = {{"block_pos", 1e-4}};
  c.check_still = [](const PandaEnv& env) { EXPECT_NEAR(env.Metric("drawer_disp"), 0.0, 1e-4); };
  // half of the twelve demonstration layouts (those of appl demos --n 12; the main job
  // records all twelve and replays each exactly and through the IK)
  c.demo_layouts = 6;
  c.max_success_step = 700;
  c.check_demo = CheckGraspDuringDemo;
  c.exact_replay = {0};
  c.ik_replay = {0, 5, 9, 11};
  c.accepted_goals = {{"drawer_closed", "block_in_tunnel"}, {"drawer_open", "block_out_of_tunnel"}};
  c.rejected_goals = {
      {{"handle_grasped"}, "is not pursued"},
      {{"block_in_tunnel", "block_in_drawer"}, "contradicts another goal predicate about the block"},
      {{"success", "drawer_open"}, "contradicts another goal predicate about the drawer"},
      {{"block_held", "drawer_closed"}, "cannot hold the block with the drawer closed"},
      {{"block_in_tunnel", "block_out_of_tunnel"}, "contradicts"},
  };
  c.solved_cases = {"task/resume-block-held", "task/retrieve-and-hold", "composition/close-drawer-block-stays",
                    "composition/store-leave-open"};
  return c;
}

INSTANTIATE_TEST_SUITE_P(RetrieveAndStore, PandaTaskTest, ::testing::Values(Checks()));

// A top-down grasp over the block's middle: the fingers come down on the roof, never reach
// the block, and closing grasps nothing.
TEST(PandaRetrieveAndStoreTest, TopDownGraspOverTheMiddleIsBlockedByTheRoof) {
  PandaEnv env(T(), T().NominalLayout());
  const Eigen::Vector3d block = env.FieldVec3("block_pos");
  Eigen::Vector3d target = env.FieldVec3("tcp_pos");
  auto move_to = [&](const Eigen::Vector3d& goal, double gripper, int steps) {
    for (int i = 0; i < steps; ++i) {
      const Eigen::Vector3d d = goal - target;
      target += d.norm() > 0.004 ? Eigen::Vector3d(d.normalized() * 0.004) : d;  // 0.08 m/s
      env.Step(PandaAction::FromPose(target, TcpDown(0), gripper));
    }
  };
  move_to(Eigen::Vector3d(block.x(), block.y(), 0.15), -1, 80);
  move_to(block, -1, 60);
  const double lowest = env.FieldVec3("tcp_pos").z();
  move_to(block, 1, 10);
  EXPECT_GT(lowest, 0.053 + 0.0095 - 0.003);  // pad bottoms rest on the roof top (0.053)
  std::printf("top-down attempt: lowest TCP height %.4f m (block centre %.4f m)\n", lowest, block.z());
  EXPECT_FALSE(env.Predicate("block_grasped"));
  EXPECT_TRUE(env.Predicate("block_in_tunnel"));
  EXPECT_LT((env.FieldVec3("block_pos") - block).norm(), 1e-3);
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PandaRetrieveAndStoreTest, PredicatesAndMetricsOnHandMadeStates) {
  PandaEnv env(T(), T().NominalLayout());
  // the goal arrangement: the block resting in the tray of the closed drawer
  const Eigen::Vector3d in_closed = TrayCentre(0) + Eigen::Vector3d(0.02, -0.03, 0.02);
  Arrange(env, 0.0, in_closed);
  EXPECT_TRUE(env.Predicate("drawer_closed"));
  EXPECT_TRUE(env.Predicate("block_in_drawer"));
  EXPECT_TRUE(env.Predicate("block_out_of_tunnel"));
  EXPECT_FALSE(env.Predicate("block_on_table"));
  EXPECT_FALSE(env.Predicate("block_in_tunnel"));
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.success_step(), 0);
  EXPECT_NEAR(env.Metric("block_tray_dist"), std::hypot(0.02, 0.03), 1e-9);
  EXPECT_NEAR(env.Metric("block_height"), 0.016, 1e-9);
  for (int i = 0; i < 20; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.warning_count(), 0);
  // in the open drawer: stored but not closed
  Arrange(env, 0.29, TrayCentre(0.29) + Eigen::Vector3d(0, 0, 0.02));
  EXPECT_TRUE(env.Predicate("drawer_open"));
  EXPECT_TRUE(env.Predicate("block_in_drawer"));
  EXPECT_FALSE(env.Predicate("drawer_closed"));
  EXPECT_FALSE(env.success());
  EXPECT_LT((env.FieldVec3("drawer_tray_pos") - TrayCentre(0.29)).norm(), 1e-9);
  // turned 90° the bar still fits the tray
  Arrange(env, 0.0, TrayCentre(0) + Eigen::Vector3d(0, 0, 0.02), M_PI / 2);
  EXPECT_TRUE(env.Predicate("block_in_drawer"));
  // footprint over the back wall, or above the floor (falling), is not in the drawer
  Arrange(env, 0.0, TrayCentre(0) + Eigen::Vector3d(0.08, 0, 0.02));
  EXPECT_FALSE(env.Predicate("block_in_drawer"));
  Arrange(env, 0.0, TrayCentre(0) + Eigen::Vector3d(0, 0, 0.03));
  EXPECT_FALSE(env.Predicate("block_in_drawer"));
  EXPECT_FALSE(env.success());
  // the tunnel: barely under the roof (1 mm) is still in it; 1 mm past the mouth is out
  const double roof_near = kTunnel.x() - 0.035;
  Arrange(env, 0.0, Eigen::Vector3d(roof_near - 0.075 + 0.001, 0.28, 0.02));
  EXPECT_TRUE(env.Predicate("block_in_tunnel"));
  EXPECT_FALSE(env.Predicate("block_out_of_tunnel"));
  EXPECT_NEAR(env.Metric("block_tunnel_clearance"), -0.001, 1e-9);
  Arrange(env, 0.0, Eigen::Vector3d(roof_near - 0.075 - 0.001, 0.28, 0.02));
  EXPECT_FALSE(env.Predicate("block_in_tunnel"));
  EXPECT_TRUE(env.Predicate("block_out_of_tunnel"));
  EXPECT_TRUE(env.Predicate("block_on_table"));
  EXPECT_NEAR(env.Metric("block_tunnel_clearance"), 0.001, 1e-9);
  // beside the tunnel (past its outer wall) is out of it too, even level with the roof
  Arrange(env, 0.0, Eigen::Vector3d(kTunnel.x(), 0.28 - 0.063 - 0.021, 0.02));
  EXPECT_TRUE(env.Predicate("block_on_table"));
  EXPECT_FALSE(env.Predicate("block_in_tunnel"));
  // out of the tunnel but in the air is neither on the table nor held (not grasped)
  Arrange(env, 0.0, Eigen::Vector3d(-0.25, 0.28, 0.08));
  EXPECT_TRUE(env.Predicate("block_out_of_tunnel"));
  EXPECT_FALSE(env.Predicate("block_on_table"));
  EXPECT_FALSE(env.Predicate("block_held"));
  EXPECT_NEAR(env.Metric("block_lift"), 0.0, 1e-12);  // episode memory restarts with the edit
  // drawer thresholds
  Arrange(env, 0.25, kNominalBlock);
  EXPECT_FALSE(env.Predicate("drawer_open"));
  EXPECT_FALSE(env.Predicate("drawer_closed"));
  EXPECT_TRUE(env.Predicate("block_in_tunnel"));
  Arrange(env, 0.009, kNominalBlock);
  EXPECT_TRUE(env.Predicate("drawer_closed"));
}

// Beyond the suites: pushed 35 mm away from the robot, only 20 mm of the block stick out of
// the near mouth, too little for the fingers; the planner grasps the 60 mm sticking out of
// the far mouth instead and slides the block out that way.
TEST(PandaRetrieveAndStoreTest, PlannerUsesTheFarMouthWhenTheNearEndIsTooShort) {
  PandaLayout l = T().NominalLayout();
  l.id = "far-mouth";
  l.offsets = {0.035, 0.0};
  PandaEnv env(T(), l);
  auto planner = T().MakePlanner();
  planner->Reset(env);
  double x_out = 0;
  while (!env.done()) {
    env.Step(planner->Act(env));
    if (x_out == 0 && env.Predicate("block_on_table")) x_out = env.FieldVec3("block_pos").x();
  }
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.warning_count(), 0);
  EXPECT_GT(x_out, kTunnel.x() + 0.035 + 0.075);  // slid out of the far (+x) mouth
}

// State-driven: a fresh planner takes over from the state where another one stopped at each
// demonstrated stage (including mid-skill: the handle or the block's end just gripped) and
// completes the task.
TEST(PandaRetrieveAndStoreTest, AFreshPlannerTakesOverAtEveryStage) {
  const PandaLayout l = T().DemoLayouts(4)[3];
  for (const char* stage : {"handle_grasped", "drawer_open", "block_grasped", "block_on_table",
                            "block_held", "block_in_drawer"}) {
    PandaEnv env(T(), l);
    auto first = T().MakePlanner();
    first->Reset(env);
    while (!env.Predicate(stage) && env.step_count() < 1000) env.Step(first->Act(env));
    ASSERT_TRUE(env.Predicate(stage)) << stage;
    const int handover = env.step_count();
    auto second = T().MakePlanner();
    second->Reset(env);
    while (!env.success() && env.step_count() < 2000) env.Step(second->Act(env));
    EXPECT_TRUE(env.success()) << "taken over at " << stage << " (step " << handover << ")";
    EXPECT_EQ(env.warning_count(), 0) << stage;
  }
}

// The drawer is closed while the block stays in the tunnel, untouched.
TEST(PandaRetrieveAndStoreTest, ClosingOnlyLeavesTheBlockInPlace) {
  for (const auto& c : CasesOf(T(), "composition")) {
    if (c.id != "composition/close-drawer-block-stays") continue;
    PandaEnv env(T(), c.layout);
    PrepareCase(env, c);
    EXPECT_TRUE(env.Predicate("drawer_open"));
    const Eigen::Vector3d block = env.FieldVec3("block_pos");
    auto planner = T().MakePlanner(c.goal);
    planner->Reset(env);
    while (!GoalHolds(env, c.goal) && env.step_count() < 1000) env.Step(planner->Act(env));
    EXPECT_TRUE(GoalHolds(env, c.goal));
    EXPECT_LT((env.FieldVec3("block_pos") - block).norm(), 1e-4);
    EXPECT_LT(env.step_count(), 400);
  }
}

}  // namespace
}  // namespace appl::tasks::panda
