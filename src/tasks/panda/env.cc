#include "appl/tasks/panda/env.h"

#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/sim/state.h"

namespace appl::tasks::panda {

PandaEnv::PandaEnv(const LongHorizonTask& task, const PandaLayout& layout, PandaIk ik)
    : task_(task), layout_(layout), ik_(std::move(ik)) {
  task.ValidateLayout(layout);
  xml_ = task.BuildScene(layout);
  xml_hash_ = Sha256Hex(xml_);
  model_ = std::make_unique<sim::Model>(sim::Model::FromXmlString(xml_, task.name() + ".xml"));
  data_ = std::make_unique<sim::Data>(*model_);
  arm_ = std::make_unique<PandaArm>(*model_);
  instance_ = task.Bind(*model_, layout);

  const mjModel* m = model_->get();
  mjData* d = data_->get();
  const auto& info = task.info();
  APPL_DEMAND(info.schema.dim() >= kRobotObsDim && info.schema.fields()[0].name == "joint_pos",
              "task '", info.name, "' schema does not start with the robot block");
  APPL_DEMAND(!info.predicates.empty() && info.predicates.back().name == "success",
              "task '", info.name, "' predicates must end with 'success'");
  obs_.assign(info.schema.dim(), 0.0);
  metrics_.assign(info.metrics.size(), 0.0);
  predicates_.assign(info.predicates.size(), 0);

  mj_resetData(m, d);
  arm_->SetConfiguration(d, PandaSpec::Rest(), PandaSpec::kFingerTravel);
  instance_->Initialize(m, d);
  PandaArm::Refresh(m, d);
  for (int i = 0; i < kSettleSteps; ++i) arm_->ControlStep(m, d, PandaSpec::Rest(), -1.0);
  settle_warnings_ = sim::TotalWarnings(d);
  d->time = 0.0;
  initial_state_ = sim::GetState(m, d);
  Reset();
}

PandaEnv::~PandaEnv() = default;

void PandaEnv::Reset() { SetState(initial_state_); }

void PandaEnv::SetState(const std::vector<double>& state) {
  const mjModel* m = model_->get();
  mjData* d = data_->get();
  mj_resetData(m, d);  // clears the warning counters and derived quantities
  sim::SetState(m, d, state);
  PandaArm::Refresh(m, d);
  StartEpisode();
}

void PandaEnv::EditState(const std::function<void(const mjModel*, mjData*, const PandaArm&)>& edit) {
  const mjModel* m = model_->get();
  mjData* d = data_->get();
  edit(m, d, *arm_);
  PandaArm::Refresh(m, d);
  StartEpisode();
}

void PandaEnv::StartEpisode() {
  steps_ = 0;
  last_ik_ = IkResult();
  mjData* d = data_->get();
  instance_->ResetEpisode(d);
  Observe();
  success_ = instance_->Evaluate(d, metrics_.data(), predicates_.data());
  success_step_ = success_ ? 0 : -1;
}

void PandaEnv::Step(const PandaAction& action) {
  action.Validate();
  last_ik_ = ik_.Solve(action.pos, action.Rotation(), arm_->JointPos(d()));
  StepJoints(last_ik_.command, action.gripper);
}

void PandaEnv::StepJoints(const JointVector& q_target, double gripper) {
  const mjModel* m = model_->get();
  mjData* d = data_->get();
  arm_->ControlStep(m, d, q_target, gripper);
  ++steps_;
  Observe();
  success_ = instance_->Evaluate(d, metrics_.data(), predicates_.data());
  if (success_ && success_step_ < 0) success_step_ = steps_;
}

void PandaEnv::Observe() {
  const mjData* d = data_->get();
  double* o = obs_.data();
  const JointVector q = arm_->JointPos(d), v = arm_->JointVel(d);
  for (int i = 0; i < kArmDof; ++i) {
    o[i] = q[i];
    o[kArmDof + i] = v[i];
  }
  const auto f = arm_->FingerPos(d);
  o[14] = f[0];
  o[15] = f[1];
  const Eigen::Vector3d p = arm_->TcpPos(d);
  const Eigen::Vector4d quat = arm_->TcpQuat(d);
  for (int i = 0; i < 3; ++i) o[16 + i] = p[i];
  for (int i = 0; i < 4; ++i) o[19 + i] = quat[i];
  instance_->Observe(d, o + kRobotObsDim);
}

std::vector<double> PandaEnv::Field(std::string_view name) const {
  const auto& schema = task_.info().schema;
  const int off = schema.OffsetOf(name);
  const int dim = schema.Field(name).dim;
  return std::vector<double>(obs_.begin() + off, obs_.begin() + off + dim);
}

Eigen::Vector3d PandaEnv::FieldVec3(std::string_view name) const {
  const auto& schema = task_.info().schema;
  const int off = schema.OffsetOf(name);
  APPL_CHECK(schema.Field(name).dim == 3, "observation field '", name, "' has dim ",
             schema.Field(name).dim, "; expected 3");
  return {obs_[off], obs_[off + 1], obs_[off + 2]};
}

double PandaEnv::Metric(std::string_view name) const {
  return metrics_[task_.info().MetricIndex(name)];
}

bool PandaEnv::Predicate(std::string_view name) const {
  return predicates_[task_.info().PredicateIndex(name)] != 0;
}

std::vector<double> PandaEnv::GetState() const { return sim::GetState(m(), d()); }

int PandaEnv::warning_count() const { return sim::TotalWarnings(d()); }

std::string PandaEnv::warning_summary() const {
  return sim::FormatWarnings(sim::DataWarnings(d()));
}

}  // namespace appl::tasks::panda
