// A trained diffusion policy loaded from its package, ready to sample action chunks for a
// batch of observation histories.  Torch types stay behind this interface.
#pragma once

#include <filesystem>
#include <string>
#include <memory>
#include <vector>

#include "appl/policy/package.h"

namespace appl {
class Rng;
}

namespace appl::policy {

class Policy {
 public:
  /// Loads DIR (manifest, normalizers, final EMA weights).  Throws appl::Error when DIR is
  /// not a complete package, a file is corrupt, or the weights do not fit the manifest.
  static Policy Load(const std::filesystem::path& dir);
  ~Policy();
  Policy(Policy&&) noexcept;
  Policy& operator=(Policy&&) noexcept;

  const Manifest& manifest() const;
  int obs_dim() const { return manifest().obs_dim; }
  int action_dim() const { return manifest().action_dim; }
  int n_obs_steps() const { return manifest().recipe.n_obs_steps; }
  int n_action_steps() const { return manifest().recipe.n_action_steps; }

  /// Samples one action chunk per batch row.  `histories` holds rngs.size() rows of
  /// n_obs_steps·obs_dim raw observations (oldest first); returns batch × n_action_steps ×
  /// action_dim native actions (the executed slice, starting at index n_obs_steps − 1 of
  /// the predicted horizon).  Row b's initial and DDPM noise come from rngs[b], so a row's
  /// chunk does not depend on which other rows share the call (up to float rounding).
  std::vector<double> PredictChunk(const std::vector<double>& histories,
                                   const std::vector<Rng*>& rngs) const;

 private:
  Policy();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace appl::policy
