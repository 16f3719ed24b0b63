// The checks every long-horizon task passes (see panda_task_test.h), instantiated once per
// task in its panda_<task>_test.cc.
#include "panda_task_test.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "appl/testing/expect_throws.h"

namespace appl::tasks::panda {

CaseSpec FindCase(const LongHorizonTask& task, const std::string& id) {
  for (auto& c : GenerateCases(task))
    if (c.id == id) return c;
  ADD_FAILURE() << task.name() << " has no case " << id;
  return GenerateCases(task).front();
}

Eigen::Vector3d InTcpFrame(const PandaEnv& env, const std::string& field) {
  return env.arm().TcpRot(env.d()).transpose() * (env.FieldVec3(field) - env.FieldVec3("tcp_pos"));
}

namespace {

bool Contains(const std::vector<int>& v, int i) { return std::find(v.begin(), v.end(), i) != v.end(); }

TEST_P(PandaTaskTest, StartsAtRest) {
  const TaskChecks& p = GetParam();
  ASSERT_TRUE(p.start_layouts);
  for (const PandaLayout& l : p.start_layouts(T())) {
    PandaEnv env(T(), l);
    EXPECT_EQ(env.settle_warnings(), 0) << l.id;
    for (const auto& name : p.start_true) EXPECT_TRUE(env.Predicate(name)) << l.id << " " << name;
    for (const auto& name : p.start_false) EXPECT_FALSE(env.Predicate(name)) << l.id << " " << name;
    if (p.check_start) p.check_start(env, l);
    std::vector<Eigen::Vector3d> before;
    for (const auto& [field, tol] : p.still_fields) before.push_back(env.FieldVec3(field));
    for (int i = 0; i < p.still_steps; ++i) env.StepJoints(PandaSpec::Rest(), -1.0);
    for (size_t k = 0; k < p.still_fields.size(); ++k) {
      const auto& [field, tol] = p.still_fields[k];
      EXPECT_LT((env.FieldVec3(field) - before[k]).norm(), tol) << l.id << " " << field;
    }
    if (p.check_still) p.check_still(env);
    EXPECT_EQ(env.warning_count(), 0) << l.id;
  }
}

TEST_P(PandaTaskTest, PlannerSolvesTheDemonstrationLayouts) {
  const TaskChecks& p = GetParam();
  ASSERT_GT(p.demo_layouts, 0);
  int n = p.demo_layouts;
  for (int i : p.exact_replay) n = std::max(n, i + 1);
  for (int i : p.ik_replay) n = std::max(n, i + 1);
  const auto layouts = T().DemoLayouts(n);
  int solved = 0;
  for (int i = 0; i < n; ++i) {
    const bool demo = i < p.demo_layouts, exact = Contains(p.exact_replay, i), ik = Contains(p.ik_replay, i);
    if (!demo && !exact && !ik) continue;
    const PandaLayout& l = layouts[i];
    PandaEnv env(T(), l);
    auto planner = T().MakePlanner();
    const EpisodeRecord rec = RunEpisode(env, *planner);
    ASSERT_TRUE(rec.success) << l.id;
    if (demo) {
      solved += rec.success;
      EXPECT_EQ(rec.warnings, 0) << l.id << ": " << env.warning_summary();
      EXPECT_EQ(rec.inexact_steps, 0) << l.id;
      EXPECT_LT(rec.success_step, p.max_success_step) << l.id;
      if (p.check_demo) p.check_demo(l, rec, env);
    }
    if (exact) {
      // the commanded targets, replayed: the same episode, bit for bit
      ActionReplay targets(rec.actions);
      const EpisodeRecord again = RunEpisode(env, targets);
      EXPECT_TRUE(again.success) << l.id;
      EXPECT_EQ(again.success_step, rec.success_step) << l.id;
      EXPECT_EQ(0, std::memcmp(again.final_state.data(), rec.final_state.data(),
                               sizeof(double) * rec.final_state.size()))
          << l.id;
    }
    if (ik) {
      // the TCP poses the joint commands reach, replayed through the IK with the recorded
      // joint commands as its posture set (how demonstrations are replayed)
      PandaEnv fresh(T(), l);
      fresh.set_postures(PostureSet(JointTargets(rec.commands)));
      ActionReplay reached(rec.realized);
      RunOptions replay;
      replay.record = false;
      const EpisodeRecord rep = RunEpisode(fresh, reached, replay);
      EXPECT_TRUE(rep.success) << l.id;
      EXPECT_EQ(rep.warnings, 0) << l.id;
      EXPECT_LT(std::abs(rep.success_step - rec.success_step), 10) << l.id;
    }
  }
  EXPECT_EQ(solved, p.demo_layouts);
}

TEST_P(PandaTaskTest, PlannerRejectsGoalsItCannotPursue) {
  const TaskChecks& p = GetParam();
  for (const auto& goal : p.accepted_goals) {
    EXPECT_NO_THROW({
      auto planner = T().MakePlanner(goal);
      EXPECT_NE(planner, nullptr);
    });
  }
  for (const auto& [goal, message] : p.rejected_goals)
    APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner(goal), Error, message);
  // every task's planner needs a goal, and one of the task's predicates
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner(std::vector<std::string>{}), Error,
                             "needs at least one predicate");
  APPL_EXPECT_THROWS_MESSAGE(T().MakePlanner({"no_such_predicate"}), Error,
                             "unknown goal predicate 'no_such_predicate'");
}

TEST_P(PandaTaskTest, PlannerSolvesCases) {
  const TaskChecks& p = GetParam();
  EXPECT_EQ(CasesOf(T(), "task").size(), p.task_cases);
  EXPECT_EQ(CasesOf(T(), "composition").size(), p.composition_cases);
  const int cap = p.case_steps > 0 ? p.case_steps : T().info().max_steps;
  for (const auto& id : p.solved_cases) {
    const CaseSpec c = FindCase(T(), id);
    ValidateCase(T(), c);
    PandaEnv env(T(), c.layout);
    PrepareCase(env, c);
    EXPECT_FALSE(GoalHolds(env, c.goal)) << id;
    if (p.start_case) p.start_case(c, env);
    auto planner = T().MakePlanner(c.goal);
    planner->Reset(env);
    while (!GoalHolds(env, c.goal) && env.step_count() < cap) {
      env.Step(planner->Act(env));
      if (p.during_case) p.during_case(c, env);
    }
    EXPECT_TRUE(GoalHolds(env, c.goal)) << id << " after " << env.step_count() << " steps";
    EXPECT_EQ(env.warning_count(), 0) << id << ": " << env.warning_summary();
    if (p.after_case) p.after_case(c, env);
  }
}

}  // namespace
}  // namespace appl::tasks::panda
