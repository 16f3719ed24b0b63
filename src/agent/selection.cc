#include "appl/agent/selection.h"

#include <cmath>

#include "appl/core/error.h"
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

// < 0: a is preferred, > 0: b is preferred; `why` names the deciding criterion.
int Compare(const SelectionEntry& a, const SelectionEntry& b, std::string* why) {
  const double sa = a.score(), sb = b.score();
  if (std::fabs(sa - sb) > kScoreTieTolerance) {
    *why = "score";
    return sa > sb ? -1 : 1;
  }
  if (a.latency_ms != b.latency_ms) {
    *why = "latency";
    return a.latency_ms < b.latency_ms ? -1 : 1;
  }
  if (a.parameters != b.parameters) {
    *why = "parameters";
    return a.parameters < b.parameters ? -1 : 1;
  }
  *why = "id";
  return a.id < b.id ? -1 : (a.id > b.id ? 1 : 0);
}

// Index of the winner and the criterion that separated it from the runner-up.
int Winner(const std::vector<SelectionEntry>& entries, std::string* why) {
  int best = -1;
  for (size_t i = 0; i < entries.size(); ++i) {
    if (!Eligible(entries[i])) continue;
    std::string unused;
    if (best < 0 || Compare(entries[i], entries[best], &unused) < 0) best = static_cast<int>(i);
  }
  if (best < 0) {
    *why = "none";
    return -1;
  }
  // The deciding criterion is the one that separates the winner from its closest rival.
  int rival = -1;
  std::string rival_why;
  static const std::map<std::string, int> kDepth = {{"score", 0}, {"latency", 1}, {"parameters", 2}, {"id", 3}};
  for (size_t i = 0; i < entries.size(); ++i) {
    if (static_cast<int>(i) == best || !Eligible(entries[i])) continue;
    std::string w;
    Compare(entries[best], entries[i], &w);
    if (rival < 0 || kDepth.at(w) > kDepth.at(rival_why)) {
      rival = static_cast<int>(i);
      rival_why = w;
    }
  }
  *why = rival < 0 ? "only-eligible" : rival_why;
  return best;
}

}  // namespace

std::optional<std::string> SelectCandidate(const std::vector<SelectionEntry>& entries) {
  std::string why;
  const int w = Winner(entries, &why);
  if (w < 0) return std::nullopt;
  return entries[w].id;
}

nlohmann::json ExplainSelection(const std::vector<SelectionEntry>& entries) {
  std::string why;
  const int w = Winner(entries, &why);
  nlohmann::json list = nlohmann::json::array();
  for (const auto& e : entries) {
    list.push_back({{"id", e.id},
                    {"eligible", Eligible(e)},
                    {"valid", e.valid},
                    {"score", Eligible(e) ? nlohmann::json(e.score()) : nlohmann::json(nullptr)},
                    {"dev_c", e.dev_c},
                    {"dev_e", e.dev_e},
                    {"latency_ms", e.latency_ms},
                    {"parameters", e.parameters}});
  }
  return {{"selected", w < 0 ? nlohmann::json(nullptr) : nlohmann::json(entries[w].id)},
          {"decided_by", why},
          {"candidates", list}};
}

}  // namespace appl::agent
