// Convolutions for the U-Net on the CPU (sampling and training), through oneDNN directly.
// LibTorch hands oneDNN plain (B, C, L) tensors, so every call converts the input and the
// output to oneDNN's channel-blocked layout and back, and the weights to the primitive's
// layout: about a fifth of a batch-100 chunk.  Here activations stay blocked from layer to
// layer, as (B, C/16, L, 16) tensors (element [b][c/16][l][c%16] is channel c at position
// l), and each layer's weights are converted once, when they change.
#pragma once

#include <torch/torch.h>

#include <memory>

namespace appl::policy {

/// (B, C, L) -> (B, C/16, L, 16); C must be a multiple of 16.
torch::Tensor ToBlocked(const torch::Tensor& x);
/// (B, C/16, L, 16) -> (B, C, L).
torch::Tensor FromBlocked(const torch::Tensor& x);

/// oneDNN convolution primitives (one per layer, input shape and inference or training)
/// and each layer's weights in the layouts its primitives read.  Not thread-safe: one per
/// network.
class BlockedConvs {
 public:
  BlockedConvs();
  ~BlockedConvs();
  BlockedConvs(const BlockedConvs&) = delete;
  BlockedConvs& operator=(const BlockedConvs&) = delete;

  /// Whether oneDNN has optimized (not reference) kernels on this machine for the shapes the
  /// U-Net needs (blocked to blocked, plain to blocked and blocked to plain), for inference
  /// and for training's forward and backward passes.  Probed once.
  static bool Supported();

  /// conv1d(x, w, b, stride, padding) (symmetric zero padding) for layer `layer`, a small
  /// integer that names the same convolution on every call.  x is blocked (4-D) or, when
  /// its channel count is not a multiple of 16, plain (B, Cin, L); the result is blocked
  /// when Cout is a multiple of 16, else plain.  The weights are converted again when `w`
  /// is another tensor or its version changed.  Differentiable when gradients are on and
  /// an input requires them: one autograd node whose backward runs oneDNN's backward-data
  /// (for a blocked x) and backward-weights kernels; deterministic for a thread count.
  torch::Tensor Run(int layer, const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                    int stride, int padding);

  struct Impl;  // primitives and converted weights (blocked_conv.cc)

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace appl::policy
