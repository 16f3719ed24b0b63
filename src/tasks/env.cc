#include "appl/tasks/env.h"

#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/sim/state.h"

namespace appl::tasks {
namespace {
constexpr int kBlock = 18;  // hand 3, aperture 1, two objects × (pos 3 + quat 4)
}  // namespace

Env::Env(const Task& task, const Layout& layout) : task_(task), layout_(layout) {
  APPL_CHECK(layout.task == task.name(), "layout '", layout.Id(), "' belongs to task '",
             layout.task, "', not '", task.name(), "'");
  ValidateLayout(task.info().factors, layout);
  xml_ = task.BuildScene(layout);
  xml_hash_ = Sha256Hex(xml_);
  model_ = std::make_unique<sim::Model>(sim::Model::FromXmlString(xml_, task.name() + ".xml"));
  data_ = std::make_unique<sim::Data>(*model_);
  gripper_ = std::make_unique<GripperBinding>(*model_);
  instance_ = task.Bind(*model_, layout);

  const mjModel* m = model_->get();
  mjData* d = data_->get();
  mj_resetData(m, d);
  gripper_->Reset(m, d);
  instance_->Initialize(m, d);
  initial_state_ = sim::GetState(m, d);
  obs_.assign(task.info().schema.dim(), 0.0);
  prev_block_.assign(kBlock, 0.0);
  metrics_.assign(task.info().metrics.size(), 0.0);
  Reset();
}

Env::~Env() = default;

void Env::RefreshDerived() {
  const mjModel* m = model_->get();
  mjData* d = data_->get();
  // Kinematics and collision detection only: unlike mj_forward they leave every input of
  // the next mj_step (including the solver's warm start) untouched, so observing never
  // perturbs the trajectory.
  mj_kinematics(m, d);
  mj_comPos(m, d);
  mj_collision(m, d);
}

void Env::Reset() {
  const mjModel* m = model_->get();
  mjData* d = data_->get();
  mj_resetData(m, d);
  sim::SetState(m, d, initial_state_);
  RefreshDerived();
  steps_ = 0;
  success_ = false;
  success_step_ = -1;
  instance_->ResetEpisode(d);
  ObserveCurrent(prev_block_.data());  // previous block = current block at reset
  AssembleObservation();
  EvaluateRestored();
}

void Env::EvaluateRestored() {
  // The predicate on the state as it is now; episode memory (hold counters) then starts
  // from zero again, so it only counts steps taken after this point.
  mjData* d = data_->get();
  std::fill(metrics_.begin(), metrics_.end(), 0.0);
  success_ = instance_->Evaluate(d, metrics_.data());
  instance_->ResetEpisode(d);
}

void Env::Step(const Action& action) {
  const mjModel* m = model_->get();
  mjData* d = data_->get();
  std::copy(obs_.begin(), obs_.begin() + kBlock, prev_block_.begin());
  gripper_->Apply(m, d, action);
  for (int i = 0; i < GripperSpec::kFrameSkip; ++i) mj_step(m, d);
  RefreshDerived();
  ++steps_;
  AssembleObservation();
  success_ = instance_->Evaluate(d, metrics_.data());
  if (success_ && success_step_ < 0) success_step_ = steps_;
}

void Env::ObserveCurrent(double* block) const {
  const mjData* d = data_->get();
  const Eigen::Vector3d tcp = gripper_->Tcp(d);
  block[0] = tcp.x();
  block[1] = tcp.y();
  block[2] = tcp.z();
  block[3] = gripper_->Aperture(d);
  instance_->ObjectSlots(d, block + 4);
}

void Env::AssembleObservation() {
  double* o = obs_.data();
  ObserveCurrent(o);
  std::copy(prev_block_.begin(), prev_block_.end(), o + kBlock);
  const Eigen::Vector3d goal = instance_->Goal();
  o[2 * kBlock + 0] = goal.x();
  o[2 * kBlock + 1] = goal.y();
  o[2 * kBlock + 2] = goal.z();
  instance_->Extras(data_->get(), o + 2 * kBlock + 3);
}

std::vector<double> Env::Field(std::string_view name) const {
  const auto& schema = task_.info().schema;
  const int off = schema.OffsetOf(name);
  const int dim = schema.Field(name).dim;
  return std::vector<double>(obs_.begin() + off, obs_.begin() + off + dim);
}

Eigen::Vector3d Env::FieldVec3(std::string_view name) const {
  const auto& schema = task_.info().schema;
  const int off = schema.OffsetOf(name);
  APPL_CHECK(schema.Field(name).dim == 3, "observation field '", name, "' has dim ",
             schema.Field(name).dim, "; expected 3");
  return {obs_[off], obs_[off + 1], obs_[off + 2]};
}

double Env::Metric(const std::string& name) const {
  return metrics_[task_.info().MetricIndex(name)];
}

std::vector<double> Env::GetState() const { return sim::GetState(m(), d()); }

void Env::SetState(const std::vector<double>& state) {
  mjData* d = data_->get();
  sim::SetState(m(), d, state);
  RefreshDerived();
  steps_ = 0;
  success_ = false;
  success_step_ = -1;
  instance_->ResetEpisode(d);
  ObserveCurrent(prev_block_.data());
  AssembleObservation();
  EvaluateRestored();
}

int Env::warning_count() const { return sim::TotalWarnings(d()); }

std::string Env::warning_summary() const { return sim::FormatWarnings(sim::DataWarnings(d())); }

}  // namespace appl::tasks
