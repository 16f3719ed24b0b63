// Running a controller over many layouts, and success summaries by cell and group.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "appl/tasks/episode.h"
#include "appl/tasks/single_skill.h"

namespace appl {
class ProgressBar;
}

namespace appl::tasks {

/// The outcome of one episode (no per-step rows).
struct LayoutOutcome {
  Layout layout;
  bool success = false;
  int success_step = -1;
  int steps = 0;
  int warnings = 0;
  std::vector<double> final_metrics;
};

/// Makes a fresh controller for one episode (controllers keep per-episode state).
using ControllerFactory = std::function<std::unique_ptr<Controller>()>;

/// Runs one episode per layout on `threads` worker threads (each with its own Env).
/// Outcomes are in layout order and do not depend on the thread count.
std::vector<LayoutOutcome> RunLayouts(const SingleSkillTask& task, const std::vector<Layout>& layouts,
                                      const ControllerFactory& make_controller, int threads,
                                      ProgressBar* progress = nullptr);

/// Success counts of one cell.
struct CellSummary {
  Cell cell;
  int n = 0;
  int successes = 0;
  double rate() const { return n ? static_cast<double>(successes) / n : 0.0; }
};

/// Success of one group (iid, c or e): the unweighted mean of its cells' rates, as in the
/// paper ("a split's success weights its cells equally").
struct GroupSummary {
  Group group;
  std::vector<CellSummary> cells;  ///< cells with at least one layout
  double rate() const;
  int n() const;
  int successes() const;
};

/// Groups the outcomes by cell and group (groups without layouts are omitted).
std::vector<GroupSummary> Summarize(const std::vector<LayoutOutcome>& outcomes);

}  // namespace appl::tasks
