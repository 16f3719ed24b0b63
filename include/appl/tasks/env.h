// Env: one task in one layout — the mutable simulation (mjData), the observation with
// its previous-step block, the metrics and the episode's success bookkeeping.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "appl/sim/model.h"
#include "appl/tasks/gripper.h"
#include "appl/tasks/task.h"

namespace appl::tasks {

class Env {
 public:
  /// Validates the layout against the task's factor intervals, builds and compiles the
  /// scene, and resets.  Throws appl::Error for a bad layout.
  Env(const Task& task, const Layout& layout);
  ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  /// Back to the layout's initial state (deterministic; bit-identical every time).
  void Reset();

  /// One control step: the action is clipped to [-1, 1]^4, then kFrameSkip physics steps
  /// run, then observation, metrics and success are updated.  Stepping after done() is
  /// allowed (the episode counters keep counting).
  void Step(const Action& action);

  /// Current observation, in schema order (task().info().schema).
  const std::vector<double>& observation() const { return obs_; }
  /// Value of one observation field (copied).
  std::vector<double> Field(std::string_view name) const;
  /// A 3-dimensional field (a point or vector) as an Eigen vector; throws appl::Error when
  /// the field is unknown or not 3-dimensional.
  Eigen::Vector3d FieldVec3(std::string_view name) const;
  /// Current metric values, in TaskInfo::metrics order.
  const std::vector<double>& metrics() const { return metrics_; }
  double Metric(const std::string& name) const;

  /// Control steps taken since Reset.
  int step_count() const { return steps_; }
  /// Whether the success predicate holds after the last step.
  bool success() const { return success_; }
  /// Step count at the first success, or -1.
  int success_step() const { return success_step_; }
  /// First success reached or step cap hit.
  bool done() const { return success_step_ >= 0 || steps_ >= task_.info().max_steps; }

  /// Exact simulator state (see sim/state.h) and its restoration.  SetState restores
  /// the simulator only: the episode bookkeeping (step count, hold counters) and the
  /// observation's previous-step block are re-initialized as at a reset.  Metrics and
  /// success() then describe the restored state (a hold rule counts from zero again).
  std::vector<double> GetState() const;
  void SetState(const std::vector<double>& state);

  /// Warnings MuJoCo recorded since Reset.
  int warning_count() const;
  std::string warning_summary() const;

  const Task& task() const { return task_; }
  const Layout& layout() const { return layout_; }
  const sim::Model& model() const { return *model_; }
  const mjModel* m() const { return model_->get(); }
  const mjData* d() const { return data_->get(); }
  const GripperBinding& gripper() const { return *gripper_; }
  /// The MJCF document this env was compiled from, and its SHA-256.
  const std::string& scene_xml() const { return xml_; }
  const std::string& scene_hash() const { return xml_hash_; }

 private:
  void RefreshDerived();   // positions + contacts of the current state
  void EvaluateRestored();  // metrics and success of a reset or restored state
  void ObserveCurrent(double* block18) const;
  void AssembleObservation();

  const Task& task_;
  Layout layout_;
  std::string xml_;
  std::string xml_hash_;
  std::unique_ptr<sim::Model> model_;
  std::unique_ptr<sim::Data> data_;
  std::unique_ptr<GripperBinding> gripper_;
  std::unique_ptr<TaskInstance> instance_;
  std::vector<double> initial_state_;

  std::vector<double> obs_;
  std::vector<double> prev_block_;  // 18 values of the previous step
  std::vector<double> metrics_;
  int steps_ = 0;
  bool success_ = false;
  int success_step_ = -1;
};

}  // namespace appl::tasks
