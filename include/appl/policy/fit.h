// How closely a trained policy reproduces the actions it was trained on when it is fed the
// demonstrated observations (teacher forcing): the open-loop fit.  A policy that fails in
// closed loop but fits its data well suffers from compounding error or a controller
// mismatch; one that does not fit its data is under-trained or mis-normalized.  Either way
// the cause is found without a rollout.
#pragma once

#include <string>
#include <vector>

#include "appl/policy/dataset.h"
#include "appl/policy/policy.h"

namespace appl {
class ProgressBar;
}

namespace appl::policy {

struct FitOptions {
  int every = 8;      ///< predict a chunk at every `every`-th supervised row
  uint64_t seed = 0;  ///< seeds each chunk's noise (with the episode and row)
};

/// Errors of one action field (native units) over the executed slices of the sampled chunks.
struct FieldFit {
  std::string name;
  std::string unit;
  double mean = 0;  ///< mean over samples of the field's Euclidean error
  double p95 = 0;
  double max = 0;
  int64_t samples = 0;
};

struct FitReport {
  std::vector<FieldFit> fields;
  /// Per episode: the mean error of the first field (usually a position) per third of its
  /// supervised rows — where along a trajectory the fit breaks down.
  std::vector<std::vector<double>> first_field_by_third;
  /// Per episode: (row, error of the first field of the chunk's first executed action) for
  /// every sampled row.
  std::vector<std::vector<std::pair<int, double>>> first_field_by_row;
  int chunks = 0;

  nlohmann::json ToJson() const;
  std::string Table() const;
};

/// Predicts a chunk at every `every`-th supervised row of every episode from the episode's
/// observations up to that row (its context rows included, as in training) and compares the
/// decoded executed actions with the demonstrated ones.  Throws appl::Error when the set's
/// schemas differ from the policy's.
FitReport OpenLoopFit(const Policy& policy, const TrainingSet& set, const FitOptions& options = {},
                      ProgressBar* progress = nullptr);

}  // namespace appl::policy
