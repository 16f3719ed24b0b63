// What the executor calls: a named policy with a JSON Schema for its typed arguments,
// which binds validated arguments to a controller for one episode.  The skill library's
// policies implement it (their schema is args.schema.json); so does the task's scripted
// planner (PlannerPolicy), which composes like any other policy and serves as the
// reference composer's primitive and as the executor's test double.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/policy/policy.h"
#include "appl/tasks/env.h"
#include "appl/tasks/task.h"

namespace appl::exec {

class CallablePolicy {
 public:
  virtual ~CallablePolicy() = default;
  virtual const std::string& name() const = 0;
  /// JSON Schema (draft 7) of the argument object; the executor validates every call's
  /// `args` against it before Bind.
  virtual const nlohmann::json& args_schema() const = 0;
  /// A controller pursuing these (schema-valid) arguments in `env`.  The executor calls
  /// the controller's Reset at the call's first step, so a policy's observation history
  /// starts there.  Throws appl::Error when the arguments cannot be pursued (the executor
  /// answers the call with that message).
  virtual std::unique_ptr<tasks::Controller> Bind(const nlohmann::json& args, const tasks::Env& env) const = 0;
  /// The policy's applicability check A = {o : phi(o) in R} at `env`'s current state, as a
  /// call starting now would see it (its history begins at the call's first step), against
  /// its measured training support over every training state (not the entry ranges: over
  /// a dozen near-identical first rows those admit only the rows themselves):
  /// prior::Applicability::ToJson.  null for a policy without a measured support (the planner).
  /// `args` are a call's arguments (schema-valid; {} = the defaults): an object argument
  /// moves what the check reads to the named object.
  virtual nlohmann::json Applicability(const tasks::Env& env, const nlohmann::json& args) const {
    (void)env;
    (void)args;
    return nullptr;
  }
  /// The check for a call with the default arguments.
  nlohmann::json Applicability(const tasks::Env& env) const { return Applicability(env, nlohmann::json::object()); }
};

/// The policies a composer may call, by name (names unique).
class PolicySet {
 public:
  /// Throws appl::Error for an empty or duplicate name.
  void Add(std::unique_ptr<CallablePolicy> policy);
  /// nullptr when there is no policy of that name.
  const CallablePolicy* Find(const std::string& name) const;
  std::vector<std::string> Names() const;  ///< sorted
  size_t size() const { return policies_.size(); }

 private:
  std::map<std::string, std::unique_ptr<CallablePolicy>> policies_;
};

/// The task's scripted planner as a callable policy named `name`: arguments
/// {"goal": [predicate, ...]} (the predicates of the task, at least one, no repeats);
/// Bind makes the planner for that goal (Task::MakeScripted; its refusals, e.g. a goal
/// the planner does not pursue, become the call's error).
std::unique_ptr<CallablePolicy> MakePlannerPolicy(const tasks::Task& task, const std::string& name = "planner");

/// A trained policy package (DIR: verified and loaded by policy::Policy::Load) as a
/// callable policy named `name`, with the package's args.schema.json as its argument
/// schema.  Bind gives a policy::PolicyController whose sampling noise is fixed by `seed`
/// (each call restarts it).  Throws appl::Error when DIR is not a valid package.
std::unique_ptr<CallablePolicy> LoadPackagePolicy(const std::filesystem::path& dir, const std::string& name,
                                                  uint64_t seed = 0);

}  // namespace appl::exec
