#include "appl/tasks/panda/env.h"

#include "appl/core/error.h"
#include "appl/sim/state.h"

namespace appl::tasks {
template class TypedController<panda::PandaEnv, panda::PandaAction, &panda::ToVector>;
}  // namespace appl::tasks

namespace appl::tasks::panda {
namespace {

std::string CheckedScene(const LongHorizonTask& task, const PandaLayout& layout) {
  task.ValidateLayout(layout);
  return task.BuildScene(layout);
}

}  // namespace

PandaEnv::PandaEnv(const LongHorizonTask& task, const PandaLayout& layout, PandaIk ik)
    : Env(task.info(), CheckedScene(task, layout), task.name() + ".xml"),
      task_(task),
      layout_(layout),
      ik_(std::move(ik)) {
  arm_ = std::make_unique<PandaArm>(*model_);
  instance_ = task.Bind(*model_, layout);

  const mjModel* m = model_->get();
  mjData* d = mutable_d();
  const auto& info = task.info();
  APPL_DEMAND(info.schema.dim() >= kRobotObsDim && info.schema.fields()[0].name == "joint_pos",
              "task '", info.name, "' schema does not start with the robot block");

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
  mjData* d = mutable_d();
  mj_resetData(m, d);  // clears the warning counters and derived quantities
  sim::SetState(m, d, state);
  PandaArm::Refresh(m, d);
  StartEpisode();
}

void PandaEnv::EditState(const std::function<void(const mjModel*, mjData*, const PandaArm&)>& edit) {
  const mjModel* m = model_->get();
  mjData* d = mutable_d();
  edit(m, d, *arm_);
  PandaArm::Refresh(m, d);
  StartEpisode();
}

void PandaEnv::StartEpisode() {
  steps_ = 0;
  last_ik_ = IkResult();
  last_command_.clear();
  last_realized_.clear();
  last_step_exact_ = true;
  mjData* d = mutable_d();
  instance_->ResetEpisode(d);
  Observe();
  success_ = instance_->Evaluate(d, metrics_.data(), predicates_.data());
  success_step_ = success_ ? 0 : -1;
  StartHistory();
}

void PandaEnv::Step(const PandaAction& action) {
  action.Validate();
  last_ik_ = ik_.Solve(action.pos, action.Rotation(), arm_->JointPos(d()));
  AfterControlStep(last_ik_.command, action.gripper);
  last_step_exact_ = last_ik_.converged;
}

void PandaEnv::StepJoints(const JointVector& q_target, double gripper) {
  AfterControlStep(q_target, gripper);
}

void PandaEnv::StepCommand(const std::vector<double>& command) {
  APPL_CHECK(command.size() == kArmDof + 1, "long-horizon command: got ", command.size(),
             " values; expected ", kArmDof + 1, " (7 joint targets, gripper)");
  StepJoints(Eigen::Map<const JointVector>(command.data()), command[kArmDof]);
}

void PandaEnv::AfterControlStep(const JointVector& q_target, double gripper) {
  const mjModel* m = model_->get();
  mjData* d = mutable_d();
  arm_->ControlStep(m, d, q_target, gripper);
  Observe();
  CountStep(instance_->Evaluate(d, metrics_.data(), predicates_.data()));
  last_command_.assign(q_target.data(), q_target.data() + kArmDof);
  last_command_.push_back(gripper);
  const Eigen::Isometry3d tcp = ik_.kinematics().Tcp(q_target);
  last_realized_ = ToVector(PandaAction::FromPose(tcp.translation(), tcp.linear(), gripper));
  last_step_exact_ = true;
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

std::vector<JointVector> JointTargets(const std::vector<std::vector<double>>& commands) {
  std::vector<JointVector> out;
  out.reserve(commands.size());
  for (const auto& c : commands) {
    APPL_CHECK(c.size() == kArmDof + 1, "long-horizon command: got ", c.size(), " values; expected ",
               kArmDof + 1, " (7 joint targets, gripper)");
    out.push_back(Eigen::Map<const JointVector>(c.data()));
  }
  return out;
}

}  // namespace appl::tasks::panda
