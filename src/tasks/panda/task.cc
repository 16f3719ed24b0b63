#include "appl/tasks/panda/task.h"

#include "appl/tasks/panda/cases.h"

#include <cmath>
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/rng.h"

namespace appl::tasks::panda {
namespace {

template <typename Spec>
int IndexByName(const std::vector<Spec>& specs, std::string_view name, const char* what,
                const std::string& task) {
  for (size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].name == name) return static_cast<int>(i);
  }
  std::string known;
  for (const auto& s : specs) known += (known.empty() ? "" : ", ") + s.name;
  APPL_CHECK(false, "task '", task, "' has no ", what, " '", name, "' (known: ", known, ")");
  return -1;
}

}  // namespace

int LongHorizonInfo::MetricIndex(std::string_view n) const {
  return IndexByName(metrics, n, "metric", name);
}

int LongHorizonInfo::PredicateIndex(std::string_view n) const {
  return IndexByName(predicates, n, "predicate", name);
}

std::vector<FieldSpec> RobotFields() {
  return {
      {"joint_pos", 7, FieldKind::kScalar, "", "rad", "arm joint positions, joints 1 to 7"},
      {"joint_vel", 7, FieldKind::kScalar, "", "rad/s", "arm joint velocities, joints 1 to 7"},
      {"finger_pos", 2, FieldKind::kScalar, "", "m",
       "left and right finger openings (0 closed, 0.04 open); their sum is the gripper width"},
      {"tcp_pos", 3, FieldKind::kPoint, "world", "m",
       "tool centre point between the finger pads"},
      {"tcp_quat", 4, FieldKind::kQuat, "world", "1",
       "TCP orientation (w, x, y, z); its z axis points from the hand to the fingertips"},
  };
}

const ObservationSchema& PandaActionSchema() {
  static const ObservationSchema schema(
      "long-horizon-action",
      {{"tcp_pos", 3, FieldKind::kPoint, "world", "m", "TCP position the joint command reaches"},
       {"tcp_rot", 6, FieldKind::kScalar, "", "1",
        "first two columns of the TCP rotation matrix (r11, r21, r31, r12, r22, r32)"},
       {"gripper", 1, FieldKind::kScalar, "", "1", "gripper command in [-1, 1]: +1 closes, -1 opens"}});
  return schema;
}

ObservationSchema LongHorizonSchema(const std::string& task, std::vector<FieldSpec> task_fields) {
  std::vector<FieldSpec> fields = RobotFields();
  for (auto& f : task_fields) fields.push_back(std::move(f));
  return ObservationSchema(task, std::move(fields));
}

nlohmann::json PandaLayout::ToJson() const {
  return {{"task", task}, {"id", id}, {"seed", seed}, {"offsets", offsets}};
}

PandaLayout PandaLayout::FromJson(const nlohmann::json& j) {
  APPL_CHECK(j.is_object(), "panda layout: expected a JSON object, got ", j.dump());
  for (const char* key : {"task", "id", "seed", "offsets"}) {
    APPL_CHECK(j.contains(key), "panda layout: missing key '", key, "' in ", j.dump());
  }
  APPL_CHECK(j["task"].is_string() && j["id"].is_string(),
             "panda layout: 'task' and 'id' must be strings in ", j.dump());
  APPL_CHECK(j["seed"].is_number_unsigned() || j["seed"].is_number_integer(),
             "panda layout: 'seed' must be a non-negative integer in ", j.dump());
  APPL_CHECK(j["offsets"].is_array(), "panda layout: 'offsets' must be an array in ", j.dump());
  PandaLayout l;
  l.task = j["task"].get<std::string>();
  l.id = j["id"].get<std::string>();
  l.seed = j["seed"].get<uint64_t>();
  for (const auto& v : j["offsets"]) {
    APPL_CHECK(v.is_number(), "panda layout: offsets must be numbers, got ", v.dump());
    l.offsets.push_back(v.get<double>());
  }
  return l;
}

PandaLayout LongHorizonTask::NominalLayout() const {
  PandaLayout l;
  l.task = name();
  l.id = "nominal";
  l.offsets.assign(info().layout_vars.size(), 0.0);
  return l;
}

PandaLayout LongHorizonTask::SampleLayout(uint64_t seed, const std::string& id) const {
  PandaLayout l;
  l.task = name();
  l.id = id;
  l.seed = seed;
  Rng rng(seed);
  for (const auto& v : info().layout_vars) {
    l.offsets.push_back(rng.Uniform(-v.half_width, v.half_width));
  }
  return l;
}

void LongHorizonTask::ValidateLayout(const PandaLayout& layout) const {
  APPL_CHECK(layout.task == name(), "layout '", layout.id, "' belongs to task '", layout.task,
             "', not '", name(), "'");
  const auto& vars = info().layout_vars;
  APPL_CHECK(layout.offsets.size() == vars.size(), "layout '", layout.id, "' of task '", name(),
             "' has ", layout.offsets.size(), " offsets; expected ", vars.size());
  for (size_t i = 0; i < vars.size(); ++i) {
    APPL_CHECK(std::isfinite(layout.offsets[i]), "layout '", layout.id, "': offset ",
               vars[i].name, " = ", layout.offsets[i], "; expected a finite value");
  }
}

std::vector<PandaLayout> LongHorizonTask::DemoLayouts(int n) const {
  std::vector<PandaLayout> out;
  for (int i = 0; i < n; ++i) {
    char id[32];
    std::snprintf(id, sizeof(id), "demo/%02d", i);
    out.push_back(SampleLayout(DeriveSeed(name() + "/demo", i), id));
  }
  return out;
}

std::vector<CaseSpec> LongHorizonTask::TaskLevelCases() const { return {}; }
std::vector<CaseSpec> LongHorizonTask::CompositionCases() const { return {}; }

}  // namespace appl::tasks::panda
