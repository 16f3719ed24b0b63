// AdamW over one flat parameter buffer.  The module's parameters are rebound to views of
// a single contiguous tensor (and their gradients to views of another), so the update,
// the EMA, gradient clipping and zeroing are a handful of large vectorized operations
// instead of several small ones per parameter tensor (148 in the check-figure network,
// where per-operation overhead dominated).  The arithmetic per element is AdamW's:
//   g ← c·g (c: the clipping coefficient);  p ← p·(1 − lr·wd);
//   m ← β1·m + (1 − β1)·g;  v ← β2·v + (1 − β2)·g²;
//   p ← p − lr/(1 − β1ᵗ) · m / (sqrt(v)/sqrt(1 − β2ᵗ) + ε);
// optionally followed by the EMA e ← d·e + (1 − d)·p.  Step() does all of it, and zeroes the
// gradient, in one pass over the buffers (it is bound by memory traffic: ten 4-byte reads
// and writes per parameter instead of some thirty in separate LibTorch operations).  Each
// element is computed on its own, so the result does not depend on the thread count.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

namespace appl::policy {

class FlatAdamW {
 public:
  struct Options {
    double beta1 = 0.9;
    double beta2 = 0.999;
    double eps = 1e-8;
    double weight_decay = 0.0;
  };

  /// Rebinds every parameter (and its gradient) to a view of one flat buffer; the values
  /// are kept.  The parameters must be float32, contiguous and distinct.
  FlatAdamW(const std::vector<torch::Tensor>& params, const Options& options);

  /// All parameters / gradients as one 1-D tensor (views alias the module's tensors).
  torch::Tensor& params() { return params_; }
  torch::Tensor& grads() { return grads_; }

  /// Zeroes the gradients, unless nothing has written them since Step() zeroed them.
  void ZeroGrad();
  /// Clips the gradients' global L2 norm to at most `max_norm` (the scaling is applied by
  /// the next Step(), in its pass); returns the norm before clipping.
  double ClipGradNorm(double max_norm);
  /// One AdamW update with learning rate `lr`; with `ema`, also the EMA of the parameters
  /// (`ema` is a flat tensor like params()) with decay `ema_decay`.  Zeroes the gradients.
  void Step(double lr, torch::Tensor* ema = nullptr, double ema_decay = 0.0);
  /// Marks every parameter as modified (bumps its version counter).  Writes through the
  /// flat buffer do not reach the parameters' own counters, which caches keyed on them
  /// (packed convolution weights, FiLM step parts) rely on; Step() calls this itself, and
  /// so must anyone else writing params().
  void MarkParamsChanged();
  int64_t steps() const { return steps_; }

  void Save(torch::serialize::OutputArchive& archive) const;
  /// Throws appl::Error when the stored state does not fit (another network).
  void Load(torch::serialize::InputArchive& archive, const std::string& what);

 private:
  Options options_;
  std::vector<torch::Tensor> views_;
  torch::Tensor params_, grads_, exp_avg_, exp_avg_sq_;
  int64_t steps_ = 0;
  double grad_scale_ = 1.0;          ///< set by ClipGradNorm, applied and reset by Step
  int64_t zeroed_version_ = -1;      ///< grads_'s version right after Step zeroed it
};

}  // namespace appl::policy
