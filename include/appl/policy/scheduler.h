// Noise schedules and samplers: DDPM (training noise; ancestral sampling with the
// fixed-small variance) and DDIM (deterministic, eta = 0, any number of steps, the final
// step to alpha = 1).  Both predict epsilon and clip the predicted x0 to [-1, 1].
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "appl/policy/recipe.h"

namespace appl {
class Rng;
}

namespace appl::policy {

/// The training schedule: betas and cumulative alphas (float32, as diffusion libraries
/// keep them).
class NoiseSchedule {
 public:
  /// `schedule`: "squaredcos_cap_v2" (β_t = min(1 − ᾱ(t+1)/ᾱ(t), 0.999) with
  /// ᾱ(s) = cos²((s/T + 0.008)/1.008 · π/2)) or "linear" (β from 1e-4 to 0.02).
  NoiseSchedule(int train_steps, const std::string& schedule);

  int train_steps() const { return static_cast<int>(betas_.size()); }
  const std::vector<float>& betas() const { return betas_; }
  const std::vector<float>& alphas_cumprod() const { return alphas_cumprod_; }

  /// x_t = sqrt(ᾱ_t)·x0 + sqrt(1 − ᾱ_t)·noise, per batch row; t (B,) int64.
  torch::Tensor AddNoise(const torch::Tensor& x0, const torch::Tensor& noise,
                         const torch::Tensor& t) const;

 private:
  std::vector<float> betas_, alphas_cumprod_;
  torch::Tensor sqrt_ac_, sqrt_one_minus_ac_;
};

/// One reverse step of a sampler.
class Sampler {
 public:
  /// For ddpm, steps must equal the training steps.
  Sampler(const NoiseSchedule& schedule, SamplerKind kind, int steps, bool clip_sample);

  /// The timesteps visited, in order (e.g. DDIM 16 of 100: 90, 84, ..., 6, 0).
  const std::vector<int64_t>& timesteps() const { return timesteps_; }
  /// x_{prev} from x_t and the predicted noise.  DDPM adds fresh noise for t > 0: batch
  /// row b draws from rngs[b] (so a row's noise does not depend on the other rows).
  torch::Tensor Step(const torch::Tensor& eps, int64_t t, const torch::Tensor& x,
                     const std::vector<Rng*>& rngs) const;

 private:
  const NoiseSchedule& schedule_;
  SamplerKind kind_;
  bool clip_;
  int step_ratio_;
  std::vector<int64_t> timesteps_;
};

/// A float32 tensor of the given shape filled with standard normals from `rng`
/// (row-major).
torch::Tensor NormalTensor(const std::vector<int64_t>& shape, Rng& rng);
/// The same with one generator per batch row (shape[0] == rngs.size()).
torch::Tensor NormalTensor(const std::vector<int64_t>& shape, const std::vector<Rng*>& rngs);

}  // namespace appl::policy
