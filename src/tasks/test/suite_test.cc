// Behaviour every task of the single-skill suite must have, checked for all of them.
#include <gtest/gtest.h>

#include <map>

#include "appl/core/rng.h"
#include "appl/sim/image.h"
#include "appl/sim/renderer.h"
#include "appl/sim/state.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/evaluate.h"
#include "appl/tasks/registry.h"
#include "appl/tasks/scene.h"
#include "appl/testing/expect_throws.h"
#include "appl/testing/tasks.h"

namespace appl::tasks {
namespace {

class SuiteTest : public ::testing::TestWithParam<std::string> {
 protected:
  const SingleSkillTask& task() const { return FindSingleSkillTask(GetParam()); }
};

// The paper's D (dimension of one observation) per task.
const std::map<std::string, int> kPaperDim = {
    {"pick-place-wall", 45}, {"assembly", 42}, {"drawer-open", 41},
    {"door-open", 41},       {"peg-insert-side", 42}, {"stick-push", 39}};

TEST_P(SuiteTest, SchemaMatchesPaperDimension) {
  const auto& info = task().info();
  ASSERT_TRUE(kPaperDim.count(info.name));
  EXPECT_EQ(info.schema.dim(), kPaperDim.at(info.name));
  SingleSkillEnv env(task(), task().Layouts("dev")[0]);
  EXPECT_EQ(static_cast<int>(env.observation().size()), info.schema.dim());
  EXPECT_EQ(info.metrics.back().name, "success");
  EXPECT_EQ(env.metrics().size(), info.metrics.size());
  for (const auto& f : info.schema.fields()) EXPECT_FALSE(f.meaning.empty()) << f.name;
}

TEST_P(SuiteTest, RandomActionsRaiseNoSimulatorWarnings) {
  // A sample of layouts from every cell, driven by random actions.
  Rng rng(DeriveSeed("suite-warnings", 0));
  for (const Layout& l : task().Layouts("dev")) {
    if (l.index % 6 != 0) continue;
    SingleSkillEnv env(task(), l);
    for (int t = 0; t < 150; ++t) {
      env.Step({rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1)});
      for (double v : env.observation()) ASSERT_TRUE(std::isfinite(v));
    }
    EXPECT_EQ(env.warning_count(), 0) << l.Id() << ": " << env.warning_summary();
  }
}

TEST_P(SuiteTest, InitialObservationIsConsistent) {
  SingleSkillEnv env(task(), task().Layouts("test")[7]);
  const auto& schema = task().info().schema;
  const auto& o = env.observation();
  // at reset the previous block equals the current block
  for (int i = 0; i < 18; ++i) EXPECT_EQ(o[i], o[18 + i]) << schema.fields()[0].name;
  // the hand starts at the home position
  const auto hand = env.Field("hand_pos");
  EXPECT_NEAR(hand[0], 0.0, 1e-9);
  EXPECT_NEAR(hand[1], 0.6, 1e-9);
  EXPECT_NEAR(hand[2], 0.2 + GripperSpec::kTcpOffsetZ, 1e-9);
  EXPECT_DOUBLE_EQ(env.Field("gripper_aperture")[0], 1.0);
  EXPECT_FALSE(env.success());
}

TEST_P(SuiteTest, ResetAndRestoreAreBitExact) {
  SingleSkillEnv env(task(), task().Layouts("dev")[3]);
  auto expert = task().MakeExpert();
  const EpisodeRecord a = RunEpisode(env, *expert, DemoRecording());
  const EpisodeRecord b = RunEpisode(env, *expert);
  ASSERT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.obs, b.obs);
  EXPECT_EQ(a.final_state, b.final_state);
  // Restoring a mid-episode state and replaying the same actions gives the same states.
  const int k = a.steps / 2;
  env.SetState(a.states[k]);
  for (int t = k; t < a.steps; ++t) {
    env.Step(a.actions[t]);
    const auto& want = t + 1 < a.steps ? a.states[t + 1] : a.final_state;
    ASSERT_EQ(sim::MaxAbsDiff(env.GetState(), want), 0.0) << "step " << t;
  }
}

TEST_P(SuiteTest, ExpertSolvesDevSampleOfEverySplit) {
  // Two dev states per cell; the full check over 200 fresh states per group is
  // `appl expert --split fresh` (see README).
  std::vector<Layout> sample;
  std::map<Cell, int> taken;
  for (const Layout& l : task().Layouts("dev"))
    if (taken[l.cell]++ < 2) sample.push_back(l);
  const auto outcomes = RunLayouts(task(), sample, [&] { return task().MakeExpert(); }, 2);
  for (const auto& o : outcomes) {
    EXPECT_TRUE(o.success) << o.layout.Id() << " failed after " << o.steps << " steps";
    EXPECT_EQ(o.warnings, 0) << o.layout.Id();
  }
}

TEST_P(SuiteTest, LayoutOfAnotherTaskOrOutsideItsCellIsRejected) {
  Layout l = task().Layouts("dev")[0];
  Layout wrong = l;
  wrong.task = "no-such-task";
  APPL_EXPECT_THROWS_MESSAGE(SingleSkillEnv(task(), wrong), Error, "belongs to task 'no-such-task'");
  l.factors[0] = task().info().factors[0].ext_high.hi + 1.0;
  APPL_EXPECT_THROWS_MESSAGE(SingleSkillEnv(task(), l), Error, "is outside cell LL's interval");
}

TEST_P(SuiteTest, RenderingIsNonBlankAndShowsObjectMotion) {
  SingleSkillEnv env(task(), task().Layouts("dev")[0]);
  sim::Renderer renderer(env.m(), 160, 120);
  std::vector<sim::Image> before;
  for (const auto& cam : kCameraNames) {
    before.push_back(renderer.Render(env.d(), cam));
    EXPECT_GT(sim::PixelStdDev(before.back()), 5.0) << cam;
  }
  // Move the task's first movable object (the first joint that is not the gripper's).
  std::string joint;
  for (int j = 0; j < env.m()->njnt && joint.empty(); ++j) {
    const std::string name = mj_id2name(env.m(), mjOBJ_JOINT, j);
    if (name.rfind("hand_", 0) != 0 && name.rfind("finger_", 0) != 0) joint = name;
  }
  ASSERT_FALSE(joint.empty());
  const int adr = env.model().JointQposAdr(joint);
  std::vector<double> q(env.d()->qpos + adr,
                        env.d()->qpos + adr + (env.m()->jnt_type[env.model().JointId(joint)] == mjJNT_FREE ? 7 : 1));
  q[0] += env.m()->jnt_type[env.model().JointId(joint)] == mjJNT_HINGE ? -0.6 : 0.06;
  testing::SetJointQpos(env, joint, q);
  double changed = 0;
  for (size_t c = 0; c < kCameraNames.size(); ++c)
    changed = std::max(changed, sim::MeanAbsDiff(before[c], renderer.Render(env.d(), kCameraNames[c])));
  EXPECT_GT(changed, 0.2) << "moving joint " << joint << " did not change any camera's image";
}

std::vector<std::string> Names() { return TaskNames(Suite::kSingleSkill); }

INSTANTIATE_TEST_SUITE_P(AllTasks, SuiteTest, ::testing::ValuesIn(Names()),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

}  // namespace
}  // namespace appl::tasks
