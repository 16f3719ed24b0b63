#include "appl/runtime/tools.h"

#include <sstream>

#include "appl/core/error.h"

namespace appl::runtime {

using agent::ToolError;
using agent::ToolRefusal;
using agent::ToolResult;
using nlohmann::json;

namespace {

json Object(json properties, std::vector<std::string> required = {}) {
  json s = {{"type", "object"}, {"properties", std::move(properties)}, {"additionalProperties", false}};
  if (!required.empty()) s["required"] = required;
  return s;
}

json String(int max_length) { return {{"type", "string"}, {"minLength", 1}, {"maxLength", max_length}}; }

ToolError ErrorFromJson(const json& e) {
  return ToolError{e.at("field").get<std::string>(), e.at("value").get<std::string>(), e.at("rule").get<std::string>(),
                   e.at("message").get<std::string>()};
}

}  // namespace

void SessionOptions::Validate() const {
  APPL_CHECK(max_requests >= 1, "runtime session: max_requests = ", max_requests, ": must be >= 1");
  APPL_CHECK(max_notes >= 1, "runtime session: max_notes = ", max_notes, ": must be >= 1");
  APPL_CHECK(max_note_chars >= 1, "runtime session: max_note_chars = ", max_note_chars, ": must be >= 1");
}

json TranscriptEntry::ToJson() const { return {{"turn", turn}, {"tool", tool}, {"args", args}, {"result", result.ToJson()}}; }

TranscriptEntry TranscriptEntry::FromJson(const json& j) {
  TranscriptEntry e;
  try {
    e.turn = j.at("turn").get<int>();
    e.tool = j.at("tool").get<std::string>();
    e.args = j.at("args");
    const json& r = j.at("result");
    e.result.ok = r.at("ok").get<bool>();
    if (e.result.ok)
      e.result.value = r.at("value");
    else
      e.result.error = ErrorFromJson(r.at("error"));
  } catch (const json::exception& ex) {
    throw Error(std::string("transcript entry: ") + ex.what() + " (keys: turn, tool, args, result {ok, value | error})");
  }
  return e;
}

std::string TranscriptToJsonl(const std::vector<TranscriptEntry>& entries) {
  std::string out;
  for (const auto& e : entries) out += e.ToJson().dump() + "\n";
  return out;
}

std::vector<TranscriptEntry> TranscriptFromJsonl(const std::string& text) {
  std::vector<TranscriptEntry> out;
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    try {
      out.push_back(TranscriptEntry::FromJson(json::parse(line)));
    } catch (const std::exception& e) {
      throw Error("transcript line " + std::to_string(n) + ": " + e.what());
    }
  }
  return out;
}

RuntimeSession::RuntimeSession(exec::Executor& executor, const Catalogue& catalogue, SessionOptions options)
    : executor_(executor), catalogue_(catalogue), options_(options) {
  options_.Validate();
  catalogue_.Validate(executor_.env().spec());
  Register();
}

RuntimeSession::~RuntimeSession() = default;

void RuntimeSession::Register() {
  tools_.Add({"catalogue", "Lists the library's skills in demonstrated order (entry predicates, exit criterion, handoff) "
                           "and each skill's policies with their verification summaries.",
              Object(json::object())},
             [this](const json&) { return catalogue_.ToJson(); });
  tools_.Add({"read_contract",
              "Returns one policy's interface: its prior's description (d), the skill's handoff cues (h), its "
              "training support (s), its verification (v), its usage note and its argument schema; "
              "`applicability` checks the current state against the support for a call with `args` (default: {}).",
              Object({{"policy", String(200)}, {"args", {{"type", "object"}}}}, {"policy"})},
             [this](const json& a) { return ReadContract(a); });
  tools_.Add({"observe", "Returns the episode now: steps, goal, whether it holds, metrics, predicates and (unless "
                         "observation is false) the observation by field.",
              Object({{"observation", {{"type", "boolean"}}}})},
             [this](const json& a) { return Observe(a); });
  tools_.Add({"call_policy",
              "Runs one policy call (policy, args, duration, stop_when) and returns why it stopped, its steps, "
              "the metric ranges over the call and the state after it.",
              exec::PolicyCallSchema()},
             [this](const json& a) { return CallPolicy(a); });
  tools_.Add({"notebook", "Appends a note (if `append` is given) to this episode's notebook and returns all its notes.",
              Object({{"append", String(options_.max_note_chars)}})},
             [this](const json& a) { return Notebook(a); });
  tools_.Add({"finish", "Ends this episode's session; no request is answered after it.",
              Object({{"reason", String(1000)}}, {"reason"})},
             [this](const json& a) { return Finish(a); });
}

json RuntimeSession::DescribeTools() const { return tools_.Describe(); }

ToolResult RuntimeSession::Request(const std::string& tool, const json& args) {
  ToolResult result;
  try {
    if (requests() >= options_.max_requests)
      result = ToolResult::Fail({"tool", tool, "request-limit",
                                 "this episode's " + std::to_string(options_.max_requests) +
                                     " requests are used up; nothing more is answered"});
    else if (finished_)
      result = ToolResult::Fail({"tool", tool, "session-finished", "finish was called; nothing more is answered"});
    else
      result = tools_.Call(tool, args);  // never throws
  } catch (const std::exception& e) {  // only allocation failures could reach here
    result = ToolResult::Fail({"tool", tool, "internal", std::string("unexpected failure: ") + e.what()});
  }
  TranscriptEntry entry;
  entry.turn = requests() + 1;
  entry.tool = tool;
  entry.args = args;
  entry.result = result;
  transcript_.push_back(std::move(entry));
  return result;
}

json RuntimeSession::ReadContract(const json& a) const {
  const std::string name = a.at("policy").get<std::string>();
  const auto [skill, policy] = catalogue_.FindPolicy(name);
  if (!policy) {
    std::string known;
    for (const auto& s : catalogue_.skills)
      for (const auto& p : s.policies) known += (known.empty() ? "" : ", ") + p.name;
    throw ToolRefusal("/policy", name, "unknown-policy", "no policy of that name in the catalogue; its policies are " + known);
  }
  return {{"policy", policy->name},
          {"skill", skill->name},
          {"prior", policy->prior},
          {"d", policy->description},
          {"h",
           {{"description", skill->description},
            {"entry", skill->entry},
            {"criterion", skill->criterion},
            {"exit", skill->exit},
            {"criterion_steps", {skill->min_steps, skill->max_steps}},
            {"handoff", skill->handoff},
            {"predecessor", skill->order > 0 ? json(catalogue_.skills[skill->order - 1].name) : json()},
            {"successor", skill->order + 1 < static_cast<int>(catalogue_.skills.size())
                              ? json(catalogue_.skills[skill->order + 1].name)
                              : json()}}},
          {"s", policy->support},
          {"applicability", Applicability(*policy, a.value("args", json::object()))},
          {"v", {{"passed", policy->passed}, {"runs", policy->runs}, {"transient", policy->transient}}},
          {"usage", policy->usage},
          {"args_schema", policy->args_schema}};
}

json RuntimeSession::Applicability(const CataloguePolicy& policy, const json& args) const {
  if (policy.support.is_null()) return nullptr;  // the catalogue shows no support (or there is none)
  const exec::CallablePolicy* callable = executor_.policies().Find(policy.name);
  if (callable == nullptr) return nullptr;
  try {
    return callable->Applicability(executor_.env(), args);
  } catch (const std::exception& e) {
    return {{"error", e.what()}};
  }
}

json RuntimeSession::Observe(const json& a) const {
  json state = executor_.Observe();
  if (!a.value("observation", true)) state.erase("observation");
  return state;
}

json RuntimeSession::CallPolicy(const json& a) {
  const exec::CallOutcome outcome = executor_.Call(a);
  if (!outcome.ok) throw ToolRefusal(outcome.error);
  return outcome.ToJson();
}

json RuntimeSession::Notebook(const json& a) {
  if (a.contains("append")) {
    if (static_cast<int>(notes_.size()) >= options_.max_notes)
      throw ToolRefusal("/append", "(note " + std::to_string(notes_.size() + 1) + ")", "notebook-full",
                        "the notebook holds its " + std::to_string(options_.max_notes) + " notes; read it instead");
    notes_.push_back(a.at("append").get<std::string>());
  }
  return {{"notes", notes_}};
}

json RuntimeSession::Finish(const json& a) {
  finished_ = true;
  finish_reason_ = a.at("reason").get<std::string>();
  return {{"reason", finish_reason_},
          {"goal_reached", executor_.goal_reached()},
          {"goal_step", executor_.goal_step()},
          {"goal_holds", executor_.goal_holds()},
          {"episode_steps", executor_.steps()},
          {"calls", executor_.calls()},
          {"requests", requests() + 1}};
}

}  // namespace appl::runtime
