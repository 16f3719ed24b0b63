#include "appl/tasks/single_skill.h"

#include "appl/core/error.h"
#include "appl/sim/state.h"

namespace appl::tasks {
namespace {

constexpr int kBlock = 18;  // hand 3, aperture 1, two objects × (pos 3 + quat 4)

std::string CheckedScene(const SingleSkillTask& task, const Layout& layout) {
  APPL_CHECK(layout.task == task.name(), "layout '", layout.Id(), "' belongs to task '",
             layout.task, "', not '", task.name(), "'");
  ValidateLayout(task.info().factors, layout);
  return task.BuildScene(layout);
}

}  // namespace

std::vector<double> ToVector(const Action& a) { return {a[0], a[1], a[2], a[3]}; }

Action ActionFromVector(const std::vector<double>& v) {
  APPL_CHECK(v.size() == 4, "single-skill action: got ", v.size(),
             " values; expected 4 (dx, dy, dz, g)");
  return {v[0], v[1], v[2], v[3]};
}

template class TypedController<SingleSkillEnv, Action, &ToVector>;

// ---- the task ------------------------------------------------------------------------------

std::unique_ptr<Env> SingleSkillTask::MakeEnv(const nlohmann::json& layout) const {
  return std::make_unique<SingleSkillEnv>(*this, Layout::FromJson(layout));
}

std::unique_ptr<Controller> SingleSkillTask::MakeScripted(const std::vector<std::string>& goal) const {
  APPL_CHECK(goal == std::vector<std::string>{"success"}, "task '", name(),
             "': its expert pursues only the goal {success}");
  return MakeExpert();
}

std::vector<nlohmann::json> SingleSkillTask::DemoLayoutJson(int n) const {
  const std::vector<Layout> demo = Layouts("demo");
  APPL_CHECK(n >= 0 && n <= static_cast<int>(demo.size()), "task '", name(), "' has ",
             demo.size(), " demonstration layouts; asked for ", n);
  std::vector<nlohmann::json> out;
  for (int i = 0; i < n; ++i) out.push_back(demo[i].ToJson());
  return out;
}

nlohmann::json SingleSkillTask::SimulatorSettings() const {
  return {{"native_id", info().native_id}, {"frame_skip", GripperSpec::kFrameSkip}};
}

// ---- the env -------------------------------------------------------------------------------

SingleSkillEnv::SingleSkillEnv(const SingleSkillTask& task, const Layout& layout)
    : Env(task.info(), CheckedScene(task, layout), task.name() + ".xml"),
      task_(task),
      layout_(layout) {
  gripper_ = std::make_unique<GripperBinding>(*model_);
  instance_ = task.Bind(*model_, layout);
  const mjModel* m = model_->get();
  mjData* d = mutable_d();
  mj_resetData(m, d);
  gripper_->Reset(m, d);
  instance_->Initialize(m, d);
  initial_state_ = sim::GetState(m, d);
  prev_block_.assign(kBlock, 0.0);
  Reset();
}

SingleSkillEnv::~SingleSkillEnv() = default;

void SingleSkillEnv::RefreshDerived() {
  const mjModel* m = model_->get();
  mjData* d = mutable_d();
  // Kinematics and collision detection only: unlike mj_forward they leave every input of
  // the next mj_step (including the solver's warm start) untouched, so observing never
  // perturbs the trajectory.
  mj_kinematics(m, d);
  mj_comPos(m, d);
  mj_collision(m, d);
}

void SingleSkillEnv::Reset() {
  mj_resetData(m(), mutable_d());
  sim::SetState(m(), mutable_d(), initial_state_);
  StartEpisode();
}

void SingleSkillEnv::SetState(const std::vector<double>& state) {
  sim::SetState(m(), mutable_d(), state);
  StartEpisode();
}

void SingleSkillEnv::StartEpisode() {
  RefreshDerived();
  steps_ = 0;
  success_step_ = -1;
  last_command_.clear();
  last_realized_.clear();
  last_step_exact_ = true;
  mjData* d = mutable_d();
  instance_->ResetEpisode(d);
  ObserveCurrent(prev_block_.data());  // previous block = current block at reset
  AssembleObservation();
  // The predicate on the state as it is now; episode memory (hold counters) then starts
  // from zero again, so it only counts steps taken after this point.
  std::fill(metrics_.begin(), metrics_.end(), 0.0);
  Judge();
  instance_->ResetEpisode(d);
  StartHistory();
}

void SingleSkillEnv::Judge() {
  success_ = instance_->Evaluate(mutable_d(), metrics_.data());
  predicates_.back() = success_ ? 1 : 0;
}

void SingleSkillEnv::Step(const Action& action) {
  const mjModel* m = model_->get();
  mjData* d = mutable_d();
  std::copy(obs_.begin(), obs_.begin() + kBlock, prev_block_.begin());
  gripper_->Apply(m, d, action);
  for (int i = 0; i < GripperSpec::kFrameSkip; ++i) mj_step(m, d);
  RefreshDerived();
  AssembleObservation();
  Judge();
  CountStep(success_);
  last_command_ = ToVector(action);
  last_realized_ = last_command_;
}

void SingleSkillEnv::ObserveCurrent(double* block) const {
  const Eigen::Vector3d tcp = gripper_->Tcp(d());
  block[0] = tcp.x();
  block[1] = tcp.y();
  block[2] = tcp.z();
  block[3] = gripper_->Aperture(d());
  instance_->ObjectSlots(d(), block + 4);
}

void SingleSkillEnv::AssembleObservation() {
  double* o = obs_.data();
  ObserveCurrent(o);
  std::copy(prev_block_.begin(), prev_block_.end(), o + kBlock);
  const Eigen::Vector3d goal = instance_->Goal();
  o[2 * kBlock + 0] = goal.x();
  o[2 * kBlock + 1] = goal.y();
  o[2 * kBlock + 2] = goal.z();
  instance_->Extras(d(), o + 2 * kBlock + 3);
}

// ---- the suite's schemas and common settings ---------------------------------------------

TaskInfo SingleSkillInfo() {
  TaskInfo info;
  info.suite = Suite::kSingleSkill;
  info.action_schema = &SingleSkillActionSchema();
  info.command_schema = info.action_schema;
  info.action_names = {"dx", "dy", "dz", "g"};
  info.action_description =
      "(dx, dy, dz, g) in [-1, 1]^4 at 80 Hz: the mocap target of the gripper moves by "
      "0.01 m per unit along each world axis (clipped), g > 0 closes the fingers, g < 0 "
      "opens them";
  info.action_low = {-1.0, -1.0, -1.0, -1.0};
  info.action_high = {1.0, 1.0, 1.0, 1.0};
  info.control_hz = 1.0 / GripperSpec::kControlDt;
  info.predicates = {{"success", "the task's success predicate (success_rule)"}};
  info.max_steps = 500;
  return info;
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
