#include "appl/policy/optimizer.h"

#include <cmath>

#include "appl/core/error.h"

namespace appl::policy {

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

double FlatAdamW::ClipGradNorm(double max_norm) {
  const double norm = grads_.norm().item<double>();
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) grads_.mul_(coef);
  return norm;
}

void FlatAdamW::Step(double lr) {
  torch::NoGradGuard no_grad;
  ++steps_;
  const double b1 = options_.beta1, b2 = options_.beta2;
  if (options_.weight_decay != 0) params_.mul_(1.0 - lr * options_.weight_decay);
  exp_avg_.mul_(b1).add_(grads_, 1.0 - b1);
  exp_avg_sq_.mul_(b2).addcmul_(grads_, grads_, 1.0 - b2);
  const double bc1 = 1.0 - std::pow(b1, static_cast<double>(steps_));
  const double bc2 = 1.0 - std::pow(b2, static_cast<double>(steps_));
  auto denom = (exp_avg_sq_.sqrt() / std::sqrt(bc2)).add_(options_.eps);
  params_.addcdiv_(exp_avg_, denom, -lr / bc1);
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
