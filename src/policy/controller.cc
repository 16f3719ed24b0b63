#include "appl/policy/controller.h"

#include <algorithm>

#include "appl/core/error.h"

namespace appl::policy {

void CheckCompatible(const Policy& policy, const tasks::TaskSpec& spec) {
  const Manifest& m = policy.manifest();
  APPL_CHECK(m.schema == spec.schema, "policy was trained on task '", m.task, "' (schema '", m.schema.name(),
             "', D = ", m.schema.dim(), "); task '", spec.name, "' has schema '", spec.schema.name(), "', D = ",
             spec.schema.dim());
  APPL_CHECK(spec.action_schema != nullptr && m.action_schema == *spec.action_schema, "policy predicts ",
             m.action_dim, "-dimensional actions of layout '", m.action_schema.name(), "'; task '", spec.name,
             "' takes ", spec.action_schema ? spec.action_schema->dim() : 0, " (",
             spec.action_schema ? spec.action_schema->name() : "none", ")");
}

ActionStream::ActionStream(const Policy& policy, uint64_t seed, prior::ArgBinding args)
    : policy_(policy), seed_(seed), dim_(policy.obs_dim()), rng_(seed), args_(std::move(args)) {}

void ActionStream::Start(const std::vector<double>& rows) {
  APPL_DEMAND(!rows.empty() && rows.size() % static_cast<size_t>(dim_) == 0, "observation history of ", rows.size(),
              " values for a policy of D = ", dim_);
  rows_ = rows;
  queue_.clear();
  chunk_t_ = 0;
  rng_ = Rng(seed_);
}

void ActionStream::Observe(const std::vector<double>& obs) {
  APPL_DEMAND(static_cast<int>(obs.size()) == dim_, "observation of ", obs.size(), " values for a policy of D = ", dim_);
  rows_.insert(rows_.end(), obs.begin(), obs.end());
}

prior::Timeline ActionStream::timeline() const {
  return prior::Timeline{rows_.data(), static_cast<int>(rows_.size()) / dim_, dim_, nullptr, &args_};
}

void ActionStream::SetChunk(const double* chunk) {
  const int ta = policy_.n_action_steps(), a = policy_.action_dim();
  queue_.clear();
  for (int k = 0; k < ta; ++k) queue_.emplace_back(chunk + k * a, chunk + (k + 1) * a);
  chunk_t_ = timeline().length - 1;
}

std::vector<double> ActionStream::NextAction() {
  APPL_DEMAND(!queue_.empty(), "NextAction on an empty queue");
  const prior::Timeline tl = timeline();
  std::vector<double> action(static_cast<size_t>(policy_.action_dim()));
  policy_.Decode(tl, chunk_t_, tl.length - 1, queue_.front().data(), action.data());
  queue_.pop_front();
  return action;
}

PolicyController::PolicyController(const Policy& policy, uint64_t seed, prior::ArgBinding args)
    : policy_(policy), stream_(policy, seed, std::move(args)) {}

void PolicyController::Reset(const tasks::Env& env) {
  CheckCompatible(policy_, env.spec());
  stream_.Start(env.RecentObservations(policy_.n_obs_steps()));
  last_step_ = env.step_count();
}

std::vector<double> PolicyController::Act(const tasks::Env& env) {
  // Every Act after the first of an episode sees the observation its last action led to.
  if (env.step_count() != last_step_) {
    stream_.Observe(env.observation());
    last_step_ = env.step_count();
  }
  if (stream_.needs_chunk()) {
    const std::vector<double> chunk = policy_.PredictChunk({stream_.timeline()}, {stream_.rng()});
    stream_.SetChunk(chunk.data());
    ++chunks_;
  }
  std::vector<double> action = stream_.NextAction();
  const tasks::TaskSpec& spec = env.spec();
  for (size_t i = 0; i < action.size() && i < spec.action_low.size(); ++i)
    action[i] = std::clamp(action[i], spec.action_low[i], spec.action_high[i]);
  return action;
}

}  // namespace appl::policy
