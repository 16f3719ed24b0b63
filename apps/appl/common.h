// Helpers shared by the subcommands.
#pragma once

#include <string>
#include <vector>

#include "appl/tasks/evaluate.h"
#include "appl/tasks/layout.h"
#include "appl/tasks/task.h"
#include "cli.h"

namespace appl::cli {

/// Default of every --threads flag: "auto" (the number of hardware threads).
std::string DefaultThreads();
/// --threads: "auto" or an integer in [1, 256].
int ThreadsFlag(const Args& args);

/// The layouts of --split, filtered by --cell (comma-separated) and truncated by --limit;
/// or the single custom layout given by --layout '{"cell": "LH", "factors": [a, b]}'.
std::vector<tasks::Layout> SelectLayouts(const tasks::Task& task, const Args& args);

/// Prints the success report of a set of episodes: one line per group (iid, c, e) with
/// its rate and per-cell rates, the mean first-success step and warnings, then every
/// failed layout with its final metrics.
void PrintOutcomes(const tasks::Task& task, const std::vector<tasks::LayoutOutcome>& outcomes);

/// Pads `s` to `width` characters (left-aligned).
std::string Pad(std::string s, size_t width);

}  // namespace appl::cli
