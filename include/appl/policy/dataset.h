// Training data of a diffusion policy: episodes of observations and native actions, and
// the windows drawn from them (an observation history of To steps and H future actions,
// with the episode's edge values repeated before the start and after the end).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/core/schema.h"
#include "appl/prior/program.h"

namespace appl::policy {

/// One demonstration: `length` rows of observations (dim D) and actions (dim A).  A skill's
/// segment begins with `context` rows from before the skill's start (its predecessor's last
/// observations, what a policy called at that step sees as its history): they fill the
/// observation history of the segment's first windows, and no window executes an action
/// before them.
struct Episode {
  int length = 0;
  int context = 0;
  std::vector<float> obs;      ///< length × D
  std::vector<float> actions;  ///< length × A
  /// What the segment's roles were bound to, e.g. {"grasped": "red"} (a skill segment
  /// records the object it grasped); a program's object arguments with train_from bind
  /// from it (prior::Program::TrainingArgs).  Empty for whole demonstrations.  Not part of
  /// the data hash: a training run's description records the bindings it made instead.
  nlohmann::json roles = nlohmann::json::object();
};

/// What a policy is trained on, with the provenance recorded in its manifest.
struct TrainingSet {
  std::string task;
  ObservationSchema schema;
  ObservationSchema action_schema;  ///< what the action columns are (prior programs name them)
  int obs_dim = 0;
  int action_dim = 0;
  std::vector<Episode> episodes;
  std::string source;             ///< e.g. the demonstration file path
  std::vector<int> demo_indices;  ///< which episodes of the source were used
  std::string data_sha256;        ///< hash of the observation and action bytes used

  int64_t total_steps() const;
};

/// The episodes in double precision, as prior programs evaluate them, each bound with
/// the arguments `program` takes for it in training (TrainingArgs of its roles; the
/// defaults for a program without train_from).
std::vector<prior::Trajectory> ToTrajectories(const TrainingSet& set, const prior::Program& program);

/// Reads the first `n_demos` episodes of a demonstration file (the nested set D_n).
/// Throws appl::Error when the file holds fewer.
TrainingSet LoadTrainingSet(const std::filesystem::path& demos, int n_demos);

/// Computes data_sha256 from the episodes (called by LoadTrainingSet; tests building a
/// TrainingSet by hand call it too).
void HashTrainingSet(TrainingSet& set);

/// The windows of a training set.  Window w covers steps [s, s + H) of one episode with
/// s in [context - (To-1), L - H + (Ta-1)] (the first executed action, row s + To - 1, is
/// never a context row); indices outside [0, L) repeat the edge step.
/// Longer episodes therefore contribute more windows.
class WindowSampler {
 public:
  WindowSampler(const TrainingSet& set, int n_obs_steps, int horizon, int n_action_steps);

  struct Window {
    int episode;
    int start;  ///< row of the first observation of the history (may be negative)
  };

  size_t size() const { return windows_.size(); }
  const Window& window(size_t w) const { return windows_[w]; }
  /// Writes window `w`: To×D observations (oldest first) and H×A actions.
  void Fill(size_t w, float* obs, float* actions) const;

 private:
  const TrainingSet& set_;
  int n_obs_, horizon_;
  std::vector<Window> windows_;
};

}  // namespace appl::policy
