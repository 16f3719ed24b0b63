// The real development-set Evaluator of Exp. 1: trains a model from a request's frozen
// prior program on D_N (the first N demonstrations of a file) with a fixed recipe and
// rolls it out on the task's "dev" layouts.  There is no way to ask it for another split:
// the split is not an option.
//
// Every trained package and every evaluation result is cached under
//
//   cache_dir/<key>/request.json   what the key was computed from (for people)
//   cache_dir/<key>/package/       the policy package (policy::Train's out_dir)
//   cache_dir/<key>/result.json    the DevResult and the machine that measured it
//                                  (MachineInfo), written last (atomically)
//
// where key = SHA-256 of (task, program hash, SHA-256 of the program's canonical JSON,
// data hash of D_N, N, the recipe's JSON, rollout seed, dev layouts per cell).  A request
// with the same inputs returns the stored result without training or rollouts; a
// directory with a package but no result is only evaluated; an interrupted training
// resumes from the package's latest checkpoint (policy::Train).  Processes sharing a cache
// directory serialize on cache_dir/<key>.lock (FileLock), so an entry is built once.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "appl/agent/evaluator.h"
#include "appl/agent/machine.h"
#include "appl/policy/recipe.h"

namespace appl::agent {

struct TrainingEvaluatorOptions {
  std::filesystem::path demos;      ///< demonstration file; D_N is its first N episodes
  std::filesystem::path cache_dir;  ///< created when missing
  policy::Recipe recipe = policy::Recipe::Preset("exp1");
  int threads = 0;                  ///< LibTorch intra-op threads; 0 = all hardware threads
  uint64_t rollout_seed = 0;        ///< policy::RolloutOptions::seed
  /// For tests only: evaluate only the first k dev layouts of every cell (0 = all 50).
  /// Every cell keeps at least one episode, so the result still names every dev cell.
  int dev_layouts_per_cell = 0;
  int latency_calls = 5;            ///< timed PredictChunk calls (batch 1); the median is reported
  bool progress = false;            ///< progress bars on stderr

  /// Throws OptionError (options.h, owner "training evaluator") for a missing demos file,
  /// an empty cache_dir, threads < 0, dev_layouts_per_cell < 0, latency_calls < 1, and
  /// appl::Error for an invalid recipe.
  void Validate() const;
};

class TrainingEvaluator : public Evaluator {
 public:
  /// Throws what options.Validate() throws.
  explicit TrainingEvaluator(TrainingEvaluatorOptions options);

  /// Throws appl::Error for an unknown task, a request whose task differs from the demo
  /// file's, n < 1 or more than the file holds, an empty program hash, a program that
  /// does not compile (prior::ProgramError) or a failed training.
  DevResult EvaluateDev(const ModelRequest& model) override;

  /// The cache directory of a request (loads D_N to hash it).
  std::filesystem::path CacheEntry(const ModelRequest& model) const;

  /// Trainings and evaluations this object ran (cache hits count as neither).
  int trainings() const { return trainings_; }
  int evaluations() const { return evaluations_; }

  const TrainingEvaluatorOptions& options() const { return options_; }

 private:
  TrainingEvaluatorOptions options_;
  int trainings_ = 0;
  int evaluations_ = 0;
};

/// The cache key: lower-case hex SHA-256 over the inputs listed at the top of this file.
std::string TrainingCacheKey(const std::string& task, const std::string& program_sha256,
                             const nlohmann::json& program, const std::string& data_sha256, int n,
                             const policy::Recipe& recipe, uint64_t rollout_seed,
                             int dev_layouts_per_cell);

nlohmann::json DevResultToJson(const DevResult& r);
DevResult DevResultFromJson(const nlohmann::json& j);

/// A cache entry's result.json.
struct StoredDevResult {
  std::string key;
  std::string model;
  DevResult result;
  std::optional<MachineInfo> machine;  ///< absent in entries written before it was recorded
};
/// Reads `entry`/result.json; throws appl::Error when it is missing or malformed.
StoredDevResult ReadStoredDevResult(const std::filesystem::path& entry);

}  // namespace appl::agent
