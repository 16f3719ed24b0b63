// Evaluation cases of the long-horizon suite: an initial state (a layout plus how the
// episode starts) and a goal (predicates that must all hold).  Three suites per task:
//   motion       8 layouts with every manipulated object moved out of its demonstrated
//                range along one axis (halving rule), full task
//   task         task-level OOD: resume near a demonstrated stage, or stop at a requested
//                demonstrated prefix
//   composition  new compositions: skipped or reordered skills, or a completed sub-goal
//                with entry conditions the demonstrations never handed over
// Cases are generated deterministically and frozen as cases/<task>.json in the
// repository (a test keeps the file equal to the generator's output).
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/tasks/panda/env.h"
#include "appl/tasks/panda/task.h"

namespace appl::tasks::panda {

inline constexpr std::array<const char*, 3> kCaseSuites = {"motion", "task", "composition"};
/// Throws appl::Error naming the value and the known suites.
void CheckSuiteName(const std::string& suite);

/// How a case's episode starts, applied in this order by PrepareCase:
///  1. `prefix_until`: run the task's planner for `prefix_goal` from the layout until the
///     predicate `prefix_until` holds (a demonstrated intermediate stage);
///  2. `joints`: set articulation joints (qpos by joint name: slides in m, hinges in rad);
///  3. `placements`: move free bodies (position, and optionally the quaternion w x y z);
///  4. `robot_home`: put the arm at its rest configuration with the gripper open;
///  5. settle for `settle_steps` control steps holding the arm where it is.
struct CaseStart {
  std::string prefix_until;
  std::vector<std::string> prefix_goal = {"success"};
  std::map<std::string, double> joints;
  std::map<std::string, std::vector<double>> placements;  ///< 3 or 7 numbers per body
  bool robot_home = true;
  int settle_steps = 10;

  nlohmann::json ToJson() const;
  static CaseStart FromJson(const nlohmann::json& j, const std::string& where);
};

struct CaseSpec {
  std::string task;
  std::string suite;        ///< motion, task or composition
  std::string id;           ///< unique within the task, e.g. "task/resume-drawer-open"
  std::string description;  ///< one sentence: what is requested and from where
  PandaLayout layout;
  CaseStart start;
  std::vector<std::string> goal;  ///< predicates that must all hold at first attainment

  nlohmann::json ToJson() const;
  static CaseSpec FromJson(const nlohmann::json& j, const std::string& where);
};

/// A case of `task` in `suite` with the id "<suite>/<name>" (how the task-level and
/// composition cases of every task are written).
CaseSpec MakeCase(const LongHorizonTask& task, const std::string& suite, const std::string& name,
                  const std::string& description, PandaLayout layout, CaseStart start,
                  std::vector<std::string> goal);
/// MakeCase from the task's nominal layout.
CaseSpec NominalCase(const LongHorizonTask& task, const std::string& suite, const std::string& name,
                     const std::string& description, CaseStart start, std::vector<std::string> goal);
/// A start at a demonstrated stage: the full-task planner runs from the layout until
/// `until` holds; `robot_home` says whether the arm is then sent home or stays where the
/// demonstration left it.
CaseStart PrefixStart(const std::string& until, bool robot_home);

/// The out-of-distribution offset of the motion suite: the halving rule
/// sign(d)·(min(|d|, b) + ½·max(|d| − b, 0)).
double HalveOutOfRange(double d, double b);

/// The 8 motion-OOD layouts of a task: for every manipulated object (LayoutVarSpec::object)
/// one of its variables (drawn) gets a raw offset whose halved value lies in
/// [max(13 mm, b + 1 mm), 27.5 mm] with a random sign; its other variables, and fixture
/// variables, are drawn inside their demonstrated ranges.  Deterministic.
std::vector<PandaLayout> MotionOodLayouts(const LongHorizonTask& task, int n = 8);

/// All cases of a task: the motion suite (MotionOodLayouts, goal {"success"}) followed by
/// the task's TaskLevelCases() and CompositionCases().
std::vector<CaseSpec> GenerateCases(const LongHorizonTask& task);
/// The cases of one suite, in GenerateCases order.
std::vector<CaseSpec> CasesOf(const LongHorizonTask& task, const std::string& suite);

/// Writes the case file (JSON array) atomically / reads it back, validating every case
/// against its task (layout, joint and body names, predicates).
void WriteCaseFile(const std::string& path, const std::vector<CaseSpec>& cases);
std::vector<CaseSpec> ReadCaseFile(const std::string& path);
/// Throws appl::Error naming the first problem of a case (unknown predicate, joint,
/// body, or a malformed placement).
void ValidateCase(const LongHorizonTask& task, const CaseSpec& c);

/// Sets `env` (built from c.layout) to the case's start state.  Throws appl::Error when
/// the prefix never reaches its stage or a name is unknown.
void PrepareCase(PandaEnv& env, const CaseSpec& c);
/// Whether all goal predicates hold in the env's current state.
bool GoalHolds(const PandaEnv& env, const std::vector<std::string>& goal);

/// The result of running a controller on a case.
struct CaseOutcome {
  std::string id;
  bool success = false;  ///< the goal held at some step (first attainment ends the run)
  int steps = 0;
  int warnings = 0;
};

/// Prepares the case and runs the task's planner for the case's goal until the goal
/// first holds or `max_steps` (default: the task's cap).
CaseOutcome RunPlannerOnCase(const LongHorizonTask& task, const CaseSpec& c, int max_steps = -1);

}  // namespace appl::tasks::panda
