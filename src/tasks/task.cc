#include "appl/tasks/task.h"

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::tasks {

int TaskInfo::MetricIndex(const std::string& metric) const {
  for (size_t i = 0; i < metrics.size(); ++i)
    if (metrics[i].name == metric) return static_cast<int>(i);
  std::vector<std::string> names;
  for (const auto& m : metrics) names.push_back(m.name);
  throw Error(internal::Concat("task '", name, "' has no metric '", metric,
                               "' (known: ", Join(names, ", "), ")"));
}

ObservationSchema SingleSkillSchema(const std::string& task, const ObjectSlot& obj1,
                                    const ObjectSlot& obj2, const std::string& goal_meaning,
                                    std::vector<FieldSpec> extras) {
  std::vector<FieldSpec> block = {
      {"hand_pos", 3, FieldKind::kPoint, "world", "m",
       "tool centre point between the finger pads"},
      {"gripper_aperture", 1, FieldKind::kScalar, "", "1",
       "finger pad distance / 0.1 m, clipped to [0, 1]: 1 open, about 0.23 closed on nothing"},
      {obj1.name + "_pos", 3, FieldKind::kPoint, "world", "m", obj1.meaning + ": position"},
      {obj1.name + "_quat", 4, FieldKind::kQuat, "world", "1",
       obj1.meaning + ": orientation (w, x, y, z)"},
      {obj2.name + "_pos", 3, FieldKind::kPoint, "world", "m", obj2.meaning + ": position"},
      {obj2.name + "_quat", 4, FieldKind::kQuat, "world", "1",
       obj2.meaning + ": orientation (w, x, y, z)"},
  };
  std::vector<FieldSpec> fields = block;
  for (FieldSpec f : block) {
    f.name = "prev_" + f.name;
    f.meaning += ", one control step earlier (equal to the current value at reset)";
    fields.push_back(f);
  }
  fields.push_back({"goal_pos", 3, FieldKind::kPoint, "world", "m", goal_meaning});
  for (auto& e : extras) fields.push_back(std::move(e));
  return ObservationSchema(task, std::move(fields));
}

const ObservationSchema& SingleSkillActionSchema() {
  static const ObservationSchema schema(
      "single-skill-action",
      {{"move", 3, FieldKind::kVector, "world", "0.01 m",
        "(dx, dy, dz): displacement of the mocap target this control step, 0.01 m per unit, "
        "each axis clipped to [-1, 1]"},
       {"grip", 1, FieldKind::kScalar, "", "1", "g: finger command, > 0 closes, < 0 opens, clipped to [-1, 1]"}});
  return schema;
}

}  // namespace appl::tasks
