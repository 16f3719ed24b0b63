// pour-and-return: its expectations of the checks every task passes (panda_task_test.h:
// the initial state, the planner on demonstration layouts with the cup's hold in the hand
// and IK replay of its reached TCP poses, the goals it rejects, a composition case), and
// what only it has: the sub-goal predicates and metrics on hand-made states, and holding
// the cup still at a prefix goal.
// Episodes of this task are slow (12 free particles: about 75 control steps per CPU
// second), so each full episode does several checks at once.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "panda_task_test.h"

namespace appl::tasks::panda {
namespace {

const LongHorizonTask& T() { return FindLongHorizonTask("pour-and-return"); }

const Eigen::Vector3d kStartMark{0.0, -0.20, 0.0};
const Eigen::Vector3d kRegion{0.0, 0.20, 0.0};
const Eigen::Vector3d kBowl{0.11, 0.0, 0.0};
constexpr double kCupHalfZ = 0.055;  // the cup's centre stands this high on the table
constexpr int kParticles = 12;

std::string ParticleName(int i) {
  char name[16];
  std::snprintf(name, sizeof name, "particle_%02d", i);
  return name;
}

// Particle i resting on the bowl floor (a 4 × 3 grid, 30 mm pitch).
Eigen::Vector3d InBowl(int i) {
  return kBowl + Eigen::Vector3d(0.03 * (i % 4) - 0.045, 0.03 * (i / 4) - 0.03, 0.006 + 0.0075);
}
// Particle i lying on the table far from everything (spilled).
Eigen::Vector3d OnTable(int i) { return {0.30, -0.30 + 0.03 * i, 0.0075}; }

// Hand-made state: the cup's centre at `cup`, tilted by `tilt` rad about world x; particle
// i at particles[i]; everything at rest, the arm where it is (at home).
void Arrange(PandaEnv& env, const Eigen::Vector3d& cup, double tilt,
             const std::vector<Eigen::Vector3d>& particles) {
  env.EditState([&](const mjModel* m, mjData* d, const PandaArm&) {
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0;
    const int adr = env.model().JointQposAdr("container_free");
    const double pose[7] = {cup.x(), cup.y(), cup.z(), std::cos(tilt / 2), std::sin(tilt / 2), 0, 0};
    std::copy(pose, pose + 7, d->qpos + adr);
    for (int i = 0; i < kParticles; ++i) {
      const int p = env.model().JointQposAdr(ParticleName(i) + "_free");
      const double q[7] = {particles[i].x(), particles[i].y(), particles[i].z(), 1, 0, 0, 0};
      std::copy(q, q + 7, d->qpos + p);
    }
  });
}

std::vector<Eigen::Vector3d> All(Eigen::Vector3d (*where)(int)) {
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < kParticles; ++i) out.push_back(where(i));
  return out;
}

void HoldStill(PandaEnv& env, int steps) {
  for (int i = 0; i < steps; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
}

// Per demonstration: at most 2 particles spilled; the cup does not slip in the hand from the
// lift to the release (carried, tilted 135°, shaken by the pour, righted, carried,
// lowered); for the first layout, the demonstrated order.
void CheckDemo(const PandaLayout& l, const EpisodeRecord& rec, const PandaEnv& env) {
  const auto& schema = T().info().schema;
  const int tcp = schema.OffsetOf("tcp_pos"), tq = schema.OffsetOf("tcp_quat"),
            cup = schema.OffsetOf("container_pos"), cq = schema.OffsetOf("container_quat");
  const int lifted = T().info().PredicateIndex("container_lifted"),
            upright = T().info().PredicateIndex("container_upright");
  const int in_bowl = T().info().MetricIndex("particles_in_bowl");
  EXPECT_GE(env.Metric("particles_in_bowl"), 10) << l.id;
  EXPECT_LE(env.Metric("particles_spilled"), 2) << l.id;

  // the cup's pose in the TCP frame while it is lifted (obs[t + 1] follows action t):
  // its drift from the grasp over the whole hold (tilted 135°, shaken by the pour,
  // righted), and within each upright carry (to the bowl, to the region) from its start
  double hold_slip = 0, carry_slip = 0, turn = 0;
  bool held = false, carrying = false, poured_while_held = false;
  int carries = 0;
  Eigen::Vector3d grasp = Eigen::Vector3d::Zero(), carry_ref = Eigen::Vector3d::Zero();
  Eigen::Quaterniond grasp_rot = Eigen::Quaterniond::Identity();
  for (size_t t = 0; t + 1 < rec.obs.size(); ++t) {
    if (!rec.predicates[t][lifted]) {
      carrying = false;
      continue;
    }
    const auto& o = rec.obs[t + 1];
    const Eigen::Quaterniond qt(o[tq], o[tq + 1], o[tq + 2], o[tq + 3]);
    const Eigen::Quaterniond qc(o[cq], o[cq + 1], o[cq + 2], o[cq + 3]);
    const Eigen::Vector3d d(o[cup] - o[tcp], o[cup + 1] - o[tcp + 1], o[cup + 2] - o[tcp + 2]);
    const Eigen::Vector3d in_tcp = qt.conjugate() * d;
    const Eigen::Quaterniond rel = qt.conjugate() * qc;
    if (!held) {
      grasp = in_tcp;
      grasp_rot = rel;
    }
    held = true;
    hold_slip = std::max(hold_slip, (in_tcp - grasp).norm());
    turn = std::max(turn, grasp_rot.angularDistance(rel));
    const bool upright_carry = rec.predicates[t][upright] != 0;
    if (upright_carry && !carrying) {
      carry_ref = in_tcp;
      ++carries;
    }
    carrying = upright_carry;
    if (carrying) carry_slip = std::max(carry_slip, (in_tcp - carry_ref).norm());
    poured_while_held = poured_while_held || rec.metrics[t][in_bowl] >= 10;
  }
  EXPECT_TRUE(held && poured_while_held) << l.id;
  EXPECT_EQ(carries, 2) << l.id;     // full to the bowl, empty to the region
  EXPECT_LT(carry_slip, 2e-3) << l.id;  // measured: 0.39 mm
  EXPECT_LT(hold_slip, 3e-3) << l.id;   // measured: 2.5 mm, 1.4 mm of it while tilting
  EXPECT_LT(turn, 0.035) << l.id;       // 2°; measured 0.56°
  std::printf("%s: success at step %d, cup drift in the hand %.2f mm (upright carries %.2f mm), "
              "%.2f deg, %d in the bowl\n",
              l.id.c_str(), rec.success_step, 1e3 * hold_slip, 1e3 * carry_slip, turn * 180 / M_PI,
              static_cast<int>(env.Metric("particles_in_bowl")));

  if (l.id == T().DemoLayouts(1)[0].id) {
    // the demonstrated order: first step at which each predicate holds
    const auto& preds = T().info().predicates;
    for (size_t k = 0; k < preds.size(); ++k) {
      for (size_t t = 0; t < rec.predicates.size(); ++t) {
        if (!rec.predicates[t][k]) continue;
        std::printf("  %s first at step %zu\n", preds[k].name.c_str(), t + 1);
        break;
      }
    }
  }
}

TaskChecks Checks() {
  TaskChecks c;
  c.task = "pour-and-return";
  c.start_layouts = [](const LongHorizonTask& t) { return std::vector<PandaLayout>{t.DemoLayouts(3)[2]}; };
  c.start_true = {"container_upright", "particles_in_container"};
  c.start_false = {"container_grasped",   "container_lifted",        "container_over_bowl",
                   "container_over_region", "container_in_region", "particles_in_bowl_ge_10",
                   "container_empty",     "success"};
  c.check_start = [](const PandaEnv& env, const PandaLayout& l) {
    const Eigen::Vector3d cup = env.FieldVec3("container_pos");
    const Eigen::Vector3d expected = kStartMark + Eigen::Vector3d(l.offsets[0], l.offsets[1], kCupHalfZ);
    EXPECT_LT((cup - expected).norm(), 5e-4);
    EXPECT_NEAR(env.Metric("container_elevation"), 0.0, 5e-4);
    EXPECT_NEAR(env.Metric("container_tilt"), 0.0, 2e-3);
    EXPECT_NEAR(env.Metric("container_region_dist"), (cup - kRegion).head<2>().norm(), 1e-12);
    EXPECT_NEAR(env.Metric("container_bowl_dist"), (cup - kBowl).head<2>().norm(), 1e-12);
    EXPECT_EQ(env.Metric("particles_in_container"), 12);
    EXPECT_EQ(env.Metric("particles_in_bowl"), 0);
    EXPECT_EQ(env.Metric("particles_spilled"), 0);
    EXPECT_GT(env.Metric("gripper_width"), 0.075);  // open at home
    EXPECT_LT((env.FieldVec3("bowl_pos") - (kBowl + Eigen::Vector3d(0, 0, 0.006))).norm(), 1e-12);
    EXPECT_LT((env.FieldVec3("region_pos") - kRegion).norm(), 1e-12);
    EXPECT_EQ(env.Field("particles_in_bowl")[0], 0);
    EXPECT_EQ(env.Field("particles_in_container")[0], 12);
  };
  // nothing moves while the robot holds still for 3 s: the cup stands, the spheres stay in
  c.still_steps = 60;
  c.still_fields = {{"container_pos", 2e-4}};
  c.check_still = [](const PandaEnv& env) {
    EXPECT_TRUE(env.Predicate("particles_in_container"));
    EXPECT_LT(env.Metric("container_tilt"), 2e-3);
  };
  // three layouts here (the particles make each episode ~6 s of CPU); all 12
  // demonstration layouts are solved and replayed through the IK by panda_demos_test
  c.demo_layouts = 3;
  c.max_success_step = 500;  // measured: 433-442
  c.check_demo = CheckDemo;
  c.ik_replay = {0};
  c.accepted_goals = {{"container_in_region", "particles_in_container"}};
  c.rejected_goals = {
      {{"container_in_region", "container_grasped"}, "needs the cup released"},
      {{"particles_in_container", "particles_in_bowl_ge_10"}, "contradicts pouring"},
      {{"container_over_bowl", "container_over_region"}, "over the bowl and over its region"},
      {{"container_flying"}, "unknown goal predicate 'container_flying'"},
  };
  // (PandaCasesTest.PlannerSolvesASampleOfEverySuite runs the first two of each suite)
  c.solved_cases = {"composition/return-after-particles-in-bowl"};
  return c;
}

INSTANTIATE_TEST_SUITE_P(PourAndReturn, PandaTaskTest, ::testing::Values(Checks()));

TEST(PandaPourAndReturnTest, PredicatesAndMetricsOnHandMadeStates) {
  PandaEnv env(T(), T().NominalLayout());
  const Eigen::Vector3d in_region = kRegion + Eigen::Vector3d(0.01, -0.015, kCupHalfZ);
  // the goal: the empty cup stands upright in its region, all particles in the bowl
  Arrange(env, in_region, 0, All(InBowl));
  EXPECT_TRUE(env.Predicate("container_in_region"));
  EXPECT_TRUE(env.Predicate("container_upright"));
  EXPECT_TRUE(env.Predicate("particles_in_bowl_ge_10"));
  EXPECT_TRUE(env.Predicate("container_empty"));
  EXPECT_FALSE(env.Predicate("particles_in_container"));
  EXPECT_FALSE(env.Predicate("container_grasped"));
  EXPECT_FALSE(env.Predicate("container_over_region"));  // resting, not held
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.success_step(), 0);
  EXPECT_EQ(env.Metric("particles_in_bowl"), 12);
  EXPECT_EQ(env.Metric("particles_spilled"), 0);
  EXPECT_NEAR(env.Metric("container_region_dist"), std::hypot(0.01, 0.015), 1e-9);
  EXPECT_NEAR(env.Metric("container_lift"), 0.0, 1e-12);  // episode memory restarts at an edit
  HoldStill(env, 20);  // it stays so
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.Metric("particles_in_bowl"), 12);
  EXPECT_EQ(env.warning_count(), 0);

  // exactly ten in the bowl (two spilled) is enough, nine is not
  std::vector<Eigen::Vector3d> ten = All(InBowl);
  ten[10] = OnTable(10);
  ten[11] = OnTable(11);
  Arrange(env, in_region, 0, ten);
  EXPECT_TRUE(env.success());
  EXPECT_EQ(env.Metric("particles_spilled"), 2);
  std::vector<Eigen::Vector3d> nine = ten;
  nine[9] = OnTable(9);
  Arrange(env, in_region, 0, nine);
  EXPECT_FALSE(env.Predicate("particles_in_bowl_ge_10"));
  EXPECT_FALSE(env.success());
  // a particle above the bowl's rim is not in it
  std::vector<Eigen::Vector3d> high = ten;
  high[0].z() = 0.05;
  Arrange(env, in_region, 0, high);
  EXPECT_EQ(env.Metric("particles_in_bowl"), 9);

  // the cup outside the region's tolerance (26 mm off along y), lifted 12 mm, or tilted 15°
  Arrange(env, in_region + Eigen::Vector3d(-0.01, -0.011, 0), 0, All(InBowl));
  EXPECT_FALSE(env.Predicate("container_in_region"));
  EXPECT_FALSE(env.success());
  Arrange(env, in_region + Eigen::Vector3d(0, 0, 0.012), 0, All(InBowl));
  EXPECT_FALSE(env.Predicate("container_in_region"));  // not resting on the table
  EXPECT_NEAR(env.Metric("container_elevation"), 0.012, 1e-9);
  Arrange(env, in_region + Eigen::Vector3d(0, 0, 0.01), 15.0 * M_PI / 180, All(InBowl));
  EXPECT_FALSE(env.Predicate("container_upright"));
  EXPECT_NEAR(env.Metric("container_tilt"), 15.0 * M_PI / 180, 1e-9);
  EXPECT_FALSE(env.success());
  Arrange(env, in_region, 8.0 * M_PI / 180, All(InBowl));
  EXPECT_TRUE(env.Predicate("container_upright"));  // within 10°

  // held-cup predicates need the fingers on it: a cup floating over the bowl or over its
  // region, untouched, is neither over_bowl nor over_region nor lifted
  Arrange(env, kBowl + Eigen::Vector3d(0, 0, kCupHalfZ + 0.08), 0, All(OnTable));
  EXPECT_FALSE(env.Predicate("container_over_bowl"));
  EXPECT_FALSE(env.Predicate("container_lifted"));
  EXPECT_EQ(env.Metric("particles_spilled"), 12);
  EXPECT_TRUE(env.Predicate("container_empty"));
  EXPECT_NEAR(env.Metric("container_bowl_dist"), 0.0, 1e-12);
  Arrange(env, kRegion + Eigen::Vector3d(0, 0, kCupHalfZ + 0.05), 0, All(OnTable));
  EXPECT_FALSE(env.Predicate("container_over_region"));
  EXPECT_FALSE(env.Predicate("container_in_region"));
}

TEST(PandaPourAndReturnTest, PlannerStopsAtItsGoal) {
  const CaseSpec c = FindCase(T(), "task/prefix-grasp-lift");
  // grasp and lift only: once lifted, the planner holds the full cup still
  PandaEnv env(T(), c.layout);
  PrepareCase(env, c);
  auto planner = T().MakePlanner(c.goal);
  planner->Reset(env);
  while (!GoalHolds(env, c.goal) && env.step_count() < 300) env.Step(planner->Act(env));
  ASSERT_TRUE(GoalHolds(env, c.goal)) << env.step_count();
  EXPECT_LT(env.step_count(), 150);  // measured: 82
  // it finishes the lift to its travel height (about 30 steps) and then holds still
  for (int i = 0; i < 40; ++i) env.Step(planner->Act(env));
  const Eigen::Vector3d cup = env.FieldVec3("container_pos");
  for (int i = 0; i < 20; ++i) {
    env.Step(planner->Act(env));
    EXPECT_TRUE(env.Predicate("container_lifted"));
  }
  EXPECT_TRUE(env.Predicate("particles_in_container"));
  EXPECT_TRUE(env.Predicate("container_upright"));
  EXPECT_LT((env.FieldVec3("container_pos") - cup).norm(), 0.003);
  EXPECT_EQ(env.warning_count(), 0);
}

}  // namespace
}  // namespace appl::tasks::panda
