// A policy call: what a composer (the runtime agent, a fixed rule, a user's script) asks
// the executor to do next — which policy, with which typed arguments, for at most how
// many control steps, and when to stop early.
//
// Stop conditions come in groups: every condition of a group must hold for the group to
// fire, and the call stops as soon as any group fires.  A condition reads one metric or
// predicate of the task (predicates read as 1 or 0) and compares it with a value, either
// as it is now (`absolute`) or as its change since the call's first step
// (`invocation_start`: the current value minus the value when the call began).
//
// JSON form (docs/formats.md, "Policy calls"):
//   {"policy": "grasp.A2", "args": {"object": "red"}, "duration": 200,
//    "stop_when": [[{"metric": "red_height", "op": ">", "value": 0.05,
//                    "reference": "invocation_start"}],
//                  [{"metric": "red_grasped", "op": "==", "value": 1}]]}
// `args` defaults to {}, `stop_when` to [] (run for the whole duration), `reference` to
// "absolute".
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/tools.h"

namespace appl::exec {

/// The longest call, in control steps.
inline constexpr int kMaxCallSteps = 300;

enum class Compare { kLt, kLe, kGt, kGe, kEq, kNe };
enum class Reference { kAbsolute, kInvocationStart };

/// "<", "<=", ">", ">=", "==", "!=".
const char* CompareName(Compare op);
/// "absolute", "invocation_start".
const char* ReferenceName(Reference ref);
/// Whether `lhs op rhs` holds (== and != compare exactly: predicates are 0 or 1).
bool Holds(Compare op, double lhs, double rhs);

struct StopCondition {
  std::string metric;  ///< a metric or predicate name of the task
  Compare op = Compare::kGe;
  double value = 0;
  Reference reference = Reference::kAbsolute;

  nlohmann::json ToJson() const;
};

/// All conditions hold.
using StopGroup = std::vector<StopCondition>;

struct PolicyCall {
  std::string policy;
  nlohmann::json args = nlohmann::json::object();
  int duration = kMaxCallSteps;
  std::vector<StopGroup> stop_when;

  nlohmann::json ToJson() const;
};

/// The JSON Schema (draft 7) of a call's JSON form, with duration bounded by
/// `max_duration` (what a composer's call_policy tool declares).
nlohmann::json PolicyCallSchema(int max_duration = kMaxCallSteps);

/// Parses a call's JSON form.  Returns the call, or the first problem as a ToolError
/// naming the field (a JSON pointer such as "/stop_when/0/1/op"), the value and the rule;
/// only the form is checked here (the executor checks names against the task and the
/// policies).  Never throws.
struct ParsedCall {
  bool ok = false;
  PolicyCall call;
  agent::ToolError error;
};
ParsedCall ParsePolicyCall(const nlohmann::json& j, int max_duration = kMaxCallSteps);

}  // namespace appl::exec
