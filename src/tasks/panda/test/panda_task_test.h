// The checks every long-horizon task passes, as one parameterized test (panda_task_test.cc)
// over the five tasks.  Each task's test file (panda_<task>_test.cc) instantiates it with
// its TaskChecks: the expectations that differ by task only in their values (which
// predicates hold at the start, how many steps a demonstration may take, which goals the
// planner rejects and why, which cases it solves) and, where a check needs the very run of
// a common test, a hook with the task's own assertions.  What only one task has stays a
// plain test in its own file.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "appl/tasks/panda/cases.h"
#include "appl/tasks/panda/env.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"

namespace appl::tasks::panda {

struct TaskChecks {
  std::string task;

  // ---- StartsAtRest: the initial state of each of these layouts (settled without
  // warnings), and that nothing moves while the robot holds still at rest
  std::function<std::vector<PandaLayout>(const LongHorizonTask&)> start_layouts;
  std::vector<std::string> start_true, start_false;  ///< predicates at the start
  /// The task's own checks of the initial state (geometry, fields, metrics).
  std::function<void(const PandaEnv&, const PandaLayout&)> check_start;
  int still_steps = 100;  ///< control steps the robot holds still at rest
  /// Fields (3-vectors) that move less than the given distance (m) meanwhile.
  std::vector<std::pair<std::string, double>> still_fields;
  /// The task's own checks after holding still.
  std::function<void(const PandaEnv&)> check_still;

  // ---- PlannerSolvesTheDemonstrationLayouts: the full-task planner on demonstration
  // layouts 0 .. demo_layouts-1 succeeds before max_success_step, without simulator
  // warnings, every IK solve converged; on the layouts in exact_replay its commanded
  // targets replay bit for bit, on those in ik_replay the TCP poses its joint commands
  // reach replay through the IK (with the recorded commands as its posture set) and
  // succeed within 10 steps of it
  int demo_layouts = 0;
  int max_success_step = 0;
  std::vector<int> exact_replay, ik_replay;
  /// The task's own checks of each demonstration (before the replays; env is at its end).
  std::function<void(const PandaLayout&, const EpisodeRecord&, const PandaEnv&)> check_demo;

  // ---- PlannerRejectsGoalsItCannotPursue
  std::vector<std::vector<std::string>> accepted_goals;
  /// Goals with a part of the message they are rejected with.
  std::vector<std::pair<std::vector<std::string>, std::string>> rejected_goals;

  // ---- PlannerSolvesCases: the suites' sizes; the planner solves these cases (the goal
  // does not hold at the case's start, holds within case_steps, no simulator warnings)
  size_t task_cases = 8, composition_cases = 3;
  std::vector<std::string> solved_cases;
  int case_steps = 0;  ///< 0: the task's cap
  /// Called once the case is prepared, after every step, and once it is over.
  std::function<void(const CaseSpec&, const PandaEnv&)> start_case, during_case, after_case;
};

inline void PrintTo(const TaskChecks& c, std::ostream* os) { *os << c.task; }

class PandaTaskTest : public ::testing::TestWithParam<TaskChecks> {
 protected:
  const LongHorizonTask& T() const { return FindLongHorizonTask(GetParam().task); }
};

/// The case `id` of `task` (GenerateCases); a test failure when there is none.
CaseSpec FindCase(const LongHorizonTask& task, const std::string& id);

/// The centre of field `field` (a point) in the env's current TCP frame.
Eigen::Vector3d InTcpFrame(const PandaEnv& env, const std::string& field);

/// How far a held object drifts in the grasp: fed once per step with whether it is carried
/// and its position in the TCP frame, it keeps the largest distance from where it was when
/// the carry began (the first carry only, or each carry anew with `per_carry`).
class GraspDrift {
 public:
  explicit GraspDrift(bool per_carry = false) : per_carry_(per_carry) {}
  void Observe(bool carried, const Eigen::Vector3d& in_tcp) {
    if (carried && !carrying_) {
      ref_ = in_tcp;
      ++carries_;
    }
    if (carried) drift_ = std::max(drift_, (in_tcp - ref_).norm());
    carrying_ = per_carry_ ? carried : carrying_ || carried;
  }
  double drift() const { return drift_; }  ///< m
  int carries() const { return carries_; }
  bool carried() const { return carries_ > 0; }

 private:
  bool per_carry_;
  bool carrying_ = false;
  int carries_ = 0;
  double drift_ = 0;
  Eigen::Vector3d ref_ = Eigen::Vector3d::Zero();
};

}  // namespace appl::tasks::panda
