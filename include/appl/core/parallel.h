// A minimal parallel loop for embarrassingly parallel work (episodes, layouts).
#pragma once

#include <functional>

namespace appl {

/// Calls fn(i) for i in [0, n) on up to `threads` threads (the caller's thread included).
/// Results must be written to per-index slots, so they do not depend on the thread
/// count.  The first exception thrown by any call stops the loop and is rethrown.
void ParallelFor(int n, int threads, const std::function<void(int)>& fn);

}  // namespace appl
