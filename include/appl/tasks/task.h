// Task: the immutable description of one task of either suite, shared by all threads —
// its TaskSpec, how an Env is built for a layout, its scripted controller and its
// demonstration layouts.  The suites' task classes (SingleSkillTask in single_skill.h,
// panda::LongHorizonTask in panda/task.h) add their own layout model and scene builder.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/tasks/env.h"
#include "appl/tasks/spec.h"

namespace appl::tasks {

class Task {
 public:
  virtual ~Task() = default;
  virtual const TaskSpec& spec() const = 0;
  const std::string& name() const { return spec().name; }
  Suite suite() const { return spec().suite; }

  /// An env for a layout in Env::layout_json()'s form.  Throws appl::Error naming the
  /// problem when the layout is malformed or belongs to another task.
  virtual std::unique_ptr<Env> MakeEnv(const nlohmann::json& layout) const = 0;
  /// The task's scripted controller (the single-skill expert, the long-horizon planner)
  /// pursuing `goal`: predicates that must all hold.  Throws appl::Error for a goal it
  /// cannot pursue (single-skill experts pursue only {"success"}).
  virtual std::unique_ptr<Controller> MakeScripted(const std::vector<std::string>& goal) const = 0;
  std::unique_ptr<Controller> MakeScripted() const { return MakeScripted({"success"}); }
  /// The first `n` demonstration layouts (the nested sets D_n), in Env::layout_json()'s
  /// form; throws appl::Error when the task has fewer than n.
  virtual std::vector<nlohmann::json> DemoLayoutJson(int n) const = 0;
  /// Settings of the simulation beside the spec's that a reader of stored episodes needs
  /// (demonstration files' env_kwargs); default none.
  virtual nlohmann::json SimulatorSettings() const { return nlohmann::json::object(); }
};

}  // namespace appl::tasks
