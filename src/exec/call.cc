#include "appl/exec/call.h"

#include <cmath>

#include "appl/core/error.h"

namespace appl::exec {
using json = nlohmann::json;

namespace {

constexpr const char* kOps[] = {"<", "<=", ">", ">=", "==", "!="};
constexpr const char* kReferences[] = {"absolute", "invocation_start"};
// Bounds on a call's size, so that a malformed call cannot make the executor do much
// work before it is refused.
constexpr int kMaxGroups = 16;
constexpr int kMaxConditionsPerGroup = 16;
constexpr int kMaxNameLength = 200;

Compare ParseCompare(const std::string& s) {
  for (int k = 0; k < 6; ++k)
    if (s == kOps[k]) return static_cast<Compare>(k);
  APPL_DEMAND(false, "comparison '", s, "' passed the schema");
  return Compare::kEq;
}

Reference ParseReference(const std::string& s) {
  return s == "invocation_start" ? Reference::kInvocationStart : Reference::kAbsolute;
}

}  // namespace

const char* CompareName(Compare op) { return kOps[static_cast<int>(op)]; }
const char* ReferenceName(Reference ref) { return kReferences[static_cast<int>(ref)]; }

bool Holds(Compare op, double lhs, double rhs) {
  switch (op) {
    case Compare::kLt: return lhs < rhs;
    case Compare::kLe: return lhs <= rhs;
    case Compare::kGt: return lhs > rhs;
    case Compare::kGe: return lhs >= rhs;
    case Compare::kEq: return lhs == rhs;
    case Compare::kNe: return lhs != rhs;
  }
  return false;
}

json StopCondition::ToJson() const {
  return {{"metric", metric}, {"op", CompareName(op)}, {"value", value}, {"reference", ReferenceName(reference)}};
}

json PolicyCall::ToJson() const {
  json groups = json::array();
  for (const auto& g : stop_when) {
    json conds = json::array();
    for (const auto& c : g) conds.push_back(c.ToJson());
    groups.push_back(conds);
  }
  return {{"policy", policy}, {"args", args}, {"duration", duration}, {"stop_when", groups}};
}

json PolicyCallSchema(int max_duration) {
  const json name = {{"type", "string"}, {"minLength", 1}, {"maxLength", kMaxNameLength}};
  const json condition = {
      {"type", "object"},
      {"properties",
       {{"metric", name},
        {"op", {{"type", "string"}, {"enum", {"<", "<=", ">", ">=", "==", "!="}}}},
        {"value", {{"type", "number"}}},
        {"reference", {{"type", "string"}, {"enum", {"absolute", "invocation_start"}}}}}},
      {"required", {"metric", "op", "value"}},
      {"additionalProperties", false}};
  const json group = {{"type", "array"}, {"items", condition}, {"minItems", 1}, {"maxItems", kMaxConditionsPerGroup}};
  return {{"type", "object"},
          {"properties",
           {{"policy", name},
            {"args", {{"type", "object"}}},
            {"duration", {{"type", "integer"}, {"minimum", 1}, {"maximum", max_duration}}},
            {"stop_when", {{"type", "array"}, {"items", group}, {"maxItems", kMaxGroups}}}}},
          {"required", {"policy", "duration"}},
          {"additionalProperties", false}};
}

ParsedCall ParsePolicyCall(const json& j, int max_duration) {
  ParsedCall out;
  if (auto e = agent::ValidateAgainstSchema(PolicyCallSchema(max_duration), j)) {
    out.error = *e;
    return out;
  }
  PolicyCall& c = out.call;
  c.policy = j.at("policy").get<std::string>();
  if (j.contains("args")) c.args = j.at("args");
  c.duration = j.at("duration").get<int>();
  if (j.contains("stop_when")) {
    const json& groups = j.at("stop_when");
    for (size_t g = 0; g < groups.size(); ++g) {
      StopGroup group;
      for (size_t k = 0; k < groups[g].size(); ++k) {
        const json& cj = groups[g][k];
        StopCondition s;
        s.metric = cj.at("metric").get<std::string>();
        s.op = ParseCompare(cj.at("op").get<std::string>());
        s.value = cj.at("value").get<double>();
        if (!std::isfinite(s.value)) {
          out.error = {"/stop_when/" + std::to_string(g) + "/" + std::to_string(k) + "/value", cj.at("value").dump(),
                       "not-finite", "a stop condition compares with a finite number"};
          return out;
        }
        s.reference = ParseReference(cj.value("reference", "absolute"));
        group.push_back(std::move(s));
      }
      c.stop_when.push_back(std::move(group));
    }
  }
  out.ok = true;
  return out;
}

}  // namespace appl::exec
