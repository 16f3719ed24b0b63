// Reading a long-horizon planner's goal (internal): the checks and error messages every
// task's planner shares.  A goal is a conjunction of predicate names; a planner turns it
// into wishes (where each object should end up, what the gripper should hold) by rules,
// one per predicate it pursues, and rejects goals it cannot pursue with an appl::Error of
// the form "<task> planner: goal {a, b} cannot be pursued: <why>".
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "appl/core/error.h"
#include "appl/tasks/panda/task.h"

namespace appl::tasks::panda {

class GoalReader {
 public:
  /// Throws appl::Error when the goal is empty or names a predicate the task does not have
  /// (listing the task's predicates).
  GoalReader(const LongHorizonInfo& info, const std::vector<std::string>& goal);

  const std::vector<std::string>& goal() const { return goal_; }

  /// What one goal predicate asks: `apply` is called with the predicate's name.
  struct Rule {
    std::string predicate;
    std::function<void(const std::string&)> apply;
  };
  /// Applies the rule of every goal predicate, in goal order; a predicate without a rule
  /// is rejected as one the planner does not pursue (naming those it does).
  void Apply(const std::vector<Rule>& rules) const;

  /// Throws "<task> planner: goal {…} cannot be pursued: " followed by `why`.
  template <typename... Args>
  [[noreturn]] void Reject(Args&&... why) const {
    throw Error(internal::Concat(task_, " planner: goal ", joined_, " cannot be pursued: ",
                                 std::forward<Args>(why)...));
  }
  /// Rejects the goal with `why` unless `ok`.
  template <typename... Args>
  void Require(bool ok, Args&&... why) const {
    if (!ok) Reject(std::forward<Args>(why)...);
  }

 private:
  std::string task_;
  std::vector<std::string> goal_;
  std::string joined_;  // "{a, b}"
};

/// One wish a goal makes of a thing (a block's destination, the drawer's state): unset
/// until a goal predicate sets it; two predicates that set different values contradict
/// each other and the goal is rejected, naming both.
template <typename T>
class Wish {
 public:
  /// `unset`: the value while no predicate has set it.  The rejection reads
  /// "'<new>' contradicts another goal predicate <topic>: '<old>' and '<new>' want
  /// <subject> <describe(old)> and <describe(new)>".
  Wish(T unset, std::string topic, std::string subject, std::function<std::string(const T&)> describe)
      : value_(std::move(unset)), topic_(std::move(topic)), subject_(std::move(subject)),
        describe_(std::move(describe)) {}

  /// Sets the wish to `value` on behalf of predicate `by`.
  void Set(const GoalReader& reader, const T& value, const std::string& by) {
    if (set_ && !(value_ == value)) {
      reader.Reject("'", by, "' contradicts another goal predicate ", topic_, ": '", by_, "' and '", by,
                    "' want ", subject_, " ", describe_(value_), " and ", describe_(value));
    }
    value_ = value;
    by_ = by;
    set_ = true;
  }
  bool set() const { return set_; }
  const T& value() const { return value_; }

 private:
  T value_;
  std::string topic_, subject_;
  std::function<std::string(const T&)> describe_;
  std::string by_;
  bool set_ = false;
};

}  // namespace appl::tasks::panda
