// Training examples through a prior program.  A window of the training set (see
// WindowSampler) becomes: the program's input vector phi and gate multipliers at the
// window's current row (the row the chunk is predicted from), the action coordinates z of
// its H actions (each encoded for its own row), and the auxiliary targets with their
// validity.  Augmentations move observation values before anything is evaluated.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "appl/policy/dataset.h"
#include "appl/policy/normalizer.h"
#include "appl/policy/recipe.h"
#include "appl/prior/program.h"

namespace appl {
class Rng;
}

namespace appl::policy {

/// Adds the translation `delta` of augmentation `aug` to a shift of obs_dim + action_dim
/// values: to its moved observation fields and to the action fields that move with them.
void AddTranslation(const prior::Program& program, const prior::AugmentSpec& aug, const double delta[3],
                    double* shift);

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
  /// targets (aux_dim) and their mask (aux_heads; 1 valid, 0 not).  `shift` is nullptr
  /// or obs_dim + action_dim values: the first obs_dim are added to every observation row,
  /// the rest to every demonstrated action row (non-zero only on world-point action
  /// fields, which translate with the scene).
  void Fill(size_t w, const double* shift, float* phi, float* gate, float* z, float* aux, float* aux_mask) const;

  /// Draws one shift for the program's augmentations from `rng` (uniform within each
  /// range, the same offset for every moved field and the action fields that move with
  /// them; obs_dim + action_dim values, as Fill takes).  Returns false, leaving `shift`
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

/// The normalizers of a prior policy, fit on its training data only: phi over every row
/// (recipe.normalizer, floored at recipe.input_min_range), z over every window
/// (recipe.action_normalizer), each auxiliary head's valid targets (gaussian; bce heads pass
/// through and must lie in [0, 1]).
struct PriorNormalizers {
  Normalizer input, action;
  std::vector<Normalizer> aux;

  static PriorNormalizers Fit(const PriorSampler& sampler, const prior::Program& program,
                              const Recipe& recipe);
  /// normalizer.json: {"input", "action", "aux": {head name: normalizer}}.
  nlohmann::json ToJson(const prior::Program& program) const;
};

/// One normalized, gated training batch.
struct PriorBatch {
  torch::Tensor phi;         ///< (B, input_dim)
  torch::Tensor trajectory;  ///< (B, H, action_dim)
  torch::Tensor aux;         ///< (B, aux_dim), undefined without heads
  torch::Tensor aux_mask;    ///< (B, heads), undefined without heads
};

/// Assembles batches from sampler windows into reused buffers.
class PriorBatcher {
 public:
  PriorBatcher(const PriorSampler& sampler, const PriorNormalizers& norms, const prior::Program& program, int batch);
  /// Row b of the next batch: window w, observations moved by `shift` (or nullptr).
  void Set(int b, size_t w, const double* shift);
  /// Normalizes and gates the rows set so far; the tensors view the buffers (valid until
  /// the next Set).
  PriorBatch Finish();

 private:
  const PriorSampler& s_;
  const PriorNormalizers& n_;
  const prior::Program& p_;
  int batch_;
  std::vector<float> phi_, gate_, z_, aux_, mask_;
};

}  // namespace appl::policy
