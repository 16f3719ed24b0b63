#include "appl/agent/selection.h"

#include <algorithm>
#include <cmath>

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

bool Eligible(const SelectionEntry& e) {
  return e.valid && std::isfinite(e.score()) && std::isfinite(e.latency_ms) && e.latency_ms >= 0 &&
         e.parameters >= 0;
}

// The rule applied in stages; each stage narrows the set of indices still in the running.
struct Decision {
  int winner = -1;
  std::string decided_by = "none";
  std::vector<int> eligible, score_tied, latency_tied, parameter_tied;
  double best_score = 0, fastest_ms = 0;
};

Decision Decide(const std::vector<SelectionEntry>& entries) {
  Decision d;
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

std::string Ids(const std::vector<SelectionEntry>& entries, const std::vector<int>& idx) {
  std::vector<std::string> ids;
  for (int i : idx) ids.push_back(entries[i].id);
  std::sort(ids.begin(), ids.end());
  return Join(ids, ", ");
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
std::string Sentence(const std::vector<SelectionEntry>& entries, const Decision& d) {
  if (d.winner < 0) return "no candidate is eligible: the selection is null";
  const std::string w = entries[d.winner].id;
  const std::string score = FormatFixed(d.best_score, 3);
  if (d.decided_by == "only-eligible") return w + " is the only eligible candidate";
  if (d.decided_by == "score") return w + " has the highest dev score (" + score + ")";
  const std::string tie = Ids(entries, d.score_tied) + " tie on the dev score (" + score + ")";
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

std::optional<std::string> SelectCandidate(const std::vector<SelectionEntry>& entries) {
  const Decision d = Decide(entries);
  if (d.winner < 0) return std::nullopt;
  return entries[d.winner].id;
}

nlohmann::json ExplainSelection(const std::vector<SelectionEntry>& entries) {
  const Decision d = Decide(entries);
  const auto in = [](const std::vector<int>& v, size_t i) {
    return std::find(v.begin(), v.end(), static_cast<int>(i)) != v.end();
  };
  const auto ids = [&](const std::vector<int>& v) {
    std::vector<std::string> out;
    for (int i : v) out.push_back(entries[i].id);
    std::sort(out.begin(), out.end());
    return out;
  };
  nlohmann::json list = nlohmann::json::array();
  for (size_t i = 0; i < entries.size(); ++i) {
    const SelectionEntry& e = entries[i];
    list.push_back({{"id", e.id},
                    {"eligible", Eligible(e)},
                    {"valid", e.valid},
                    {"score", Eligible(e) ? nlohmann::json(e.score()) : nlohmann::json(nullptr)},
                    {"dev_c", e.dev_c},
                    {"dev_e", e.dev_e},
                    {"latency_ms", e.latency_ms},
                    {"parameters", e.parameters},
                    {"score_tied", in(d.score_tied, i)},
                    {"latency_tied", in(d.latency_tied, i)}});
  }
  return {{"version", kSelectionRuleVersion},
          {"latency_tolerance", kLatencyTolerance},
          {"selected", d.winner < 0 ? nlohmann::json(nullptr) : nlohmann::json(entries[d.winner].id)},
          {"decided_by", d.decided_by},
          {"decision", Sentence(entries, d)},
          {"score_tied", ids(d.score_tied)},
          {"latency_tied", ids(d.latency_tied)},
          {"candidates", list}};
}

std::vector<SelectionEntry> EntriesFromExplanation(const nlohmann::json& explanation) {
  APPL_CHECK(explanation.is_object() && explanation.contains("candidates") && explanation.at("candidates").is_array(),
             "selection record: expected an object with a 'candidates' list");
  std::vector<SelectionEntry> out;
  const auto& list = explanation.at("candidates");
  for (size_t k = 0; k < list.size(); ++k) {
    const auto& c = list[k];
    const std::string where = "selection record: candidates/" + std::to_string(k);
    for (const char* f : {"id", "valid", "dev_c", "dev_e", "latency_ms", "parameters"})
      APPL_CHECK(c.contains(f), where, "/", f, ": missing");
    SelectionEntry e;
    e.id = c.at("id").get<std::string>();
    e.valid = c.at("valid").get<bool>();
    e.dev_c = c.at("dev_c").get<double>();
    e.dev_e = c.at("dev_e").get<double>();
    e.latency_ms = c.at("latency_ms").get<double>();
    e.parameters = c.at("parameters").get<int64_t>();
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
