// Training a diffusion policy into a policy package directory:
//
//   DIR/run.json               what is being trained (recipe, data hash, dimensions);
//                              written first, checked on resume
//   DIR/checkpoints/latest.pt  every recipe.checkpoint_every updates: network, EMA,
//                              optimizer, both RNG states, update count (atomic)
//   DIR/train_log.csv          update, loss, lr, updates/s
//   DIR/normalizer.json        observation and action normalizers
//   DIR/weights.pt             the final EMA weights (the exported model)
//   DIR/manifest.json          written last: the package is complete when it exists
//
// A killed run restarts from its latest checkpoint and ends with bitwise the same weights
// as an uninterrupted run (same seeds, data, thread count).
#pragma once

#include <filesystem>
#include <string>

#include "appl/policy/dataset.h"
#include "appl/policy/recipe.h"

namespace appl {
class ProgressBar;
}

namespace appl::policy {

struct TrainOptions {
  std::filesystem::path out_dir;
  int threads = 0;           ///< intra-op threads; 0 = one per hardware thread
  bool force = false;        ///< retrain over a complete package in out_dir
  bool progress = true;      ///< progress bar on stderr
  /// Stop as if killed after this many updates in this call (nothing is saved beyond the
  /// periodic checkpoints); -1 = run to the end.  For tests of resumption.
  int stop_after = -1;
  std::string created_by;    ///< recorded in the manifest
};

struct TrainSummary {
  int updates = 0;          ///< updates completed in total
  int resumed_from = 0;     ///< update the run resumed from (0 = fresh)
  double final_loss = 0;    ///< mean loss over the last log interval
  double seconds = 0;       ///< wall time of this call
  bool complete = false;    ///< the package was finalized (manifest written)
};

/// Trains (or resumes) and writes the package.  Throws appl::Error for bad input (empty
/// data, dimension mismatch, an out_dir holding another run) and when the loss becomes
/// NaN or infinite (the last good checkpoint is kept).
TrainSummary Train(const TrainingSet& data, const Recipe& recipe, const TrainOptions& options);

/// Sets LibTorch's intra-op thread count (0 = all hardware threads) and deterministic
/// algorithms; returns the count in effect.
int ConfigureTorch(int threads);

}  // namespace appl::policy
