#include "appl/tasks/env.h"

#include <algorithm>

#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/sim/state.h"

namespace appl::tasks {

Env::Env(const TaskSpec& spec, std::string xml, const std::string& model_name)
    : xml_(std::move(xml)), xml_hash_(Sha256Hex(xml_)) {
  APPL_DEMAND(!spec.predicates.empty() && spec.predicates.back().name == "success", "task '",
              spec.name, "' predicates must end with 'success'");
  APPL_DEMAND(spec.action_schema != nullptr && spec.command_schema != nullptr, "task '",
              spec.name, "' has no action or command schema");
  model_ = std::make_unique<sim::Model>(sim::Model::FromXmlString(xml_, model_name));
  data_ = std::make_unique<sim::Data>(*model_);
  obs_.assign(spec.schema.dim(), 0.0);
  metrics_.assign(spec.metrics.size(), 0.0);
  predicates_.assign(spec.predicates.size(), 0);
}

Env::~Env() = default;

void Env::CountStep(bool success) {
  ++steps_;
  success_ = success;
  if (success_ && success_step_ < 0) success_step_ = steps_;
  Remember();
}

void Env::StartHistory() {
  history_.assign(static_cast<size_t>(kHistoryRows) * obs_.size(), 0.0);
  history_next_ = 0;
  history_count_ = 0;
  Remember();
}

void Env::Remember() {
  const size_t d = obs_.size();
  if (history_.size() != static_cast<size_t>(kHistoryRows) * d) {  // a suite that never called StartHistory
    history_.assign(static_cast<size_t>(kHistoryRows) * d, 0.0);
    history_next_ = history_count_ = 0;
  }
  std::copy(obs_.begin(), obs_.end(), history_.begin() + static_cast<std::ptrdiff_t>(history_next_ * d));
  history_next_ = (history_next_ + 1) % kHistoryRows;
  history_count_ = std::min(history_count_ + 1, kHistoryRows);
}

std::vector<double> Env::RecentObservations(int k) const {
  APPL_CHECK(k >= 1, "RecentObservations: k = ", k, " must be at least 1");
  const int n = std::min(k, history_count_);
  const size_t d = obs_.size();
  std::vector<double> rows(static_cast<size_t>(n) * d);
  for (int i = 0; i < n; ++i) {
    const int slot = ((history_next_ - n + i) % kHistoryRows + kHistoryRows) % kHistoryRows;
    std::copy_n(history_.begin() + static_cast<std::ptrdiff_t>(slot * d), d,
                rows.begin() + static_cast<std::ptrdiff_t>(i * d));
  }
  return rows;
}

std::vector<double> Env::Field(std::string_view name) const {
  const auto& schema = spec().schema;
  const int off = schema.OffsetOf(name);
  const int dim = schema.Field(name).dim;
  return std::vector<double>(obs_.begin() + off, obs_.begin() + off + dim);
}

Eigen::Vector3d Env::FieldVec3(std::string_view name) const {
  const auto& schema = spec().schema;
  const int off = schema.OffsetOf(name);
  APPL_CHECK(schema.Field(name).dim == 3, "observation field '", name, "' has dim ",
             schema.Field(name).dim, "; expected 3");
  return {obs_[off], obs_[off + 1], obs_[off + 2]};
}

double Env::Metric(std::string_view name) const { return metrics_[spec().MetricIndex(name)]; }

bool Env::Predicate(std::string_view name) const {
  return predicates_[spec().PredicateIndex(name)] != 0;
}

std::vector<double> Env::GetState() const { return sim::GetState(m(), d()); }

int Env::warning_count() const { return sim::TotalWarnings(d()); }

std::string Env::warning_summary() const { return sim::FormatWarnings(sim::DataWarnings(d())); }

void ThrowWrongEnv(const Env& env, const char* expected) {
  throw Error(internal::Concat("task '", env.spec().name, "' is a ", SuiteName(env.spec().suite),
                               " task; this controller drives ", expected, " envs only"));
}

}  // namespace appl::tasks
