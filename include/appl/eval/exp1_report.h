// The Exp. 1 report: gathers the condition.json files of a run directory into
// results.json and writes the tables (Markdown and CSV), the bootstrap intervals and the
// plot of OOD success against N (docs/exp1.md has the formats).
//
//   results.json            config, every condition (models, cells, episodes), the summary
//   tables/main.{md,csv}    macro IID and OOD per N and the mean OOD; rows B0, B1, q1, q3, q4
//   tables/per_task.{md,csv}    IID, C, E and OOD per task, N and system
//   tables/intervals.{md,csv}   macro OOD with 95% paired stratified bootstrap intervals,
//                               and the paired differences q4 - B0, q4 - B1, q3 - B1
//   ood_vs_n.svg            OOD success per task (and the macro mean) against N
//   report.md               all of the above on one page, with the selections and timings
//
// Systems: B0 and B1 are the baselines; q1 is A1; q3 and q4 are the candidates the frozen
// rule selected in the session.  A system whose model does not exist (A1 submitted
// invalid, or a null selection) scores 0 on every state and is marked in the tables.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::eval {

/// The reported systems, in table order.
inline constexpr const char* kExp1Systems[] = {"B0", "B1", "q1", "q3", "q4"};

struct Exp1ReportOptions {
  int resamples = 20000;
  uint64_t seed = 0;
  double level = 0.95;
  std::string command;  ///< quoted in report.md; empty: the command kept in config.json

  /// Throws OptionError (agent/options.h, owner "exp1 report"): resamples outside
  /// [100, 1000000], level outside (0, 1).
  void Validate() const;
};

struct Exp1Report {
  nlohmann::json results;                   ///< what results.json holds
  std::vector<std::filesystem::path> files; ///< every file written, results.json first
  std::string main_markdown;                ///< tables/main.md
};

/// Reads out/config.json and every condition.json of its tasks × Ns (a condition without
/// one is taken from out/results.json when that holds it: the committed form of a run)
/// and writes the files above (atomically).  Throws appl::Error when config.json is missing, no condition is
/// finished, the finished conditions do not form a full grid of tasks × Ns (naming the
/// missing ones), or the models of a task were tested on different states.
Exp1Report WriteExp1Report(const std::filesystem::path& out, const Exp1ReportOptions& options = {});

/// The SVG plot on its own (used by WriteExp1Report): `per_task` maps task -> system ->
/// per N {estimate, lo, hi} in [0, 1]; `macro` the same for the macro mean.
std::string OodPlotSvg(const std::vector<std::string>& tasks, const std::vector<int>& ns,
                       const nlohmann::json& per_task, const nlohmann::json& macro);

}  // namespace appl::eval
