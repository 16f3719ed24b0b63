// Helpers shared by the subcommands.
#pragma once

#include <string>
#include <vector>

#include "appl/tasks/layout.h"
#include "appl/tasks/task.h"
#include "cli.h"

namespace appl::cli {

/// Default worker-thread count: the number of hardware threads.
std::string DefaultThreads();
/// --threads, checked to be in [1, 256].
int ThreadsFlag(const Args& args);

/// The layouts of --split, filtered by --cell (comma-separated) and truncated by --limit.
std::vector<tasks::Layout> SelectLayouts(const tasks::Task& task, const Args& args);

/// Pads `s` to `width` characters (left-aligned).
std::string Pad(std::string s, size_t width);

}  // namespace appl::cli
