// The conditional 1-D temporal U-Net of Diffusion Policy (Chi et al. 2023), reimplemented
// in LibTorch from the architecture description in the design notes.  Input and output
// are (B, T, C) action trajectories; the condition is a diffusion-step embedding
// concatenated with a global condition vector (the encoded observation history) and
// enters every residual block through FiLM (per-channel scale and bias).
//
// Sampling fast path: FiLM's linear layer acts on Mish(cat(step_embedding, global)), and
// Mish is element-wise, so W·Mish(cat(s, g)) = W_s·Mish(s) + W_g·Mish(g).  A chunk computes
// the global part once (PrepareCondition) and each denoising step adds only the step part,
// which is the same for the whole batch (Denoise).
#pragma once

#include <torch/torch.h>

#include <map>
#include <vector>

#include "appl/policy/blocked_conv.h"
#include "appl/policy/recipe.h"
#include "appl/policy/small_conv.h"

namespace appl::policy {

/// Mish(x) = x·tanh(softplus(x)), computed as x·n/(n + 2) with n = e^x(e^x + 2) — the same
/// function through vectorized exp/mul/div kernels, several times faster on CPU than
/// LibTorch's own mish — with an analytic gradient.  Agrees with torch::mish to ~1e-6.
torch::Tensor Mish(const torch::Tensor& x);

/// ConvTranspose1d(C, C, kernel 4, stride 2, padding 1) with weight `w` (C, C, 4) and bias
/// `b`, computed as one ordinary kernel-3 convolution with 2·C outputs that are then
/// interleaved (same result; a much faster path on CPU).  (B, C, L) -> (B, C, 2L).
torch::Tensor Upsample2x(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b);
/// The kernel-3 weight (2C, C, 3) and bias (2C) Upsample2x convolves with.
std::pair<torch::Tensor, torch::Tensor> UpsampleAsConv(const torch::Tensor& w, const torch::Tensor& b);
/// Upsample2x with weights from UpsampleAsConv, packed for small batches.
torch::Tensor Upsample2xWith(const torch::Tensor& x, const torch::Tensor& conv_w,
                             const torch::Tensor& conv_b, PackedConv& packed);

/// Sinusoidal embedding of diffusion timesteps: cat(sin(t·f), cos(t·f)),
/// f_i = exp(-i·ln(10000)/(half-1)).  (B,) -> (B, dim).
torch::Tensor SinusoidalEmbedding(const torch::Tensor& t, int dim);

/// Conv1d(padding k/2) -> GroupNorm -> Mish.
class Conv1dBlockImpl : public torch::nn::Module {
 public:
  Conv1dBlockImpl(int in, int out, int kernel, int groups);
  torch::Tensor forward(const torch::Tensor& x);
  /// On the CPU: forward() followed by FiLM and/or a residual add, fused (GroupNormMish),
  /// for training and inference alike.
  torch::Tensor ForwardFused(const torch::Tensor& x, const torch::Tensor& film, bool film_scale,
                             const torch::Tensor& residual);

 private:
  friend class ConditionalUnet1DImpl;  // its blocked pass (blocked_unet.cc) reads the layers
  torch::nn::Conv1d conv_{nullptr};
  torch::nn::GroupNorm norm_{nullptr};
  PackedConv packed_;
};
TORCH_MODULE(Conv1dBlock);

/// Two Conv1dBlocks with FiLM between them and a residual (1x1 conv when widths differ).
class ResidualBlockImpl : public torch::nn::Module {
 public:
  ResidualBlockImpl(int in, int out, int cond_dim, int kernel, int groups, bool predict_scale);
  /// `film` is the FiLM vector (B, film_dim()) = Linear(Mish(cond)).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& film);
  /// The FiLM layer's weight (film_dim, cond_dim) and bias, for computing every block's
  /// FiLM vector in one matrix product.
  const torch::Tensor& film_weight() const { return cond_encoder_->weight; }
  const torch::Tensor& film_bias() const { return cond_encoder_->bias; }
  /// The two parts of the FiLM vector: the step part from Mish(step embedding) (first `step_dim`
  /// input columns) without bias, and the global part from Mish(global) with bias.
  torch::Tensor FilmStepPart(const torch::Tensor& mish_step, int step_dim);
  torch::Tensor FilmGlobalPart(const torch::Tensor& mish_global, int step_dim);
  int film_dim() const { return film_dim_; }

 private:
  friend class ConditionalUnet1DImpl;  // its blocked pass (blocked_unet.cc) reads the layers
  Conv1dBlock block0_{nullptr}, block1_{nullptr};
  torch::nn::Linear cond_encoder_{nullptr};
  torch::nn::Conv1d residual_{nullptr};
  PackedConv residual_packed_;
  int out_;
  int film_dim_;
  bool predict_scale_;
};
TORCH_MODULE(ResidualBlock);

/// Global parts of every block's FiLM vector for one chunk (see PrepareCondition).
struct PreparedCondition {
  std::vector<torch::Tensor> global_film;  ///< per residual block, (B, film_dim)
  std::vector<torch::Tensor> up_weight, up_bias;  ///< Upsample2x's equivalent convs
  mutable std::vector<PackedConv> up_packed;       ///< the same, packed for small batches
};

class ConditionalUnet1DImpl : public torch::nn::Module {
 public:
  /// input_dim: channels of the trajectory; global_cond_dim: width of the global condition.
  ConditionalUnet1DImpl(int input_dim, int global_cond_dim, const NetworkConfig& config);

  /// Training / reference path.  sample (B, T, input_dim), timesteps (B,) (any numeric
  /// dtype), global_cond (B, global_cond_dim) -> (B, T, input_dim).  On the CPU it runs on
  /// oneDNN's blocked layout where UsesBlockedLayout says so, gradients included.
  torch::Tensor forward(const torch::Tensor& sample, const torch::Tensor& timesteps,
                        const torch::Tensor& global_cond);

  /// Sampling path: prepare once per chunk, then denoise at scalar timestep `t` for the
  /// whole batch.  Equal to forward() up to float rounding.  On the CPU it runs with
  /// activations in oneDNN's blocked layout (BlockedConvs) where UsesBlockedLayout says so;
  /// that is faster at every batch size (by 1.2x at batch 1 to 2x at batch 8).
  PreparedCondition PrepareCondition(const torch::Tensor& global_cond);
  torch::Tensor Denoise(const torch::Tensor& sample, int64_t t, const PreparedCondition& cond);
  /// Whether forward() and Denoise take the blocked pass for this sample (B, T, C): on the
  /// CPU, every level's width a multiple of 16, oneDNN's fast kernels present
  /// (BlockedConvs::Supported) and set_blocked_layout on (the default; off: LibTorch's
  /// convolutions and, for sampling, the small-batch kernels, e.g. to compare the two).
  bool UsesBlockedLayout(const torch::Tensor& sample) const;
  void set_blocked_layout(bool on) { blocked_layout_ = on; }

  int input_dim() const { return input_dim_; }
  int global_cond_dim() const { return global_cond_dim_; }
  /// Total number of parameters.
  int64_t ParameterCount() const;
  /// Multiply-accumulate operations of one forward pass for one sample of horizon T
  /// (convolutions, FiLM and step-encoder linears; norms and activations excluded).
  int64_t MacsPerSample(int horizon) const;

 private:
  torch::Tensor Run(torch::Tensor x, const std::vector<torch::Tensor>& films,
                    const PreparedCondition* prepared);
  // Run's topology on the blocked layout (blocked_unet.cc), for sampling and training: x is
  // the plain (B, C, T) sample, the result too.
  torch::Tensor RunBlocked(const torch::Tensor& x, const std::vector<torch::Tensor>& films);
  // Step parts of every block's FiLM vector at timestep t, (1, film_dim) each, cached per
  // t while the weights are unchanged (they depend on t and the weights only).
  const std::vector<torch::Tensor>& StepFilms(int64_t t);
  int64_t WeightsVersion() const;
  std::vector<ResidualBlock> AllBlocks() const;

  int input_dim_, global_cond_dim_;
  NetworkConfig config_;
  torch::nn::Linear step_fc1_{nullptr}, step_fc2_{nullptr};
  std::vector<ResidualBlock> down_a_, down_b_, mid_, up_a_, up_b_;
  std::vector<torch::nn::Conv1d> downsample_;           // one per level but the last
  std::vector<PackedConv> downsample_packed_;
  std::vector<torch::nn::ConvTranspose1d> upsample_;    // one per up level
  Conv1dBlock final_block_{nullptr};
  torch::nn::Conv1d final_conv_{nullptr};
  PackedConv final_packed_;
  std::map<int64_t, std::vector<torch::Tensor>> step_films_;
  int64_t step_films_version_ = -1;
  bool blocked_layout_ = true;
  std::shared_ptr<BlockedConvs> blocked_convs_;
  struct UpsampleConv {  // Upsample2x's kernel-3 conv for sampling, recomputed when the weights change
    int64_t version = -1;
    torch::Tensor weight, bias;
  };
  std::vector<UpsampleConv> blocked_up_;
};
TORCH_MODULE(ConditionalUnet1D);

}  // namespace appl::policy
