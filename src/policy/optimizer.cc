#include "appl/policy/optimizer.h"

#include <ATen/Parallel.h>
#include <ATen/record_function.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "appl/core/error.h"
#include "appl/policy/small_conv.h"

namespace appl::policy {
namespace {

struct AdamWConstants {
  float decay_factor;  // 1 − lr·wd
  float beta1, one_minus_beta1, beta2, one_minus_beta2;
  float sqrt_bc2, eps, step_size;  // step_size = lr / (1 − β1ᵗ)
  float grad_scale;
  float ema_decay, one_minus_ema_decay;
};

// The AdamW step (and the EMA when `ema` is non-null) over [0, n); see optimizer.h.  The
// constants are copied to locals: read through the reference, they could alias the
// arrays, which keeps the loop from vectorizing.
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void AdamWSpan(float* __restrict p, float* __restrict g, float* __restrict m, float* __restrict v,
               float* __restrict ema, int64_t n, const AdamWConstants& k) {
  const float decay_factor = k.decay_factor, beta1 = k.beta1, one_minus_beta1 = k.one_minus_beta1;
  const float beta2 = k.beta2, one_minus_beta2 = k.one_minus_beta2, sqrt_bc2 = k.sqrt_bc2;
  const float eps = k.eps, step_size = k.step_size, grad_scale = k.grad_scale;
  const float ema_decay = k.ema_decay, one_minus_ema_decay = k.one_minus_ema_decay;
  auto update = [&](int64_t i) {
    const float gi = g[i] * grad_scale;
    const float mi = m[i] * beta1 + one_minus_beta1 * gi;
    const float vi = v[i] * beta2 + one_minus_beta2 * gi * gi;
    m[i] = mi;
    v[i] = vi;
    g[i] = 0.0f;
    return p[i] * decay_factor - step_size * (mi / (std::sqrt(vi) / sqrt_bc2 + eps));
  };
  if (ema) {
    for (int64_t i = 0; i < n; ++i) {
      const float pi = update(i);
      p[i] = pi;
      ema[i] = ema[i] * ema_decay + one_minus_ema_decay * pi;
    }
  } else {
    for (int64_t i = 0; i < n; ++i) p[i] = update(i);
  }
}

// Σ g[i]² over [0, n) in double, by 16 partial sums (so the loop vectorizes).
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
double SumOfSquares(const float* g, int64_t n) {
  constexpr int kLanes = 16;
  double acc[kLanes] = {};
  const int64_t whole = n - n % kLanes;
  for (int64_t i = 0; i < whole; i += kLanes)
    for (int j = 0; j < kLanes; ++j) acc[j] += static_cast<double>(g[i + j]) * g[i + j];
  double total = 0;
  for (int j = 0; j < kLanes; ++j) total += acc[j];
  for (int64_t i = whole; i < n; ++i) total += static_cast<double>(g[i]) * g[i];
  return total;
}

constexpr int64_t kGrain = 1 << 15;

}  // namespace


FlatAdamW::FlatAdamW(const std::vector<torch::Tensor>& params, const Options& options)
    : options_(options) {
  int64_t total = 0;
  for (const auto& p : params) {
    APPL_DEMAND(p.scalar_type() == torch::kFloat32 && p.is_contiguous(),
                "FlatAdamW needs contiguous float32 parameters");
    total += p.numel();
  }
  params_ = torch::empty({total}, torch::kFloat32);
  grads_ = torch::zeros({total}, torch::kFloat32);
  exp_avg_ = torch::zeros({total}, torch::kFloat32);
  exp_avg_sq_ = torch::zeros({total}, torch::kFloat32);
  torch::NoGradGuard no_grad;
  int64_t off = 0;
  for (auto p : params) {
    const int64_t n = p.numel();
    auto view = params_.narrow(0, off, n).view(p.sizes());
    view.copy_(p);
    p.set_data(view);
    // Autograd accumulates in place into an existing gradient, i.e. into grads_.
    p.mutable_grad() = grads_.narrow(0, off, n).view(p.sizes());
    views_.push_back(p);
    off += n;
  }
}

void FlatAdamW::MarkParamsChanged() {
  for (auto& p : views_) p.unsafeGetTensorImpl()->bump_version();
}

void FlatAdamW::ZeroGrad() {
  if (TensorVersion(grads_) != zeroed_version_) grads_.zero_();
}

double FlatAdamW::ClipGradNorm(double max_norm) {
  // The global norm from fixed blocks' partial sums added in order: the same value
  // whatever the thread count.
  const int64_t n = grads_.numel(), blocks = (n + kGrain - 1) / kGrain;
  std::vector<double> partial(static_cast<size_t>(blocks));
  const float* g = grads_.data_ptr<float>();
  at::parallel_for(0, blocks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t blk = begin; blk < end; ++blk)
      partial[blk] = SumOfSquares(g + blk * kGrain, std::min(kGrain, n - blk * kGrain));
  });
  double sum = 0;
  for (double p : partial) sum += p;
  const double norm = std::sqrt(sum);
  const double coef = max_norm / (norm + 1e-6);
  grad_scale_ = coef < 1.0 ? coef : 1.0;
  return norm;
}

void FlatAdamW::Step(double lr, torch::Tensor* ema, double ema_decay) {
  RECORD_FUNCTION("appl::adamw_step", std::vector<c10::IValue>());
  torch::NoGradGuard no_grad;
  ++steps_;
  const double b1 = options_.beta1, b2 = options_.beta2;
  const double bc1 = 1.0 - std::pow(b1, static_cast<double>(steps_));
  const double bc2 = 1.0 - std::pow(b2, static_cast<double>(steps_));
  const AdamWConstants k{static_cast<float>(1.0 - lr * options_.weight_decay),
                         static_cast<float>(b1),
                         static_cast<float>(1.0 - b1),
                         static_cast<float>(b2),
                         static_cast<float>(1.0 - b2),
                         static_cast<float>(std::sqrt(bc2)),
                         static_cast<float>(options_.eps),
                         static_cast<float>(lr / bc1),
                         static_cast<float>(grad_scale_),
                         static_cast<float>(ema_decay),
                         static_cast<float>(1.0 - ema_decay)};
  if (ema) {
    APPL_DEMAND(ema->sizes() == params_.sizes() && ema->is_contiguous() && ema->scalar_type() == torch::kFloat32,
                "FlatAdamW::Step: the EMA must be a contiguous float32 tensor of ", params_.numel(), " values");
  }
  float* p = params_.data_ptr<float>();
  float* g = grads_.data_ptr<float>();
  float* m = exp_avg_.data_ptr<float>();
  float* v = exp_avg_sq_.data_ptr<float>();
  float* e = ema ? ema->data_ptr<float>() : nullptr;
  at::parallel_for(0, params_.numel(), kGrain, [&](int64_t begin, int64_t end) {
    AdamWSpan(p + begin, g + begin, m + begin, v + begin, e ? e + begin : nullptr, end - begin, k);
  });
  grad_scale_ = 1.0;
  // Raw writes bypass the version counters: bump the gradient's (so a later ZeroGrad knows
  // it is zero exactly while nothing else writes it) and the parameters'.
  grads_.unsafeGetTensorImpl()->bump_version();
  zeroed_version_ = TensorVersion(grads_);
  if (ema) ema->unsafeGetTensorImpl()->bump_version();
  MarkParamsChanged();
}

void FlatAdamW::Save(torch::serialize::OutputArchive& archive) const {
  archive.write("exp_avg", exp_avg_);
  archive.write("exp_avg_sq", exp_avg_sq_);
  archive.write("steps", torch::tensor(steps_));
}

void FlatAdamW::Load(torch::serialize::InputArchive& archive, const std::string& what) {
  torch::Tensor m, v, s;
  if (!archive.try_read("exp_avg", m) || !archive.try_read("exp_avg_sq", v) || !archive.try_read("steps", s))
    throw Error(what + ": optimizer state is missing");
  APPL_CHECK(m.sizes() == exp_avg_.sizes() && v.sizes() == exp_avg_sq_.sizes(), what,
             ": optimizer state has ", m.numel(), " values; this network has ", exp_avg_.numel(),
             " parameters");
  torch::NoGradGuard no_grad;
  exp_avg_.copy_(m);
  exp_avg_sq_.copy_(v);
  steps_ = s.item<int64_t>();
  MarkParamsChanged();
}

}  // namespace appl::policy
