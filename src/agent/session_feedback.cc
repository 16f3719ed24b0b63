// The design session's feedback and selection handlers, and its typed summary (see
// session_tools.h and session.h).
#include "session_tools.h"

#include "appl/agent/json_read.h"
#include "appl/core/error.h"
#include "appl/tasks/layout.h"

namespace appl::agent {
using nlohmann::json;

namespace {

int CandidateIndex(const std::string& id) { return id[1] - '1'; }  // "A1" -> 0 (ids are schema-checked)

}  // namespace

// ---- typed results --------------------------------------------------------------------

ModelFeedback ModelFeedback::FromDev(const std::string& id, const DevResult& r) {
  for (tasks::Cell cell : tasks::kAllCells)
    if (!r.cells.count(std::string(tasks::CellName(cell))))
      throw Error("the evaluator returned no result for cell " + std::string(tasks::CellName(cell)));
  ModelFeedback f;
  f.id = id;
  f.valid = true;
  f.cells = r.cells;
  f.iid = GroupSuccess(r.cells, "iid");
  f.c = GroupSuccess(r.cells, "c");
  f.e = GroupSuccess(r.cells, "e");
  f.ood = 0.5 * f.c + 0.5 * f.e;
  f.latency_ms = r.latency_ms;
  f.parameters = r.parameters;
  return f;
}

ModelFeedback ModelFeedback::Invalid(const std::string& id, const std::string& reason) {
  ModelFeedback f;
  f.id = id;
  f.valid = false;
  f.reason = reason;
  return f;
}

json ModelFeedback::ToJson() const {
  if (!valid) return {{"id", id}, {"valid", false}, {"reason", reason}};
  json cell_json = json::object();
  for (const auto& [name, o] : cells)
    cell_json[name] = {{"successes", o.successes}, {"episodes", o.episodes}, {"rate", o.rate()}};
  return {{"id", id},   {"valid", true}, {"cells", cell_json}, {"iid", iid},
          {"c", c},     {"e", e},        {"ood", ood},         {"latency_ms", latency_ms},
          {"parameters", parameters}};
}

json CandidateSummary::ToJson() const {
  json j = {{"status", status},
            {"version", version},
            {"compiled", compiled},
            {"checks_used", checks_used},
            {"checks_left", checks_left}};
  if (prior_sha256) j["prior_sha256"] = *prior_sha256;
  if (design_sha256) j["design_sha256"] = *design_sha256;
  if (program_sha256) j["program_sha256"] = *program_sha256;
  if (status == "invalid") j["reason"] = reason;
  if (frozen) j["frozen"] = true;
  return j;
}

const SelectionRecord* SessionSummary::selection(const std::string& slot) const {
  const auto it = selections.find(slot);
  return it == selections.end() ? nullptr : &it->second;
}

json SessionSummary::ToJson() const {
  json cands = json::object(), fb = json::object(), sel = json::object();
  for (const auto& [id, c] : candidates) cands[id] = c.ToJson();
  for (const auto& [id, f] : feedback) fb[id] = f.ToJson();
  for (const auto& [slot, s] : selections) sel[slot] = s.ToJson();
  return {{"task", task},
          {"n", n},
          {"designer", designer},
          {"data_sha256", data_sha256},
          {"demos", demos},
          {"phase", PhaseName(phase)},
          {"candidates", cands},
          {"feedback", fb},
          {"selections", sel},
          {"calls", calls}};
}

SessionSummary SessionTools::Summary() const {
  SessionSummary s;
  s.task = opt_.task;
  s.n = opt_.n;
  s.designer = opt_.designer;
  s.data_sha256 = data_.data.data_sha256;
  for (const auto& d : data_.demos) s.demos.push_back(d.layout_id);
  s.phase = Progress().phase();
  for (const auto& c : cand_) {
    if (c.status == "empty") continue;
    CandidateSummary j;
    j.status = c.status;
    j.version = c.version;
    j.compiled = c.compiled;
    j.checks_used = c.checks_used();
    j.checks_left = opt_.max_checks_per_candidate - c.checks_used();
    if (!c.prior_text.empty()) {
      j.prior_sha256 = c.prior_sha;
      j.design_sha256 = c.design_sha;
      if (c.compiled) j.program_sha256 = c.program->Sha256();
    }
    j.reason = c.invalid_reason;
    j.frozen = c.frozen();
    s.candidates[c.id] = j;
  }
  s.feedback = feedback_;
  s.selections = selections_;
  s.calls = calls_;
  return s;
}

// ---- feedback and selection -----------------------------------------------------------

ModelFeedback SessionTools::Evaluate(const std::string& id, const json& program, const std::string& sha) const {
  const ModelRequest req{id, data_.task->name(), opt_.n, program, sha};
  try {
    return ModelFeedback::FromDev(id, opt_.evaluator->EvaluateDev(req));
  } catch (const Error& e) {
    throw ToolRefusal("evaluator", id, "evaluation-failed", std::string("development evaluation failed: ") + e.what());
  }
}

std::vector<SelectionEntry> SessionTools::Entries(const std::map<std::string, ModelFeedback>& fb, int count) const {
  std::vector<SelectionEntry> out;
  for (int k = 0; k < count; ++k) {
    SelectionEntry e;
    e.id = kCandidateIds[k];
    const auto it = fb.find(e.id);
    if (it == fb.end() || !it->second.valid) {
      e.valid = false;
    } else {
      e.dev_c = it->second.c;
      e.dev_e = it->second.e;
      e.latency_ms = it->second.latency_ms;
      e.parameters = it->second.parameters;
    }
    out.push_back(e);
  }
  return out;
}

json SessionTools::GetDevFeedback(const json&) {
  Progress().RequireFeedbackAllowed();
  if (opt_.evaluator == nullptr) throw ToolRefusal("evaluator", "", "no-evaluator", "this session has no evaluator");
  // Evaluated into a copy: a failed evaluation leaves the delivered feedback unchanged.
  std::map<std::string, ModelFeedback> fb = feedback_;
  std::vector<std::string> ids = {"B0", "B1", "A1", "A2", "A3"};
  const bool a4 = cand_[3].frozen();
  if (a4) ids.push_back("A4");
  for (const auto& id : ids) {
    if (fb.count(id)) continue;
    if (id[0] == 'B') {
      fb[id] = Evaluate(id, data_.baselines.at(id), data_.baseline_sha.at(id));
      continue;
    }
    const CandidateState& c = cand_[CandidateIndex(id)];
    fb[id] = c.status == "invalid" ? ModelFeedback::Invalid(id, c.invalid_reason) : Evaluate(id, c.prior, c.prior_sha);
  }
  feedback_ = fb;
  ++feedback_calls_;
  if (a4) a4_feedback_ = true;
  json models = json::array();
  for (const auto& id : ids) models.push_back(fb.at(id).ToJson());
  return {{"split", "dev"},
          {"models", models},
          {"rule", SelectionRuleText()},
          {"rule_selection", ExplainSelection(Entries(fb, a4 ? 4 : 3))}};
}

json SessionTools::RecordSelection(const json& a) {
  const std::string slot = a.at("slot").get<std::string>();
  const json& choice = a.at("candidate");
  Progress().RequireSelectionAllowed(slot);
  const int pool = slot == "q3" ? 3 : 4;
  if (choice.is_string()) {
    const std::string c = choice.get<std::string>();
    if (c == "B0" || c == "B1")
      throw ToolRefusal("/candidate", c, "baseline-not-selectable", "the baselines are references, never selections");
    bool known = false;
    for (int k = 0; k < pool; ++k) known = known || c == kCandidateIds[k];
    if (!known)
      throw ToolRefusal("/candidate", c, "not-a-" + slot + "-candidate",
                        slot + " chooses among " + std::string(pool == 3 ? "A1-A3" : "A1-A4") + " or null");
  }
  SelectionRecord record;
  record.rule = DecideSelection(Entries(feedback_, pool));
  if (OptionalStringJson(record.rule.selected) != choice)
    throw ToolRefusal("/candidate", choice.dump(), "selection-rule-mismatch",
                      "the frozen rule selects " + OptionalStringJson(record.rule.selected).dump() + " (decided by " +
                          record.rule.decided_by + ")");
  record.candidate = record.rule.selected;
  record.rationale = a.value("rationale", "");
  selections_[slot] = record;
  json out = record.ToJson();
  out["slot"] = slot;
  return out;
}

}  // namespace appl::agent
