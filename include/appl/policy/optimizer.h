// AdamW over one flat parameter buffer.  The module's parameters are rebound to views of
// a single contiguous tensor (and their gradients to views of another), so the update,
// the EMA, gradient clipping and zeroing are a handful of large vectorized operations
// instead of several small ones per parameter tensor (148 in the check-figure network,
// where per-operation overhead dominated).  The arithmetic per element is AdamW's:
//   p ← p·(1 − lr·wd);  m ← β1·m + (1 − β1)·g;  v ← β2·v + (1 − β2)·g²;
//   p ← p − lr/(1 − β1ᵗ) · m / (sqrt(v)/sqrt(1 − β2ᵗ) + ε).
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

  void ZeroGrad() { grads_.zero_(); }
  /// Scales the gradients so their global L2 norm is at most `max_norm`; returns the norm
  /// before clipping.
  double ClipGradNorm(double max_norm);
  /// One AdamW update with learning rate `lr`.
  void Step(double lr);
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
};

}  // namespace appl::policy
