#include "appl/exec/executor.h"

#include <algorithm>
#include <cmath>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::exec {
using json = nlohmann::json;

void ExecutorOptions::Validate() const {
  APPL_CHECK(max_call_steps >= 1 && max_call_steps <= kMaxCallSteps, "executor max_call_steps = ", max_call_steps,
             ": expected 1..", kMaxCallSteps);
  APPL_CHECK(episode_cap >= 1, "executor episode_cap = ", episode_cap, ": expected >= 1");
}

const char* StopReasonName(StopReason reason) {
  switch (reason) {
    case StopReason::kGoal: return "goal";
    case StopReason::kStopGroup: return "stop_when";
    case StopReason::kDuration: return "duration";
    case StopReason::kEpisodeCap: return "episode_cap";
    case StopReason::kPolicyError: return "policy-error";
  }
  return "?";
}

json CallOutcome::ToJson() const {
  if (!ok) return {{"ok", false}, {"error", error.ToJson()}};
  json ranges = json::object();
  for (const auto& [name, r] : metric_ranges)
    ranges[name] = {{"start", r.start}, {"min", r.min}, {"max", r.max}, {"end", r.end}};
  json j = {{"ok", true},
            {"stop_reason", StopReasonName(reason)},
            {"stop_group", group >= 0 ? json(group) : json(nullptr)},
            {"continued", continued},
            {"steps", steps},
            {"episode_steps", episode_steps},
            {"goal_holds", goal_holds},
            {"metric_ranges", ranges},
            {"state", state}};
  if (!detail.empty()) j["detail"] = detail;
  return j;
}

namespace {

// "a, b, c" of at most `limit` names (a long list is cut with its count).
std::string NameList(const std::vector<std::string>& names, size_t limit = 24) {
  if (names.size() <= limit) return Join(names, ", ");
  std::vector<std::string> head(names.begin(), names.begin() + static_cast<long>(limit));
  return Join(head, ", ") + ", ... (" + std::to_string(names.size()) + " in all)";
}

}  // namespace

Executor::Executor(tasks::Env& env, const PolicySet& policies, std::vector<std::string> goal, ExecutorOptions options)
    : env_(env), policies_(policies), goal_(std::move(goal)), options_(options) {
  options_.Validate();
  const tasks::TaskSpec& spec = env_.spec();
  APPL_CHECK(!goal_.empty(), "executor goal: expected at least one predicate of ", spec.name);
  for (const auto& g : goal_) {
    try {
      goal_index_.push_back(spec.PredicateIndex(g));
    } catch (const Error& e) {
      throw Error(std::string("executor goal: ") + e.what());
    }
  }
  for (size_t k = 0; k < spec.metrics.size(); ++k) signals_.push_back({spec.metrics[k].name, false, static_cast<int>(k)});
  for (size_t k = 0; k < spec.predicates.size(); ++k)
    signals_.push_back({spec.predicates[k].name, true, static_cast<int>(k)});
  if (goal_holds()) goal_step_ = 0;
}

Executor::~Executor() = default;

bool Executor::goal_holds() const {
  for (int k : goal_index_)
    if (!env_.predicates()[static_cast<size_t>(k)]) return false;
  return true;
}

double Executor::Read(const Signal& s) const {
  return s.predicate ? (env_.predicates()[static_cast<size_t>(s.index)] ? 1.0 : 0.0)
                     : env_.metrics()[static_cast<size_t>(s.index)];
}

CallOutcome Executor::Refuse(std::string field, std::string value, std::string rule, std::string message) const {
  CallOutcome o;
  o.ok = false;
  o.error = {std::move(field), std::move(value), std::move(rule), std::move(message)};
  return o;
}

CallOutcome Executor::Call(const json& call) {
  ParsedCall parsed = ParsePolicyCall(call, options_.max_call_steps);
  if (!parsed.ok) {
    CallOutcome o;
    o.error = parsed.error;
    return o;
  }
  return Call(parsed.call);
}

CallOutcome Executor::Call(const PolicyCall& call) {
  // ---- every check before anything moves ------------------------------------------
  const CallablePolicy* policy = policies_.Find(call.policy);
  if (policy == nullptr)
    return Refuse("/policy", call.policy, "unknown-policy",
                  "no policy of that name; the catalogue has " + NameList(policies_.Names()));
  const json args = call.args.is_null() ? json::object() : call.args;
  try {
    if (auto e = agent::ValidateAgainstSchema(policy->args_schema(), args, "/args")) {
      e->message = "argument of " + call.policy + ": " + e->message;
      CallOutcome o;
      o.error = *e;
      return o;
    }
  } catch (const std::exception& e) {
    return Refuse("/args", args.dump(), "internal", std::string("the policy's argument schema failed: ") + e.what());
  }
  if (call.duration < 1 || call.duration > options_.max_call_steps)
    return Refuse("/duration", std::to_string(call.duration), "duration-range",
                  "a call runs 1.." + std::to_string(options_.max_call_steps) + " control steps");
  struct Bound {
    const Signal* signal;
    const StopCondition* condition;
  };
  std::vector<std::vector<Bound>> groups;
  for (size_t g = 0; g < call.stop_when.size(); ++g) {
    if (call.stop_when[g].empty())
      return Refuse("/stop_when/" + std::to_string(g), "[]", "empty-group",
                    "a stop group holds at least one condition (an empty group would fire at once)");
    std::vector<Bound> bound;
    for (size_t k = 0; k < call.stop_when[g].size(); ++k) {
      const StopCondition& c = call.stop_when[g][k];
      auto it = std::find_if(signals_.begin(), signals_.end(), [&](const Signal& s) { return s.name == c.metric; });
      if (it == signals_.end()) {
        std::vector<std::string> names;
        for (const auto& s : signals_) names.push_back(s.name);
        return Refuse("/stop_when/" + std::to_string(g) + "/" + std::to_string(k) + "/metric", c.metric,
                      "unknown-metric",
                      "not a metric or predicate of " + env_.spec().name + " (" + NameList(names, 64) + ")");
      }
      if (!std::isfinite(c.value))
        return Refuse("/stop_when/" + std::to_string(g) + "/" + std::to_string(k) + "/value", FormatDouble(c.value),
                      "not-finite", "a stop condition compares with a finite number");
      bound.push_back({&*it, &c});
    }
    groups.push_back(std::move(bound));
  }
  if (goal_reached())
    return Refuse("episode", std::to_string(steps_), "episode-finished",
                  "the goal was reached at episode step " + std::to_string(goal_step_) + "; the episode is over");
  if (steps_ >= options_.episode_cap)
    return Refuse("episode", std::to_string(steps_), "episode-finished",
                  "the episode used its " + std::to_string(options_.episode_cap) + " control steps");

  const std::string key = call.policy + "\n" + args.dump();
  const bool continued = active_ != nullptr && key == active_key_;
  if (!continued) {
    std::unique_ptr<tasks::Controller> controller;
    try {
      controller = policy->Bind(args, env_);
    } catch (const std::exception& e) {
      return Refuse("/args", args.dump(), "cannot-bind", call.policy + " cannot pursue these arguments: " + e.what());
    }
    if (controller == nullptr) return Refuse("/policy", call.policy, "cannot-bind", "the policy gave no controller");
    active_ = std::move(controller);
    active_key_ = key;
  }
  ++calls_;

  // ---- the call --------------------------------------------------------------------
  CallOutcome o;
  o.ok = true;
  o.continued = continued;
  std::vector<double> start(signals_.size());
  for (size_t k = 0; k < signals_.size(); ++k) start[k] = Read(signals_[k]);
  const auto& metrics = env_.spec().metrics;
  for (size_t k = 0; k < metrics.size(); ++k)
    o.metric_ranges[metrics[k].name] = {start[k], start[k], start[k], start[k]};
  auto signal_start = [&](const Signal* s) { return start[static_cast<size_t>(s - signals_.data())]; };

  try {
    if (!continued) active_->Reset(env_);
    for (;;) {
      const std::vector<double> action = active_->Act(env_);
      env_.Step(action);
      ++steps_;
      ++o.steps;
      for (size_t k = 0; k < metrics.size(); ++k) {
        MetricRange& r = o.metric_ranges[metrics[k].name];
        const double v = env_.metrics()[k];
        r.min = std::min(r.min, v);
        r.max = std::max(r.max, v);
        r.end = v;
      }
      if (goal_holds()) {
        goal_step_ = steps_;
        o.reason = StopReason::kGoal;
        break;
      }
      bool fired = false;
      for (size_t g = 0; g < groups.size() && !fired; ++g) {
        bool all = true;
        for (const Bound& b : groups[g]) {
          double v = Read(*b.signal);
          if (b.condition->reference == Reference::kInvocationStart) v -= signal_start(b.signal);
          all = all && Holds(b.condition->op, v, b.condition->value);
        }
        if (all) {
          o.reason = StopReason::kStopGroup;
          o.group = static_cast<int>(g);
          fired = true;
        }
      }
      if (fired) break;
      if (o.steps >= call.duration) {
        o.reason = StopReason::kDuration;
        break;
      }
      if (steps_ >= options_.episode_cap) {
        o.reason = StopReason::kEpisodeCap;
        break;
      }
    }
  } catch (const std::exception& e) {
    // The controller failed (or produced an action the env refused before stepping):
    // the call ends here, and the next call binds afresh.
    o.reason = StopReason::kPolicyError;
    o.detail = e.what();
    active_.reset();
    active_key_.clear();
  }
  o.episode_steps = steps_;
  o.goal_holds = goal_holds();
  o.state = Observe();
  return o;
}

json Executor::Observe() const {
  const tasks::TaskSpec& spec = env_.spec();
  json obs = json::object();
  const std::vector<double>& row = env_.observation();
  for (const auto& f : spec.schema.fields()) {
    const int off = spec.schema.OffsetOf(f.name);
    obs[f.name] = std::vector<double>(row.begin() + off, row.begin() + off + f.dim);
  }
  json metrics = json::object();
  for (size_t k = 0; k < spec.metrics.size(); ++k) metrics[spec.metrics[k].name] = env_.metrics()[k];
  json predicates = json::object();
  for (size_t k = 0; k < spec.predicates.size(); ++k) predicates[spec.predicates[k].name] = env_.predicates()[k] != 0;
  return {{"episode_steps", steps_},
          {"goal", goal_},
          {"goal_holds", goal_holds()},
          {"finished", finished()},
          {"observation", obs},
          {"metrics", metrics},
          {"predicates", predicates}};
}

}  // namespace appl::exec
