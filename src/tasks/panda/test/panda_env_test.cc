// The long-horizon environment framework, exercised on drawer-exchange: schema and
// observation, exact reset and restore, input errors, layouts.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <set>

#include "appl/core/rng.h"
#include "appl/sim/model.h"
#include "appl/sim/state.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::tasks::panda {
namespace {

const LongHorizonTask& T() { return FindLongHorizonTask("drawer-exchange"); }

bool BitEqual(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

TEST(PandaEnvTest, RegistryListsTheSuite) {
  // The suite's tasks, each once; the unknown-name error lists them.
  const auto names = LongHorizonTaskNames();
  ASSERT_FALSE(names.empty());
  EXPECT_EQ(names[0], "drawer-exchange");
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
  for (const auto& n : names) EXPECT_EQ(FindLongHorizonTask(n).name(), n);
  APPL_EXPECT_THROWS_MESSAGE(FindLongHorizonTask("drawer-swap"), Error,
                             "unknown long-horizon task 'drawer-swap' (known: drawer-exchange");
}

TEST(PandaEnvTest, ObservationStartsWithTheRobotBlock) {
  const auto& info = T().info();
  const auto& fields = info.schema.fields();
  const std::vector<std::string> robot = {"joint_pos", "joint_vel", "finger_pos", "tcp_pos",
                                          "tcp_quat"};
  for (size_t i = 0; i < robot.size(); ++i) EXPECT_EQ(fields[i].name, robot[i]);
  EXPECT_EQ(info.schema.OffsetOf(fields[robot.size()].name), kRobotObsDim);
  EXPECT_EQ(info.schema.dim(), 47);
  for (const auto& f : fields) EXPECT_FALSE(f.meaning.empty()) << f.name;
  EXPECT_EQ(info.predicates.back().name, "success");
  EXPECT_EQ(info.max_steps, 5000);
  std::set<std::string> names;
  for (const auto& m : info.metrics) EXPECT_TRUE(names.insert(m.name).second) << m.name;
  for (const auto& p : info.predicates) EXPECT_TRUE(names.insert(p.name).second) << p.name;

  sim::InstallMujocoHandlers();
  const int compile_warnings = sim::GlobalWarningCount();
  PandaEnv env(T(), T().NominalLayout());
  EXPECT_EQ(sim::GlobalWarningCount(), compile_warnings);  // the scene compiles cleanly
  ASSERT_EQ(static_cast<int>(env.observation().size()), info.schema.dim());
  EXPECT_EQ(env.settle_warnings(), 0);
  // at rest after settling, read back through the schema
  const auto q = env.Field("joint_pos");
  for (int i = 0; i < kArmDof; ++i) EXPECT_NEAR(q[i], PandaSpec::kRest[i], 1e-6);
  EXPECT_NEAR(env.Field("finger_pos")[0], 0.04, 1e-4);
  EXPECT_LT((env.FieldVec3("tcp_pos") - Eigen::Vector3d(0, 0, 0.1698)).norm(), 1e-3);
  const auto quat = env.Field("tcp_quat");  // rest orientation: 180° about world x
  EXPECT_NEAR(std::abs(quat[1]), 1.0, 1e-5);
  EXPECT_EQ(env.step_count(), 0);
  EXPECT_FALSE(env.success());
  EXPECT_FALSE(env.done());
}

TEST(PandaEnvTest, ResetAndRestoreAreBitExact) {
  PandaEnv env(T(), T().SampleLayout(DeriveSeed("panda-env", 1), "t1"));
  auto planner = T().MakePlanner();
  RunOptions run;
  run.max_steps = 200;  // through the drawer pull
  run.record_states = true;
  const EpisodeRecord rec = RunEpisode(env, *planner, run);
  ASSERT_EQ(rec.steps, 200);
  const std::vector<double> final_obs = env.observation();
  // reset gives the initial state and observation back
  env.Reset();
  EXPECT_TRUE(BitEqual(env.GetState(), env.initial_state()));
  EXPECT_TRUE(BitEqual(env.observation(), rec.obs[0]));
  // restoring the state at step 120 and replaying the recorded actions ends bit-identically
  env.SetState(rec.states[120]);
  EXPECT_TRUE(BitEqual(env.observation(), rec.obs[120]));
  for (int t = 120; t < 200; ++t) env.Step(rec.actions[t]);
  EXPECT_TRUE(BitEqual(env.GetState(), rec.final_state));
  EXPECT_TRUE(BitEqual(env.observation(), final_obs));
  EXPECT_EQ(env.step_count(), 80);  // the counter restarts at a restore
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(PandaEnvTest, BadInputIsRejectedWithItsName) {
  PandaEnv env(T(), T().NominalLayout());
  PandaAction a = PandaAction::FromPose({0, 0, 0.2}, TcpDown(0), 1.0);
  a.gripper = -1.5;
  APPL_EXPECT_THROWS_MESSAGE(env.Step(a), Error, "action gripper: expected a value in [-1, 1]");
  a.gripper = 1;
  a.rot6d = {0, 0, 1, 0, 0, 3};
  APPL_EXPECT_THROWS_MESSAGE(env.Step(a), Error, "rot6d: the two columns are parallel");
  EXPECT_EQ(env.step_count(), 0);
  APPL_EXPECT_THROWS_MESSAGE(
      env.Metric("lift"), Error,
      "task 'drawer-exchange' has no metric 'lift' (known: drawer_disp, gripper_width");
  APPL_EXPECT_THROWS_MESSAGE(env.Predicate("open"), Error,
                             "has no predicate 'open' (known: drawer_open, drawer_closed");
  APPL_EXPECT_THROWS_MESSAGE(env.FieldVec3("drawer_disp"), Error,
                             "observation field 'drawer_disp' has dim 1; expected 3");
  APPL_EXPECT_THROWS_MESSAGE(env.SetState({1.0, 2.0}), Error, "simulator state has 2 values");
}

TEST(PandaEnvTest, LayoutsAreValidatedSampledAndSerialized) {
  PandaLayout l = T().NominalLayout();
  EXPECT_EQ(l.offsets, std::vector<double>(4, 0.0));
  l.task = "buffer-exchange";
  APPL_EXPECT_THROWS_MESSAGE(
      PandaEnv(T(), l), Error,
      "layout 'nominal' belongs to task 'buffer-exchange', not 'drawer-exchange'");
  l = T().NominalLayout();
  l.offsets.pop_back();
  APPL_EXPECT_THROWS_MESSAGE(T().ValidateLayout(l), Error, "has 3 offsets; expected 4");
  l.offsets = {0, NAN, 0, 0};
  APPL_EXPECT_THROWS_MESSAGE(T().ValidateLayout(l), Error, "offset red_dy = nan");
  // sampling: deterministic, within the demonstrated half-widths, seeds differ
  const PandaLayout a = T().SampleLayout(42, "a"), b = T().SampleLayout(42, "b"),
                    c = T().SampleLayout(43, "c");
  EXPECT_EQ(a.offsets, b.offsets);
  EXPECT_NE(a.offsets, c.offsets);
  for (size_t i = 0; i < a.offsets.size(); ++i) {
    EXPECT_LE(std::abs(a.offsets[i]), T().info().layout_vars[i].half_width);
  }
  const PandaLayout back = PandaLayout::FromJson(a.ToJson());
  EXPECT_EQ(back.offsets, a.offsets);
  EXPECT_EQ(back.id, "a");
  EXPECT_EQ(back.seed, 42u);
  APPL_EXPECT_THROWS_MESSAGE(PandaLayout::FromJson({{"task", "x"}}), Error, "missing key 'id'");
  // the same layout builds the same scene
  EXPECT_EQ(T().BuildScene(a), T().BuildScene(b));
  EXPECT_NE(T().BuildScene(a), T().BuildScene(c));
}

TEST(PandaEnvTest, RunStopsAtTheRequestedCap) {
  PandaEnv env(T(), T().NominalLayout());
  auto planner = T().MakePlanner();
  RunOptions run;
  run.max_steps = 25;
  const EpisodeRecord rec = RunEpisode(env, *planner, run);
  EXPECT_EQ(rec.steps, 25);
  EXPECT_FALSE(rec.success);
  EXPECT_EQ(rec.actions.size(), 25u);
  EXPECT_EQ(rec.commands.size(), 25u);
  // the reached pose of a joint command is its forward kinematics
  const Eigen::Isometry3d t = env.ik().kinematics().Tcp(JointTargets(rec.commands)[10]);
  EXPECT_LT((Eigen::Vector3d(rec.realized[10].data()) - t.translation()).norm(), 1e-12);
}

}  // namespace
}  // namespace appl::tasks::panda
