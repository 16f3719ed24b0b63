// The embedded runtime composer: a deterministic, offline runtime agent that composes a
// library's policies toward a case's goal using only the runtime tools (tools.h) and
// what the catalogue says about each skill.  It knows no task: everything it decides
// comes from predicate names in the goal, the skills' entry predicates, exit criteria and
// what each skill undoes, and the policies' verification records.
//
// Rules (docs/runtime.md, "The embedded composer"):
//   1. Targets are the goal predicates that do not hold.  The candidates are the usable
//      skills whose exit criterion names a target: those that would undo a goal predicate
//      that holds last, then most targets first, then demonstrated order.
//   2. A candidate's entry predicates that do not hold, and that another usable skill
//      achieves without undoing a held goal predicate, are its prerequisites; they are
//      resolved the same way, recursively (no skill twice on one chain).  The first
//      candidate whose prerequisites hold, or the skill that brings them about, is called;
//      when none resolves, the first candidate as it is.
//   3. When no skill's criterion names a target, a usable skill whose criterion does not
//      hold yet and that undoes no held goal predicate is tried, in demonstrated order:
//      its course may pass through the target (the executor stops at the goal).
//   4. The skill's policy with the highest verification pass rate is called (ties:
//      catalogue order).  Before a skill's fresh call (not a retry) with more than one
//      policy left, their contracts are read: the verified policies (pass rate > 0) whose
//      computed applicability check admits the current state go first.  The call has
//      args {}, a duration of 1.5 x the demonstrated criterion
//      steps (at most, and when unknown, the longest call), and stop_when: one group with
//      every exit-criterion predicate == 1, one with the predicates it was called for.
//   5. A call failed when those predicates do not hold after it.  The same call is made
//      once more (the executor continues the policy), then the skill's next policy is
//      tried; a refused call switches at once; a skill with no policy left, or called too
//      often, is dropped.
//   6. A goal predicate that held and was lost is a regression: a target again, so rule 1
//      chooses a skill that restores it.
//   7. It finishes when the goal holds, when nothing is left to try, when the episode is
//      over, or when the request budget would not allow another call.
//   8. A skill the catalogue gives no exit criterion (the no-interface view) cannot be
//      planned for: when rules 1-3 choose nothing, such skills are called once each, in
//      catalogue order, for the longest call with no stop condition.
// Before every call it writes its reasoning to the episode's notebook.
#pragma once

#include <string>
#include <vector>

#include "appl/runtime/tools.h"

namespace appl::runtime {

struct ComposerOptions {
  int retries = 1;               ///< repeats of a failed call before the next policy, >= 0
  int max_calls_per_skill = 6;   ///< calls of one skill per episode, >= 1
  double duration_factor = 1.5;  ///< × the demonstrated criterion steps, > 0
  /// Throws appl::Error naming the option, the value and the allowed range.
  void Validate() const;
};

struct ComposerResult {
  bool goal_reached = false;
  int calls = 0;          ///< call_policy requests
  int switches = 0;       ///< times it moved to a skill's next policy
  int regressions = 0;    ///< goal predicates lost after they held
  int episode_steps = 0;
  std::string finish_reason;
  std::vector<std::string> called;  ///< the policy of every call, in order
};

/// Composes the session's catalogue toward its executor's goal until the goal holds or
/// nothing is left, then calls `finish`.  Acts only through session.Request.  Throws
/// appl::Error only for bad options; a session already finished returns at once.
ComposerResult Compose(RuntimeSession& session, const ComposerOptions& options = {});

/// The fixed rule that stands in for the high-level agent in the "w/o HL agent" ablation:
/// no planning.  The skills are called in demonstrated order; each skill's policies best
/// verification first (ties: catalogue order); a call lasts `duration` steps and stops when
/// the skill's exit criterion holds; after `failures_per_policy` failed calls of a policy
/// the skill's next one is called, and a skill whose policies are spent is left behind for
/// the next skill.  It finishes when the goal holds (the executor stops there), after the
/// last skill, or when the episode or the request budget is over.
struct FixedOrderOptions {
  int failures_per_policy = 2;          ///< >= 1
  int duration = exec::kMaxCallSteps;   ///< steps per call, in [1, exec::kMaxCallSteps]
  /// Throws appl::Error naming the option, the value and the allowed range.
  void Validate() const;
};
ComposerResult ComposeFixedOrder(RuntimeSession& session, const FixedOrderOptions& options = {});

}  // namespace appl::runtime
