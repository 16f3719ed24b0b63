// Helpers shared by the subcommands.
#pragma once

#include <string>
#include <vector>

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

/// Pads `s` to `width` characters (left-aligned).
std::string Pad(std::string s, size_t width);

}  // namespace appl::cli
