// Env: one task in one layout, for both suites — the compiled model and its live data,
// the observation, metrics and predicates after every control step, and the episode's
// success bookkeeping.  The suites' environments (SingleSkillEnv in single_skill.h,
// panda::PandaEnv in panda/env.h) derive from it and add only how an action reaches the
// simulator and how an episode starts.  Controller is the one interface scripted experts,
// planners and learned policies implement.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <mujoco/mujoco.h>
#include <nlohmann/json.hpp>

#include "appl/sim/model.h"
#include "appl/tasks/spec.h"

namespace appl::tasks {

class Env {
 public:
  virtual ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  /// The task's description (schemas, metric and predicate names, caps).
  virtual const TaskSpec& spec() const = 0;

  /// Back to the layout's initial state (bit-identical every time).
  virtual void Reset() = 0;
  /// One control step with an action in spec().action_schema order.  Throws appl::Error
  /// naming the problem when the size is wrong or a value is not acceptable.  Stepping
  /// after done() is allowed (the step counter keeps counting).
  virtual void Step(const std::vector<double>& action) = 0;
  /// One control step with a native command in spec().command_schema order (what
  /// last_command() returned for a recorded step); replaying recorded commands from a
  /// recorded state reproduces the episode bit for bit.
  virtual void StepCommand(const std::vector<double>& command) = 0;
  /// The native command the last Step sent (empty before the first step).
  const std::vector<double>& last_command() const { return last_command_; }
  /// The action the last Step actually realized, in action-schema order: the action
  /// itself where actions are commands; the TCP pose the IK's joint command reaches (and
  /// the gripper command) on the long-horizon suite.  What a policy learns to predict.
  const std::vector<double>& last_realized() const { return last_realized_; }
  /// Whether the last Step realized its action within the suite's tolerance (false when
  /// the long-horizon IK did not converge).
  bool last_step_exact() const { return last_step_exact_; }

  /// Current observation, in schema order (spec().schema).
  const std::vector<double>& observation() const { return obs_; }
  /// Value of one observation field (copied); throws appl::Error for an unknown name.
  std::vector<double> Field(std::string_view name) const;
  /// A 3-dimensional field as an Eigen vector; throws appl::Error when the field is
  /// unknown or not 3-dimensional.
  Eigen::Vector3d FieldVec3(std::string_view name) const;
  /// Current metric values, in spec().metrics order, and one by name (appl::Error for an
  /// unknown name, listing the known ones).
  const std::vector<double>& metrics() const { return metrics_; }
  double Metric(std::string_view name) const;
  /// Current predicate values (1/0), in spec().predicates order, and one by name.
  const std::vector<uint8_t>& predicates() const { return predicates_; }
  bool Predicate(std::string_view name) const;

  /// Control steps taken since Reset or SetState.
  int step_count() const { return steps_; }
  /// The episode's memory of what it observed: the last `k` observations (at most
  /// kHistoryRows, and at most step_count() + 1), oldest first and the current one last,
  /// as k × D values.  Reset and SetState start it afresh from the restored state, so an
  /// episode reached by replaying commands remembers its past and one set from a stored
  /// state does not.  A policy called mid-episode reads its earlier history rows here.
  static constexpr int kHistoryRows = 16;
  std::vector<double> RecentObservations(int k) const;
  /// How many observations RecentObservations can return now.
  int history_rows() const { return history_count_; }
  /// Whether the success predicate holds now.
  bool success() const { return success_; }
  /// Step count at the first success, or -1 (see the suites for whether a success that
  /// holds at the start counts).
  int success_step() const { return success_step_; }
  /// First success reached or step cap (spec().max_steps) hit.
  bool done() const { return success_step_ >= 0 || steps_ >= spec().max_steps; }

  /// Exact simulator state (sim/state.h) and its restoration; SetState restarts the
  /// episode bookkeeping from the restored state (see the suites for details).
  std::vector<double> GetState() const;
  virtual void SetState(const std::vector<double>& state) = 0;

  /// Warnings MuJoCo recorded since the last Reset or SetState.
  int warning_count() const;
  std::string warning_summary() const;

  /// The layout this env was built from: its identifier ("dev/LH/07", "demo/03") and its
  /// JSON form (Task::MakeEnv reads it back).
  virtual std::string layout_id() const = 0;
  virtual nlohmann::json layout_json() const = 0;

  /// The compiled model and its live data (read-only: change the simulation only through
  /// Step, StepCommand, Reset and SetState).
  const sim::Model& model() const { return *model_; }
  const mjModel* m() const { return model_->get(); }
  const mjData* d() const { return data_->get(); }
  /// The MJCF document this env was compiled from, and its SHA-256.
  const std::string& scene_xml() const { return xml_; }
  const std::string& scene_hash() const { return xml_hash_; }

 protected:
  /// Compiles `xml` (named `model_name` in errors) and sizes the observation, metric and
  /// predicate vectors from `spec`; checks that the predicates end with "success".
  Env(const TaskSpec& spec, std::string xml, const std::string& model_name);
  mjData* mutable_d() { return data_->get(); }
  /// Step bookkeeping after a control step's physics (obs_ already updated): counts the
  /// step, records the first success, remembers the observation.
  void CountStep(bool success);
  /// Starts the observation memory at the current obs_ (every suite's reset and restore).
  void StartHistory();

  std::unique_ptr<sim::Model> model_;
  std::unique_ptr<sim::Data> data_;
  std::vector<double> obs_;
  std::vector<double> metrics_;
  std::vector<uint8_t> predicates_;
  std::vector<double> last_command_;
  std::vector<double> last_realized_;
  bool last_step_exact_ = true;
  int steps_ = 0;
  bool success_ = false;
  int success_step_ = -1;

 private:
  void Remember();
  std::vector<double> history_;  // kHistoryRows × D ring buffer
  int history_next_ = 0, history_count_ = 0;
  std::string xml_;
  std::string xml_hash_;
};

/// Chooses the next action from an environment: scripted experts and planners (which may
/// read privileged simulator state) and learned policies.
class Controller {
 public:
  virtual ~Controller() = default;
  /// Called once after the env is reset (or restored), before the first Act.
  virtual void Reset(const Env& env) = 0;
  /// The action for the env's current state, in env.spec().action_schema order.
  virtual std::vector<double> Act(const Env& env) = 0;
};

/// A controller written against one suite's env and action types; `kToVector` flattens
/// its action into action-schema order.  The env's type is checked on every call
/// (appl::Error when a controller is given another suite's env).
template <typename EnvT, typename ActT, std::vector<double> (*kToVector)(const ActT&)>
class TypedController : public Controller {
 public:
  virtual void Reset(const EnvT& env) = 0;
  virtual ActT Act(const EnvT& env) = 0;

  void Reset(const Env& env) final;
  std::vector<double> Act(const Env& env) final;

 private:
  static const EnvT& Cast(const Env& env);
};

/// Throws appl::Error naming the task and the expected suite (TypedController's check).
[[noreturn]] void ThrowWrongEnv(const Env& env, const char* expected);

// The members below need the complete env type: each suite declares its controller type
// `extern template` in its header and instantiates it once in its env's source file.
template <typename EnvT, typename ActT, std::vector<double> (*kToVector)(const ActT&)>
const EnvT& TypedController<EnvT, ActT, kToVector>::Cast(const Env& env) {
  const auto* typed = dynamic_cast<const EnvT*>(&env);
  if (typed == nullptr) ThrowWrongEnv(env, EnvT::kKind);
  return *typed;
}

template <typename EnvT, typename ActT, std::vector<double> (*kToVector)(const ActT&)>
void TypedController<EnvT, ActT, kToVector>::Reset(const Env& env) {
  Reset(Cast(env));
}

template <typename EnvT, typename ActT, std::vector<double> (*kToVector)(const ActT&)>
std::vector<double> TypedController<EnvT, ActT, kToVector>::Act(const Env& env) {
  return kToVector(Act(Cast(env)));
}

}  // namespace appl::tasks
