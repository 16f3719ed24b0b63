// The executor: runs policy calls on one episode of a task toward a goal (the case's
// predicates, all of which must hold).  It is the only way a composer acts on the
// simulation, and it enforces the call semantics, so no composer needs to get them right:
//
//   - a call is checked completely before anything moves: its form (call.h), the policy
//     name, the arguments against the policy's JSON Schema, every stop condition's metric
//     or predicate name, the duration (1..max_call_steps), whether the episode is still
//     running; a refused call is answered with the field, value and rule at fault and
//     leaves the episode exactly as it was;
//   - calling the policy the previous call ran, with the same arguments, continues that
//     controller (its action queue and its memory); any other call binds a new controller
//     and resets it at the call's first step (a trained policy's history then holds the
//     episode's last observations, Env::RecentObservations);
//   - after every control step, in this order: the goal (the episode ends at the goal's
//     first attainment), the stop groups (call.h), the call's duration, the episode cap;
//   - a controller that fails (throws, or produces an action the env refuses) ends its
//     call with reason "policy-error"; the next call binds afresh.
// Time does not pass between calls: the simulation advances only inside Call.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/tools.h"
#include "appl/exec/call.h"
#include "appl/exec/policy.h"
#include "appl/tasks/env.h"

namespace appl::exec {

struct ExecutorOptions {
  int max_call_steps = kMaxCallSteps;  ///< longest call, 1..kMaxCallSteps
  int episode_cap = 5000;              ///< control steps per episode, >= 1
  /// Throws appl::Error naming the option, the value and the allowed range.
  void Validate() const;
};

enum class StopReason { kGoal, kStopGroup, kDuration, kEpisodeCap, kPolicyError };
/// "goal", "stop_when", "duration", "episode_cap", "policy-error".
const char* StopReasonName(StopReason reason);

/// A metric over one call: its value at the call's first step, its extremes and its
/// final value.
struct MetricRange {
  double start = 0, min = 0, max = 0, end = 0;
};

struct CallOutcome {
  bool ok = false;         ///< false: refused (see error); the episode did not move
  agent::ToolError error;  ///< when refused
  StopReason reason = StopReason::kDuration;
  int group = -1;          ///< the stop group that fired (reason kStopGroup), else -1
  std::string detail;      ///< reason kPolicyError: what failed
  bool continued = false;  ///< the previous call's controller went on
  int steps = 0;           ///< control steps this call took
  int episode_steps = 0;   ///< control steps of the episode after the call
  bool goal_holds = false; ///< after the call
  std::map<std::string, MetricRange> metric_ranges;  ///< every metric of the task
  nlohmann::json state;    ///< Executor::Observe() after the call

  /// {"ok": true, "stop_reason", "stop_group", "continued", "steps", "episode_steps",
  ///  "goal_holds", "metric_ranges": {name: {start, min, max, end}}, "state"} or
  /// {"ok": false, "error": {field, value, rule, message}}.
  nlohmann::json ToJson() const;
};

class Executor {
 public:
  /// Runs calls on `env` in its current state (e.g. a prepared case).  `goal` names
  /// predicates of the task (at least one); throws appl::Error for an unknown one or bad
  /// options.  `env` and `policies` must outlive the executor.
  Executor(tasks::Env& env, const PolicySet& policies, std::vector<std::string> goal, ExecutorOptions options = {});
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  /// Checks and runs one call.  Never throws for a bad call (see the file comment).
  CallOutcome Call(const nlohmann::json& call);
  CallOutcome Call(const PolicyCall& call);

  /// The episode now: {"episode_steps", "goal", "goal_holds", "finished",
  /// "observation": {field: [values]}, "metrics": {name: value}, "predicates": {name: bool}}.
  nlohmann::json Observe() const;

  bool goal_holds() const;
  /// The goal held at some step (the first attainment ends the episode).
  bool goal_reached() const { return goal_step_ >= 0; }
  /// Episode step of the goal's first attainment (0 when it held at the start), or -1.
  int goal_step() const { return goal_step_; }
  /// The goal was reached or the episode cap hit: every further call is refused.
  bool finished() const { return goal_reached() || steps_ >= options_.episode_cap; }
  int steps() const { return steps_; }
  int calls() const { return calls_; }
  const std::vector<std::string>& goal() const { return goal_; }
  const ExecutorOptions& options() const { return options_; }
  const tasks::Env& env() const { return env_; }
  const PolicySet& policies() const { return policies_; }

 private:
  struct Signal {  // a metric or predicate a stop condition may read
    std::string name;
    bool predicate = false;
    int index = 0;
  };
  CallOutcome Refuse(std::string field, std::string value, std::string rule, std::string message) const;
  double Read(const Signal& s) const;

  tasks::Env& env_;
  const PolicySet& policies_;
  std::vector<std::string> goal_;
  std::vector<int> goal_index_;
  ExecutorOptions options_;
  std::vector<Signal> signals_;  // metrics then predicates, by name
  std::unique_ptr<tasks::Controller> active_;
  std::string active_key_;  // policy name + canonical arguments of active_
  int steps_ = 0;
  int calls_ = 0;
  int goal_step_ = -1;
};

}  // namespace appl::exec
