#include "appl/agent/selection.h"

#include <algorithm>
#include <cmath>

#include "appl/agent/json_read.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/tasks/layout.h"

namespace appl::agent {

double GroupSuccess(const std::map<std::string, CellOutcome>& cells, const std::string& group) {
  APPL_CHECK(group == "iid" || group == "c" || group == "e", "group: expected iid, c or e, got '", group, "'");
  for (const auto& [name, outcome] : cells) (void)tasks::ParseCell(name);  // unknown names throw
  double sum = 0;
  int n = 0;
  for (tasks::Cell cell : tasks::kAllCells) {
    if (std::string(tasks::GroupName(tasks::GroupOf(cell))) != group) continue;
    const std::string name(tasks::CellName(cell));
    auto it = cells.find(name);
    APPL_CHECK(it != cells.end(), "cells/", name, ": missing (group ", group, " weights all its cells equally)");
    APPL_CHECK(it->second.episodes > 0, "cells/", name, "/episodes: expected > 0, got ", it->second.episodes);
    APPL_CHECK(it->second.successes >= 0 && it->second.successes <= it->second.episodes, "cells/", name,
               "/successes: expected 0..", it->second.episodes, ", got ", it->second.successes);
    sum += it->second.rate();
    ++n;
  }
  return sum / n;
}

namespace {

using nlohmann::json;

bool Eligible(const SelectionEntry& e) {
  return e.valid && std::isfinite(e.score()) && std::isfinite(e.latency_ms) && e.latency_ms >= 0 &&
         e.parameters >= 0;
}

// The rule applied in stages; each stage narrows the indices still in the running.
struct Stages {
  int winner = -1;
  std::string decided_by = "none";
  std::vector<int> eligible, score_tied, latency_tied, parameter_tied;
  double best_score = 0, fastest_ms = 0;
};

Stages Run(const std::vector<SelectionEntry>& entries) {
  Stages d;
  for (size_t i = 0; i < entries.size(); ++i)
    if (Eligible(entries[i])) d.eligible.push_back(static_cast<int>(i));
  if (d.eligible.empty()) return d;
  d.best_score = entries[d.eligible[0]].score();
  for (int i : d.eligible) d.best_score = std::max(d.best_score, entries[i].score());
  for (int i : d.eligible)
    if (d.best_score - entries[i].score() <= kScoreTieTolerance) d.score_tied.push_back(i);
  d.fastest_ms = entries[d.score_tied[0]].latency_ms;
  for (int i : d.score_tied) d.fastest_ms = std::min(d.fastest_ms, entries[i].latency_ms);
  const double bound = (1.0 + kLatencyTolerance) * d.fastest_ms;
  for (int i : d.score_tied)
    if (entries[i].latency_ms <= bound) d.latency_tied.push_back(i);
  int64_t fewest = entries[d.latency_tied[0]].parameters;
  for (int i : d.latency_tied) fewest = std::min(fewest, entries[i].parameters);
  for (int i : d.latency_tied)
    if (entries[i].parameters == fewest) d.parameter_tied.push_back(i);
  d.winner = d.parameter_tied[0];
  for (int i : d.parameter_tied)
    if (entries[i].id < entries[d.winner].id) d.winner = i;
  if (d.eligible.size() == 1)
    d.decided_by = "only-eligible";
  else if (d.score_tied.size() == 1)
    d.decided_by = "score";
  else if (d.latency_tied.size() == 1)
    d.decided_by = "latency";
  else if (d.parameter_tied.size() == 1)
    d.decided_by = "parameters";
  else
    d.decided_by = "id";
  return d;
}

std::vector<std::string> SortedIds(const std::vector<SelectionEntry>& entries, const std::vector<int>& idx) {
  std::vector<std::string> ids;
  for (int i : idx) ids.push_back(entries[i].id);
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::string Listed(const std::vector<SelectionEntry>& entries, const std::vector<int>& idx,
                   std::string (*value)(const SelectionEntry&)) {
  std::vector<int> sorted = idx;
  std::sort(sorted.begin(), sorted.end(), [&](int a, int b) { return entries[a].id < entries[b].id; });
  std::vector<std::string> parts;
  for (int i : sorted) parts.push_back(entries[i].id + " " + value(entries[i]));
  return Join(parts, ", ");
}

std::string Ms(const SelectionEntry& e) { return FormatFixed(e.latency_ms, 2) + " ms"; }
std::string Params(const SelectionEntry& e) { return std::to_string(e.parameters); }

// One sentence that says what decided, with the numbers the rule compared.
std::string Sentence(const std::vector<SelectionEntry>& entries, const Stages& d) {
  if (d.winner < 0) return "no candidate is eligible: the selection is null";
  const std::string w = entries[d.winner].id;
  const std::string score = FormatFixed(d.best_score, 3);
  if (d.decided_by == "only-eligible") return w + " is the only eligible candidate";
  if (d.decided_by == "score") return w + " has the highest dev score (" + score + ")";
  const std::string tie = Join(SortedIds(entries, d.score_tied), ", ") + " tie on the dev score (" + score + ")";
  const std::string band = "within " + FormatFixed(1.0 + kLatencyTolerance, 1) + "x the fastest (" +
                           FormatFixed(d.fastest_ms, 2) + " ms)";
  if (d.decided_by == "latency")
    return tie + "; only " + w + "'s latency is " + band + " (" + Listed(entries, d.score_tied, Ms) + ")";
  const std::string lat = "; their latencies count as equal, " + band + " (" + Listed(entries, d.latency_tied, Ms) + ")";
  if (d.decided_by == "parameters")
    return tie + lat + "; " + w + " has the fewest parameters (" + Listed(entries, d.latency_tied, Params) + ")";
  return tie + lat + "; the parameters tie too (" + Params(entries[d.winner]) + "): the smallest id, " + w + ", wins";
}

}  // namespace

SelectionDecision DecideSelection(const std::vector<SelectionEntry>& entries) {
  const Stages d = Run(entries);
  const auto in = [](const std::vector<int>& v, size_t i) {
    return std::find(v.begin(), v.end(), static_cast<int>(i)) != v.end();
  };
  SelectionDecision out;
  if (d.winner >= 0) out.selected = entries[d.winner].id;
  out.decided_by = d.decided_by;
  out.decision = Sentence(entries, d);
  out.score_tied = SortedIds(entries, d.score_tied);
  out.latency_tied = SortedIds(entries, d.latency_tied);
  for (size_t i = 0; i < entries.size(); ++i)
    out.candidates.push_back({entries[i], Eligible(entries[i]), in(d.score_tied, i), in(d.latency_tied, i)});
  return out;
}

std::optional<std::string> SelectCandidate(const std::vector<SelectionEntry>& entries) {
  return DecideSelection(entries).selected;
}

json ExplainSelection(const std::vector<SelectionEntry>& entries) { return DecideSelection(entries).ToJson(); }

json SelectionDecision::ToJson() const {
  json list = json::array();
  for (const auto& c : candidates) {
    const SelectionEntry& e = c.entry;
    list.push_back({{"id", e.id},
                    {"eligible", c.eligible},
                    {"valid", e.valid},
                    {"score", c.eligible ? json(e.score()) : json(nullptr)},
                    {"dev_c", e.dev_c},
                    {"dev_e", e.dev_e},
                    {"latency_ms", e.latency_ms},
                    {"parameters", e.parameters},
                    {"score_tied", c.score_tied},
                    {"latency_tied", c.latency_tied}});
  }
  return {{"version", version},
          {"latency_tolerance", latency_tolerance},
          {"selected", OptionalStringJson(selected)},
          {"decided_by", decided_by},
          {"decision", decision},
          {"score_tied", score_tied},
          {"latency_tied", latency_tied},
          {"candidates", list}};
}

SelectionDecision SelectionDecision::FromJson(const json& j) {
  const std::string where = "selection rule";
  SelectionDecision d;
  d.version = ReadField<int>(j, where, "version");
  APPL_CHECK(d.version == kSelectionRuleVersion, where, "/version: ", d.version, " (this build reads version ",
             kSelectionRuleVersion, "; older records are re-derived from their candidates)");
  d.latency_tolerance = ReadField<double>(j, where, "latency_tolerance");
  d.selected = ReadOptionalString(JsonField(j, where, "selected"), where + "/selected");
  d.decided_by = ReadField<std::string>(j, where, "decided_by");
  d.decision = ReadField<std::string>(j, where, "decision");
  d.score_tied = ReadField<std::vector<std::string>>(j, where, "score_tied");
  d.latency_tied = ReadField<std::vector<std::string>>(j, where, "latency_tied");
  const std::vector<SelectionEntry> entries = EntriesFromExplanation(j);
  const json& list = j.at("candidates");
  for (size_t k = 0; k < entries.size(); ++k) {
    const std::string at = where + "/candidates/" + std::to_string(k);
    d.candidates.push_back({entries[k], ReadField<bool>(list[k], at, "eligible"),
                            ReadField<bool>(list[k], at, "score_tied"), ReadField<bool>(list[k], at, "latency_tied")});
  }
  return d;
}

json SelectionRecord::ToJson() const {
  json j = {{"candidate", OptionalStringJson(candidate)}, {"rationale", rationale}, {"rule", rule.ToJson()}};
  if (previous)
    j["previous"] = {{"rule_version", previous->rule_version},
                     {"candidate", OptionalStringJson(previous->candidate)},
                     {"decided_by", previous->decided_by},
                     {"rationale", previous->rationale}};
  return j;
}

SelectionRecord SelectionRecord::FromJson(const json& j) {
  const std::string where = "selection";
  SelectionRecord r;
  r.candidate = ReadOptionalString(JsonField(j, where, "candidate"), where + "/candidate");
  r.rationale = ReadField<std::string>(j, where, "rationale");
  r.rule = SelectionDecision::FromJson(JsonField(j, where, "rule"));
  if (j.contains("previous")) {
    const json& p = j.at("previous");
    const std::string at = where + "/previous";
    PreviousSelection prev;
    prev.rule_version = ReadField<int>(p, at, "rule_version");
    prev.candidate = ReadOptionalString(JsonField(p, at, "candidate"), at + "/candidate");
    prev.decided_by = ReadField<std::string>(p, at, "decided_by");
    prev.rationale = ReadField<std::string>(p, at, "rationale");
    r.previous = prev;
  }
  return r;
}

std::vector<SelectionEntry> EntriesFromExplanation(const json& explanation) {
  APPL_CHECK(explanation.is_object() && explanation.contains("candidates") && explanation.at("candidates").is_array(),
             "selection record: expected an object with a 'candidates' list");
  std::vector<SelectionEntry> out;
  const auto& list = explanation.at("candidates");
  for (size_t k = 0; k < list.size(); ++k) {
    const std::string where = "selection record: candidates/" + std::to_string(k);
    SelectionEntry e;
    e.id = ReadField<std::string>(list[k], where, "id");
    e.valid = ReadField<bool>(list[k], where, "valid");
    e.dev_c = ReadField<double>(list[k], where, "dev_c");
    e.dev_e = ReadField<double>(list[k], where, "dev_e");
    e.latency_ms = ReadField<double>(list[k], where, "latency_ms");
    e.parameters = ReadField<int64_t>(list[k], where, "parameters");
    out.push_back(std::move(e));
  }
  return out;
}

std::string SelectionRuleText() {
  return "maximize 0.5 dev_c + 0.5 dev_e (equal cell weights); ties: lower latency (latencies within " +
         FormatFixed(1.0 + kLatencyTolerance, 1) +
         "x the fastest tied candidate's count as equal), then fewer parameters, then the smaller id";
}

}  // namespace appl::agent
