// Condition records of every version (see exp1_condition.h).
#include "appl/eval/exp1_condition.h"

#include <algorithm>

#include "appl/agent/json_read.h"
#include "appl/core/error.h"

namespace appl::eval {
using agent::JsonField;
using agent::OptionalStringJson;
using agent::ReadField;
using agent::ReadFieldOr;
using nlohmann::json;

namespace {

constexpr const char* kSystems[] = {"B0", "B1", "q1", "q3", "q4"};

json CellsJson(const std::map<std::string, agent::CellOutcome>& cells) {
  json j = json::object();
  for (const auto& [name, c] : cells) j[name] = {{"successes", c.successes}, {"episodes", c.episodes}};
  return j;
}

std::map<std::string, agent::CellOutcome> ReadCells(const json& j, const std::string& where) {
  std::map<std::string, agent::CellOutcome> out;
  if (!j.is_object()) throw Error(where + ": expected an object of cells");
  for (const auto& [name, c] : j.items())
    out[name] = {ReadField<int>(c, where + "/" + name, "successes"), ReadField<int>(c, where + "/" + name, "episodes")};
  return out;
}

json MachineJson(const std::optional<agent::MachineInfo>& m) { return m ? m->ToJson() : json(nullptr); }

std::optional<agent::MachineInfo> ReadMachine(const json& j, const std::string& where) {
  if (j.is_null()) return std::nullopt;
  try {
    return agent::MachineInfo::FromJson(j);
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
}

Exp1ModelRecord ReadModel(const json& j, const std::string& where) {
  Exp1ModelRecord m;
  m.id = ReadField<std::string>(j, where, "id");
  m.family = agent::ReadOptionalString(j.value("family", json(nullptr)), where + "/family");
  m.title = ReadFieldOr<std::string>(j, where, "title", "");
  if (j.contains("status")) m.status = ReadField<std::string>(j, where, "status");
  m.valid = ReadField<bool>(j, where, "valid");
  if (!m.valid) return m;
  m.program_sha256 = ReadFieldOr<std::string>(j, where, "program_sha256", "");
  m.training_key = ReadFieldOr<std::string>(j, where, "training_key", "");
  m.package = ReadFieldOr<std::string>(j, where, "package", "");
  m.parameters = ReadFieldOr<int64_t>(j, where, "parameters", 0);
  m.latency_ms = ReadFieldOr<double>(j, where, "latency_ms", 0.0);
  if (j.contains("dev")) m.dev = ReadCells(j.at("dev"), where + "/dev");
  m.test = Exp1TestRecord::FromJson(JsonField(j, where, "test"), where + "/test");
  if (j.contains("machine") && j.at("machine").is_object()) {
    m.dev_machine = ReadMachine(j.at("machine").value("dev", json(nullptr)), where + "/machine/dev");
    m.test_machine = ReadMachine(j.at("machine").value("test", json(nullptr)), where + "/machine/test");
  }
  return m;
}

json ModelJson(const Exp1ModelRecord& m) {
  json j = {{"id", m.id}, {"family", OptionalStringJson(m.family)}, {"title", m.title}, {"valid", m.valid}};
  if (m.status) j["status"] = *m.status;
  if (!m.valid) return j;
  j["program_sha256"] = m.program_sha256;
  j["training_key"] = m.training_key;
  j["package"] = m.package;
  j["parameters"] = m.parameters;
  j["latency_ms"] = m.latency_ms;
  j["dev"] = CellsJson(m.dev);
  j["test"] = m.test.ToJson();
  j["machine"] = {{"dev", MachineJson(m.dev_machine)}, {"test", MachineJson(m.test_machine)}};
  return j;
}

// A version-1 selection, re-derived under the current rule from the inputs it recorded.
agent::SelectionRecord Rederive(const json& old, const std::string& where) {
  std::vector<agent::SelectionEntry> entries;
  try {
    entries = agent::EntriesFromExplanation(JsonField(old, where, "rule"));
  } catch (const Error& e) {
    throw Error(where + "/rule: " + e.what());
  }
  agent::SelectionRecord r;
  r.rule = agent::DecideSelection(entries);
  r.candidate = r.rule.selected;
  r.rationale = "re-derived from the recorded dev results under selection rule " +
                std::to_string(agent::kSelectionRuleVersion) + " (decided by " + r.rule.decided_by + ")";
  agent::PreviousSelection p;
  p.rule_version = old.at("rule").value("version", 1);
  p.candidate = agent::ReadOptionalString(old.value("candidate", json(nullptr)), where + "/candidate");
  p.decided_by = old.at("rule").value("decided_by", "");
  p.rationale = old.value("rationale", "");
  r.previous = p;
  return r;
}

}  // namespace

json Exp1TestRecord::ToJson() const {
  json list = json::array();
  for (const auto& e : episodes)
    list.push_back({{"index", e.index},
                    {"cell", e.cell},
                    {"seed", e.seed},
                    {"success", e.success},
                    {"success_step", e.success_step},
                    {"steps", e.steps},
                    {"warnings", e.warnings}});
  return {{"key", key}, {"cells", CellsJson(cells)}, {"episodes", list}};
}

Exp1TestRecord Exp1TestRecord::FromJson(const json& j, const std::string& where) {
  Exp1TestRecord t;
  t.key = ReadFieldOr<std::string>(j, where, "key", "");
  if (j.contains("cells")) t.cells = ReadCells(j.at("cells"), where + "/cells");
  const json& episodes = JsonField(j, where, "episodes");
  if (!episodes.is_array()) throw Error(where + "/episodes: expected a list");
  for (size_t k = 0; k < episodes.size(); ++k) {
    const json& e = episodes[k];
    const std::string at = where + "/episodes/" + std::to_string(k);
    Exp1TestEpisode ep;
    ep.index = ReadField<int>(e, at, "index");
    ep.cell = ReadField<std::string>(e, at, "cell");
    ep.seed = ReadFieldOr<uint64_t>(e, at, "seed", 0);
    ep.success = ReadField<bool>(e, at, "success");
    ep.success_step = ReadFieldOr<int>(e, at, "success_step", -1);
    ep.steps = ReadFieldOr<int>(e, at, "steps", 0);
    ep.warnings = ReadFieldOr<int>(e, at, "warnings", 0);
    t.episodes.push_back(ep);
  }
  return t;
}

const Exp1ModelRecord* Exp1ConditionRecord::SystemModel(const std::string& system) const {
  const auto s = systems.find(system);
  if (s == systems.end() || !s->second) return nullptr;
  const auto m = models.find(*s->second);
  return m != models.end() && m->second.valid ? &m->second : nullptr;
}

std::vector<agent::MachineInfo> Exp1ConditionRecord::Machines() const {
  std::vector<agent::MachineInfo> out;
  const auto add = [&](const std::optional<agent::MachineInfo>& m) {
    if (m && std::find(out.begin(), out.end(), *m) == out.end()) out.push_back(*m);
  };
  add(machine);
  for (const auto& [id, m] : models) {
    add(m.dev_machine);
    add(m.test_machine);
  }
  return out;
}

json Exp1ConditionRecord::ToJson() const {
  json sys = json::object(), sel = json::object(), mod = json::object();
  for (const auto& [k, v] : systems) sys[k] = OptionalStringJson(v);
  for (const auto& [k, v] : selections) sel[k] = v.ToJson();
  for (const auto& [k, v] : models) mod[k] = ModelJson(v);
  return {{"format", kConditionFormat},
          {"version", kConditionVersion},
          {"task", task},
          {"n", n},
          {"demos", demos},
          {"data_sha256", data_sha256},
          {"designer", designer},
          {"session", session},
          {"machine", MachineJson(machine)},
          {"systems", sys},
          {"selections", sel},
          {"models", mod},
          {"designer_report", {{"refusals", refusals}, {"extra", designer_extra}}},
          {"work",
           {{"seconds", work.seconds},
            {"trainings", work.trainings},
            {"dev_evaluations", work.dev_evaluations},
            {"test_evaluations", work.test_evaluations}}}};
}

Exp1ConditionRecord Exp1ConditionRecord::FromJson(const json& j) {
  APPL_CHECK(j.is_object(), "condition record: expected an object");
  Exp1ConditionRecord c;
  c.task = ReadField<std::string>(j, "condition", "task");
  c.n = ReadField<int>(j, "condition", "n");
  const std::string where = "condition " + c.task + " N=" + std::to_string(c.n);
  const std::string format = ReadFieldOr<std::string>(j, where, "format", kConditionFormat);
  APPL_CHECK(format == kConditionFormat, where, "/format: '", format, "', expected '", kConditionFormat, "'");
  const int version = ReadFieldOr<int>(j, where, "version", 1);
  APPL_CHECK(version >= 1 && version <= kConditionVersion, where, "/version: ", version, " (this build reads 1..",
             kConditionVersion, ")");
  c.demos = ReadFieldOr<std::string>(j, where, "demos", "");
  c.data_sha256 = ReadFieldOr<std::string>(j, where, "data_sha256", "");
  c.designer = ReadFieldOr<std::string>(j, where, "designer", "");
  c.session = ReadFieldOr<std::string>(j, where, "session", "");
  c.machine = ReadMachine(j.value("machine", json(nullptr)), where + "/machine");
  const json& systems = JsonField(j, where, "systems");
  for (const char* s : kSystems)
    c.systems[s] = agent::ReadOptionalString(JsonField(systems, where + "/systems", s), where + "/systems/" + s);
  const json& models = JsonField(j, where, "models");
  APPL_CHECK(models.is_object(), where, "/models: expected an object");
  for (const auto& [id, m] : models.items()) c.models[id] = ReadModel(m, where + "/models/" + id);
  if (j.contains("selections")) {
    for (const auto& [slot, s] : j.at("selections").items()) {
      const std::string at = where + "/selections/" + slot;
      if (version >= 2) {
        try {
          c.selections[slot] = agent::SelectionRecord::FromJson(s);
        } catch (const Error& e) {
          throw Error(at + ": " + e.what());
        }
      } else if (s.contains("rule")) {
        c.selections[slot] = Rederive(s, at);
        if (c.systems.count(slot)) c.systems[slot] = c.selections[slot].candidate;
      }
    }
  }
  if (j.contains("designer_report")) {
    c.refusals = ReadFieldOr<int>(j.at("designer_report"), where + "/designer_report", "refusals", 0);
    c.designer_extra = j.at("designer_report").value("extra", json::object());
  }
  const json& work = JsonField(j, where, "work");
  c.work.seconds = ReadField<double>(work, where + "/work", "seconds");
  c.work.trainings = ReadField<int>(work, where + "/work", "trainings");
  c.work.dev_evaluations = ReadFieldOr<int>(work, where + "/work", "dev_evaluations", 0);
  c.work.test_evaluations = ReadFieldOr<int>(work, where + "/work", "test_evaluations", 0);
  return c;
}

}  // namespace appl::eval
