// Training examples through a prior program.  A window of the training set (see
// WindowSampler) becomes: the program's input vector phi and gate multipliers at the
// window's current row (the row the chunk is predicted from), the action coordinates z of
// its H actions (each encoded for its own row), and the auxiliary targets with their
// validity.  Augmentations move observation values before anything is evaluated.
#pragma once

#include <vector>

#include "appl/policy/dataset.h"
#include "appl/prior/program.h"

namespace appl {
class Rng;
}

namespace appl::policy {

class PriorSampler {
 public:
  /// `program` and `trajectories` (ToTrajectories(set)) must outlive the sampler.
  PriorSampler(const TrainingSet& set, const std::vector<prior::Trajectory>& trajectories,
               const prior::Program& program, int n_obs_steps, int horizon, int n_action_steps);

  size_t size() const { return windows_.size(); }
  int input_dim() const { return program_.input_dim(); }
  int action_dim() const { return program_.action_dim(); }
  int aux_dim() const { return aux_dim_; }
  int aux_heads() const { return static_cast<int>(program_.aux().size()); }
  int horizon() const { return horizon_; }

  /// Raw values of window w: phi and gate (input_dim each), z (horizon × action_dim), aux
  /// targets (aux_dim) and their mask (aux_heads; 1 valid, 0 not).  `shift` (obs_dim
  /// values) is added to every observation row, or nullptr.
  void Fill(size_t w, const double* shift, float* phi, float* gate, float* z, float* aux, float* aux_mask) const;

  /// Draws one shift for the program's augmentations from `rng` (uniform within each
  /// range, the same offset for every moved field).  Returns false, leaving `shift`
  /// untouched, when the program has no augmentation.
  bool DrawShift(Rng& rng, std::vector<double>& shift) const;

  /// Normalizer data: phi at every row of every trajectory; z of every window; each aux
  /// head's targets where valid (head-major: all of head 0, then head 1, ...).
  std::vector<float> InputRows() const;
  std::vector<float> ActionRows() const;
  std::vector<std::vector<float>> AuxRows() const;

 private:
  const prior::Program& program_;
  const std::vector<prior::Trajectory>& traj_;
  int obs_dim_, n_obs_, horizon_, aux_dim_ = 0;
  std::vector<WindowSampler::Window> windows_;
};

}  // namespace appl::policy
