// A trained diffusion policy loaded from its package, ready to sample action chunks for a
// batch of observation timelines and to decode them through its prior program.  Torch
// types stay behind this interface.
#pragma once

#include <filesystem>
#include <string>
#include <memory>
#include <vector>

#include "appl/policy/package.h"
#include "appl/prior/program.h"
#include "appl/prior/support.h"

namespace appl {
class Rng;
}

namespace appl::policy {

class Policy {
 public:
  /// Loads DIR (manifest, prior program, normalizers, support, final EMA weights) after
  /// verifying every file's hash.  Throws appl::Error when DIR is not a complete package,
  /// a file was modified or is corrupt, or the weights do not fit the manifest.
  static Policy Load(const std::filesystem::path& dir);
  ~Policy();
  Policy(Policy&&) noexcept;
  Policy& operator=(Policy&&) noexcept;

  const Manifest& manifest() const;
  const prior::Program& program() const;
  const prior::Support& support() const;
  int obs_dim() const { return manifest().obs_dim; }
  int action_dim() const { return manifest().action_dim; }
  int n_obs_steps() const { return manifest().recipe.n_obs_steps; }
  int n_action_steps() const { return manifest().recipe.n_action_steps; }

  /// Samples one action chunk per batch row.  `timelines[b]` holds row b's observations
  /// since its call started, led by the rows the episode remembered before it
  /// (PolicyController; the last row is the current one, the chunk is predicted
  /// from it).  Returns batch × n_action_steps × action_dim action coordinates z (the
  /// executed slice, starting at index n_obs_steps − 1 of the predicted horizon); Decode
  /// turns each into a native action.  Row b's initial and DDPM noise come from rngs[b],
  /// so a row's chunk does not depend on which other rows share the call (up to float
  /// rounding).
  std::vector<double> PredictChunk(const std::vector<prior::Timeline>& timelines,
                                   const std::vector<Rng*>& rngs) const;
  /// Native action from the coordinates z of the action executed at row `step_t` of a
  /// chunk predicted at row `chunk_t` of the same timeline.
  void Decode(const prior::Timeline& tl, int chunk_t, int step_t, const double* z, double* action) const;

 private:
  Policy();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace appl::policy
