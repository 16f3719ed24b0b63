#include "appl/tasks/panda/cases.h"

#include <gtest/gtest.h>

#include <cmath>

#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/expect_throws.h"

namespace appl::tasks::panda {
namespace {

TEST(PandaCasesTest, HalvingRule) {
  EXPECT_DOUBLE_EQ(HalveOutOfRange(0.005, 0.012), 0.005);   // inside: unchanged
  EXPECT_DOUBLE_EQ(HalveOutOfRange(0.030, 0.012), 0.021);   // 12 + (30 − 12)/2
  EXPECT_DOUBLE_EQ(HalveOutOfRange(-0.030, 0.012), -0.021);
}

TEST(PandaCasesTest, MotionLayoutsPushEveryManipulatedObjectOutOfRange) {
  for (const auto* task : LongHorizonTasks()) {
    const auto a = MotionOodLayouts(*task), b = MotionOodLayouts(*task);
    ASSERT_EQ(a.size(), 8u);
    const auto& vars = task->info().layout_vars;
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a[i].offsets, b[i].offsets);
      std::map<std::string, int> out_of_range;
      for (size_t k = 0; k < vars.size(); ++k) {
        const double o = std::fabs(a[i].offsets[k]);
        if (o > vars[k].half_width) {
          ++out_of_range[vars[k].object];
          EXPECT_GE(o, 0.013 - 1e-12) << task->name() << " " << vars[k].name;
          EXPECT_LE(o, 0.0275 + 1e-12) << task->name() << " " << vars[k].name;
          EXPECT_FALSE(vars[k].object.empty()) << "a fixture variable left its range";
        }
      }
      for (const auto& v : vars)
        if (!v.object.empty()) EXPECT_EQ(out_of_range[v.object], 1) << task->name() << " " << v.object;
    }
  }
}

TEST(PandaCasesTest, FrozenCaseFilesMatchTheGenerator) {
  for (const auto* task : LongHorizonTasks()) {
    const std::string path = std::string(APPL_SOURCE_DIR) + "/cases/" + task->name() + ".json";
    const auto frozen = ReadCaseFile(path);
    const auto generated = GenerateCases(*task);
    ASSERT_EQ(frozen.size(), generated.size()) << path << " is stale: regenerate with appl cases --write";
    for (size_t i = 0; i < frozen.size(); ++i) {
      EXPECT_EQ(frozen[i].ToJson(), generated[i].ToJson())
          << path << " differs at case " << generated[i].id << ": regenerate with appl cases --write";
    }
  }
}

TEST(PandaCasesTest, CasesRoundTripAndBadCasesAreNamed) {
  const auto& task = FindLongHorizonTask("drawer-exchange");
  CaseSpec c;
  c.task = task.name();
  c.suite = "composition";
  c.id = "composition/test";
  c.description = "test";
  c.layout = task.NominalLayout();
  c.start.joints = {{"drawer_slide", 0.3}};
  c.start.placements = {{"blue", {0.3, 0.1, 0.02}}};
  c.goal = {"drawer_open"};
  const CaseSpec back = CaseSpec::FromJson(c.ToJson(), "t");
  EXPECT_EQ(back.ToJson(), c.ToJson());
  EXPECT_NO_THROW(ValidateCase(task, c));
  CaseSpec bad = c;
  bad.goal = {"drawer_opened"};
  APPL_EXPECT_THROWS_MESSAGE(ValidateCase(task, bad), Error, "has no predicate 'drawer_opened'");
  bad = c;
  bad.start.joints = {{"drawer_hinge", 0.1}};
  APPL_EXPECT_THROWS_MESSAGE(ValidateCase(task, bad), Error, "model has no joint named 'drawer_hinge'");
  bad = c;
  bad.start.placements = {{"blue", {0.3, 0.1}}};
  APPL_EXPECT_THROWS_MESSAGE(ValidateCase(task, bad), Error, "expected 3 (position) or 7");
  bad = c;
  bad.suite = "motions";
  APPL_EXPECT_THROWS_MESSAGE(ValidateCase(task, bad), Error, "suite 'motions' is unknown");
}

TEST(PandaCasesTest, PrepareSetsJointsAndPlacementsAndSendsTheArmHome) {
  const auto& task = FindLongHorizonTask("drawer-exchange");
  CaseSpec c;
  c.task = task.name();
  c.suite = "task";
  c.id = "task/test";
  c.description = "test";
  c.layout = task.NominalLayout();
  c.start.joints = {{"drawer_slide", 0.3}};
  c.goal = {"drawer_open"};
  PandaEnv env(task, c.layout);
  PrepareCase(env, c);
  EXPECT_EQ(env.step_count(), 0);
  EXPECT_NEAR(env.Metric("drawer_disp"), 0.3, 2e-3);
  EXPECT_TRUE(GoalHolds(env, c.goal));
  EXPECT_EQ(env.warning_count(), 0);
  const auto q = env.Field("joint_pos");
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(q[i], PandaSpec::Rest()[i], 1e-3) << i;
}

TEST(PandaCasesTest, PlannerSolvesASampleOfEverySuite) {
  for (const auto* task : LongHorizonTasks()) {
    for (const char* suite : kCaseSuites) {
      const auto cases = CasesOf(*task, suite);
      // The first case of each suite (the tasks' PlannerSolvesCases run more of them, and
      // appl planner --task T --suite all runs every one).
      for (size_t i = 0; i < cases.size() && i < 1; ++i) {
        const CaseOutcome o = RunPlannerOnCase(*task, cases[i]);
        EXPECT_TRUE(o.success) << task->name() << " " << cases[i].id << " after " << o.steps << " steps";
        EXPECT_EQ(o.warnings, 0) << cases[i].id;
      }
    }
  }
}

}  // namespace
}  // namespace appl::tasks::panda
