// Convolutions for small inference batches.  At batch 1 a U-Net pass is bound by reading
// the weights (19 MB for the check-figure network): LibTorch's generic CPU path packs the
// weights anew on every call and reaches ~9 GB/s.  Here a weight is repacked once (when it
// changes) into contiguous panels of 32 output channels and streamed once per call by a
// kernel compiled for AVX-512, AVX2+FMA and baseline x86-64 (chosen at run time), split
// over threads by panel.  Results agree with torch::conv1d to float rounding (sums in another order).
#pragma once

#include <torch/torch.h>

#include <cstdint>

namespace appl::policy {

/// A tensor's version counter (bumped by every in-place write), which the weight caches
/// here and in the U-Net key on; 0 for an undefined tensor and for an inference tensor,
/// which has none (such a tensor is cached only as long as it lives).
int64_t TensorVersion(const torch::Tensor& t);

/// A conv weight repacked for SmallBatchConv1d; refreshed when the weight changes.
struct PackedConv {
  torch::Tensor wt;    ///< (ceil(Cout/32), Cin·K, 32): panels of 32 output channels, zero-padded
  torch::Tensor bias;  ///< (32·ceil(Cout/32)), zero-padded (zeros when the conv has none)
  const void* source = nullptr;
  int64_t version = -1;
  int cin = 0, cout = 0, kernel = 0;
};

/// Repacks `w` (Cout, Cin, K) and `b` into `packed` if they changed since the last call
/// (same address and version).  A cache packed from inference tensors must not outlive
/// them (they have no version counter).
void PackConv(const torch::Tensor& w, const torch::Tensor& b, PackedConv& packed);

/// conv1d(x, w, b, stride, padding) for x (B, Cin, L) with B·L_out ≤ 64.
torch::Tensor SmallBatchConv1d(const torch::Tensor& x, const PackedConv& packed, int stride, int padding);

/// Whether SmallBatchConv1d is the faster kernel for input `x` (B, Cin, L) and `weight`:
/// gradients off, B·L ≤ 16 and a weight of at least 16 KB (where reading it dominates).
bool UseSmallBatchConv(const torch::Tensor& x, const torch::Tensor& weight);

/// SmallBatchConv1d where UseSmallBatchConv holds (and the conv has groups 1, dilation 1
/// and a numeric padding), otherwise the module itself.
torch::Tensor Conv1dAuto(torch::nn::Conv1d& conv, PackedConv& cache, const torch::Tensor& x);

/// Mish(GroupNorm(x)) in one pass (x (B, C, L), CPU), with a vectorized exponential;
/// optionally followed by FiLM (`film` (B, 2C) = [scale | bias], or (B, C) bias only when
/// !film_scale) and a residual add (`residual` (B, C, L)).  Replaces up to ten LibTorch
/// operations and their temporaries.  Differentiable: when gradients are on and an input
/// requires them, it is one autograd node whose backward is as fused (gradients to x, γ, β
/// and the FiLM vector; deterministic for a given thread count).  Agrees with the module
/// path to ~1e-6 (forward) and ~1e-5 (gradients).
torch::Tensor GroupNormMish(const torch::Tensor& x, const torch::Tensor& gamma, const torch::Tensor& beta,
                            int groups, double eps = 1e-5, const torch::Tensor& film = {},
                            bool film_scale = true, const torch::Tensor& residual = {});

/// GroupNormMish on oneDNN's channel-blocked layout (blocked_conv.h): x (B, C/16, L, 16)
/// contiguous, element [b][c/16][l][c%16] holding channel c at position l (so every step
/// runs over rows of 16 channels, one AVX-512 vector).  `film` as for GroupNormMish ((B, 2C)
/// or (B, C)); `residual` in x's layout.  Differentiable the same way: one autograd node
/// with a fused backward.
torch::Tensor GroupNormMishBlocked(const torch::Tensor& x, const torch::Tensor& gamma, const torch::Tensor& beta,
                                   int groups, double eps = 1e-5, const torch::Tensor& film = {},
                                   bool film_scale = true, const torch::Tensor& residual = {});

}  // namespace appl::policy
