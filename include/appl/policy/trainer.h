// Training a diffusion policy through a prior program into a policy package directory
// (package.h lists the package's files).  While it runs:
//
//   DIR/run.json               what is being trained (recipe, data hash, prior hash,
//                              dimensions); written first, checked on resume
//   DIR/checkpoints/latest.pt  every recipe.checkpoint_every updates: network, EMA,
//                              optimizer, both RNG states, update count (atomic)
//   DIR/train_log.csv          update, loss, lr, updates/s
//
// and at the end the package files, manifest.json last.
// A killed run restarts from its latest checkpoint and ends with bitwise the same weights
// as an uninterrupted run (same seeds, data, thread count).
#pragma once

#include <filesystem>
#include <string>

#include "appl/policy/dataset.h"
#include "appl/policy/recipe.h"
#include "appl/prior/program.h"

namespace appl {
class ProgressBar;
}

namespace appl::policy {

/// The engine's arithmetic version: bumped whenever training or sampling computes anything
/// differently, rounding included (2: the fused GroupNorm/FiLM/Mish, AdamW and FiLM
/// kernels; 3: GroupNorm's passes per sample, sampling on oneDNN's blocked layout; 4: the
/// input normalizer's spread floored at recipe.input_min_range, the action coordinates
/// normalized `symmetric` by default).  Caches keyed on it (agent::TrainingCacheKey, hence
/// Exp. 1's test results) never mix models of two engines, so a cached result is what this
/// build would compute.
inline constexpr int kEngineVersion = 4;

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

/// Trains (or resumes) and writes the package.  Fits the program's "fit" gains on `data`
/// first.  Throws appl::Error for bad input (empty data, dimension mismatch, an out_dir
/// holding another run, a frozen package), prior::ProgramError when the network exceeds
/// the parameter budget (3 x B0), and appl::Error when the loss becomes NaN or infinite
/// (the last good checkpoint is kept).
TrainSummary Train(const TrainingSet& data, const prior::Program& program, const Recipe& recipe,
                   const TrainOptions& options);
/// The same with the plain state-history program (B0).
TrainSummary Train(const TrainingSet& data, const Recipe& recipe, const TrainOptions& options);

/// B0 for a training set: the last n_obs_steps observations, native actions.
prior::Program StateHistoryPrior(const TrainingSet& data, int n_obs_steps);
/// Throws prior::ProgramError (rule budget-exceeded) when the program's network has more
/// than 3 x the parameters of B0's for the same data and recipe.
void CheckBudget(const prior::Program& program, const TrainingSet& data, const Recipe& recipe);

/// Sets LibTorch's intra-op thread count (0 = all hardware threads) and deterministic
/// algorithms; returns the count in effect.
int ConfigureTorch(int threads);

}  // namespace appl::policy
