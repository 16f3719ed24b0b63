#include "appl/tasks/env.h"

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
