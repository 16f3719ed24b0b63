// Paired, stratified bootstrap over evaluation states (Exp. 1's statistics).
//
// Every task has a fixed list of test states, each in one cell; every system and every N
// is evaluated on the same states.  One resample draws, for every task and every cell,
// as many states as the cell holds, uniformly with replacement from that cell (strata =
// cells, so every resample keeps the cell sizes).  The draw depends only on the task,
// the cell and the resample number, never on the series, so all series of a task see
// the same resampled states: differences between systems are paired.
//
// A statistic is any function of the per-task group rates (IID, C, E, each the mean of
// its cells' rates with equal cell weights).  It is computed once on the original data
// (the estimate) and once per resample; the interval is the percentile interval of the
// resampled values (linear interpolation between order statistics).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace appl::eval {

/// One task's states and the outcome of every series on them.
struct BootstrapTask {
  std::string task;
  std::vector<std::string> cells;                           ///< the cell of each state ("LL" .. "EHH")
  std::map<std::string, std::vector<uint8_t>> series;       ///< series id -> success (0/1) per state
};

/// IID, C and E success of one series on one task (mean over the group's cells).
struct GroupRates {
  double iid = 0, c = 0, e = 0;
  double ood() const { return 0.5 * (c + e); }
};

/// Read access to the group rates of one (re)sample.
class RatesView {
 public:
  /// Throws appl::Error for an unknown task or series.
  const GroupRates& At(const std::string& task, const std::string& series) const;

 private:
  friend class Bootstrap;
  const class Bootstrap* owner_ = nullptr;
  const GroupRates* rates_ = nullptr;  ///< [task][series], row-major
};

struct Interval {
  double estimate = 0, lo = 0, hi = 0;
};

struct BootstrapOptions {
  int resamples = 20000;
  uint64_t seed = 0;
  double level = 0.95;
};

class Bootstrap {
 public:
  /// Draws every resample at once.  Throws appl::Error when a task has no states, a cell
  /// name is unknown, a series' outcome list does not match the state count, tasks list
  /// different series, a group has no state, resamples < 1 or level not in (0, 1).
  Bootstrap(std::vector<BootstrapTask> tasks, BootstrapOptions options = {});

  using Statistic = std::function<double(const RatesView&)>;
  /// The estimate on the original states and the percentile interval over resamples.
  Interval Summarize(const Statistic& statistic) const;
  /// The statistic on the original states only.
  double Estimate(const Statistic& statistic) const;
  /// The group rates of one task and series on the original states.
  const GroupRates& Original(const std::string& task, const std::string& series) const;

  const std::vector<std::string>& tasks() const { return task_names_; }
  const std::vector<std::string>& series() const { return series_names_; }
  const BootstrapOptions& options() const { return options_; }

 private:
  friend class RatesView;
  RatesView View(int sample) const;  ///< -1 = the original data
  size_t TaskIndex(const std::string& task) const;
  size_t SeriesIndex(const std::string& series) const;

  BootstrapOptions options_;
  std::vector<std::string> task_names_, series_names_;
  std::vector<GroupRates> original_;   ///< [task][series]
  std::vector<GroupRates> resampled_;  ///< [sample][task][series]
};

/// The q-quantile (0 <= q <= 1) of `values` with linear interpolation between order
/// statistics (R's type 7).  Sorts a copy.  Throws appl::Error for an empty list.
double Quantile(std::vector<double> values, double q);

}  // namespace appl::eval
