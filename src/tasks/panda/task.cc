#include "appl/tasks/panda/task.h"

#include "appl/tasks/panda/cases.h"
#include "appl/tasks/panda/env.h"

#include <cmath>
#include <cstdio>
#include <limits>

#include "appl/core/error.h"
#include "appl/core/rng.h"

namespace appl::tasks::panda {

LongHorizonInfo::LongHorizonInfo() {
  suite = Suite::kLongHorizon;
  action_schema = &PandaActionSchema();
  command_schema = &PandaCommandSchema();
  action_names = {"tcp_x", "tcp_y", "tcp_z", "r11", "r21", "r31", "r12", "r22", "r32", "gripper"};
  action_description =
      "a TCP pose target and a gripper command at 20 Hz: tcp_pos (world, m), tcp_rot (the "
      "first two columns of the target rotation matrix, orthonormalized), gripper in [-1, 1] "
      "(+1 closes, -1 opens); the shared IK turns the pose into joint targets for the arm's "
      "joint PD, resolving redundancy toward the nearest demonstrated posture";
  // the pose is unbounded (the IK answers for what it reaches); the gripper is [-1, 1]
  action_low.assign(PandaAction::kDim, -std::numeric_limits<double>::infinity());
  action_high.assign(PandaAction::kDim, std::numeric_limits<double>::infinity());
  action_low.back() = -1.0;
  action_high.back() = 1.0;
  control_hz = 1.0 / PandaSpec::kControlDt;
  max_steps = 5000;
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

const ObservationSchema& PandaCommandSchema() {
  static const ObservationSchema schema(
      "long-horizon-command",
      {{"joint_targets", kArmDof, FieldKind::kScalar, "", "rad",
        "joint position targets of the arm's PD, joints 1 to 7 (clipped to the limits)"},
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

std::unique_ptr<Env> LongHorizonTask::MakeEnv(const nlohmann::json& layout) const {
  return std::make_unique<PandaEnv>(*this, PandaLayout::FromJson(layout));
}

std::unique_ptr<Controller> LongHorizonTask::MakeScripted(const std::vector<std::string>& goal) const {
  return MakePlanner(goal);
}

std::vector<nlohmann::json> LongHorizonTask::DemoLayoutJson(int n) const {
  APPL_CHECK(n >= 0, "task '", name(), "': asked for ", n, " demonstration layouts");
  std::vector<nlohmann::json> out;
  for (const PandaLayout& l : DemoLayouts(n)) out.push_back(l.ToJson());
  return out;
}

std::vector<CaseSpec> LongHorizonTask::TaskLevelCases() const { return {}; }
std::vector<CaseSpec> LongHorizonTask::CompositionCases() const { return {}; }

}  // namespace appl::tasks::panda
