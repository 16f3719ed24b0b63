#include "common.h"

#include <cstdio>
#include <thread>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::cli {

std::string DefaultThreads() { return "auto"; }

int ThreadsFlag(const Args& args) {
  if (args.Get("threads") == "auto") {
    const unsigned hw = std::thread::hardware_concurrency();
    return hw == 0 ? 1 : static_cast<int>(std::min(hw, 256u));
  }
  const int64_t n = args.GetInt("threads");
  APPL_CHECK(n >= 1 && n <= 256, "--threads: expected an integer in [1, 256], got ", n);
  return static_cast<int>(n);
}

std::vector<tasks::Layout> SelectLayouts(const tasks::Task& task, const Args& args) {
  if (args.Has("layout")) {
    const std::string text = args.Get("layout");
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
      throw Error("--layout: not valid JSON (" + std::string(e.what()) + "): " + text);
    }
    if (j.is_object() && !j.contains("task")) j["task"] = task.name();
    if (j.is_object() && !j.contains("split")) j["split"] = "custom";
    tasks::Layout l = tasks::Layout::FromJson(j);
    APPL_CHECK(l.task == task.name(), "--layout: layout is for task '", l.task, "', not '",
               task.name(), "'");
    tasks::ValidateLayout(task.info().factors, l);
    return {l};
  }
  const std::string split = args.Get("split");
  tasks::CheckSplitName(split);
  std::vector<tasks::Layout> layouts = task.Layouts(split);
  if (args.Has("cell")) {
    std::vector<tasks::Cell> cells;
    for (const auto& c : Split(args.Get("cell"), ',')) cells.push_back(tasks::ParseCell(c));
    std::vector<tasks::Layout> kept;
    for (const auto& l : layouts)
      if (std::find(cells.begin(), cells.end(), l.cell) != cells.end()) kept.push_back(l);
    APPL_CHECK(!kept.empty(), "--cell ", args.Get("cell"), ": split '", split,
               "' has no layouts in these cells");
    layouts = std::move(kept);
  }
  if (args.Has("limit")) {
    const int64_t limit = args.GetInt("limit");
    APPL_CHECK(limit >= 1, "--limit: expected a positive integer, got ", limit);
    if (static_cast<size_t>(limit) < layouts.size()) layouts.resize(limit);
  }
  return layouts;
}

void PrintOutcomes(const tasks::Task& task, const std::vector<tasks::LayoutOutcome>& outcomes) {
  for (const auto& g : tasks::Summarize(outcomes)) {
    std::string cells;
    for (const auto& c : g.cells) {
      cells += "  " + std::string(tasks::CellName(c.cell)) + " " + FormatFixed(100 * c.rate(), 1) +
               "% (" + std::to_string(c.successes) + "/" + std::to_string(c.n) + ")";
    }
    std::printf("%-4s %6s%%  (%d/%d)   cells:%s\n", std::string(tasks::GroupName(g.group)).c_str(),
                FormatFixed(100 * g.rate(), 1).c_str(), g.successes(), g.n(), cells.c_str());
  }
  double steps = 0;
  int ok = 0, warnings = 0;
  for (const auto& o : outcomes) {
    if (o.success) {
      steps += o.success_step;
      ++ok;
    }
    warnings += o.warnings;
  }
  std::printf("mean first-success step %.1f; simulator warnings %d\n", ok ? steps / ok : 0.0,
              warnings);
  int failures = 0;
  const auto& metric_specs = task.info().metrics;
  for (const auto& o : outcomes) {
    if (o.success) continue;
    if (failures++ == 0) std::printf("failed states:\n");
    std::string metrics;
    for (size_t i = 0; i + 1 < metric_specs.size(); ++i) {
      metrics += " " + metric_specs[i].name + "=" + FormatFixed(o.final_metrics[i], 4);
    }
    std::printf("  %s  factors (%s, %s)  seed %llu  after %d steps:%s\n", o.layout.Id().c_str(),
                FormatFixed(o.layout.factors[0], 4).c_str(),
                FormatFixed(o.layout.factors[1], 4).c_str(),
                static_cast<unsigned long long>(o.layout.seed), o.steps, metrics.c_str());
  }
  if (failures == 0) std::printf("failed states: none\n");
}

std::string Pad(std::string s, size_t width) {
  if (s.size() < width) s.resize(width, ' ');
  return s;
}

}  // namespace appl::cli
