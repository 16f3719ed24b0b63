#include "appl/policy/scheduler.h"

#include <cmath>

#include "appl/core/error.h"
#include "appl/core/rng.h"

namespace appl::policy {

NoiseSchedule::NoiseSchedule(int train_steps, const std::string& schedule) {
  APPL_CHECK(train_steps > 1, "noise schedule: train_steps = ", train_steps, ": must be > 1");
  std::vector<double> betas(train_steps);
  if (schedule == "squaredcos_cap_v2") {
    auto alpha_bar = [](double s) {
      const double c = std::cos((s + 0.008) / 1.008 * M_PI / 2);
      return c * c;
    };
    for (int i = 0; i < train_steps; ++i) {
      const double t1 = static_cast<double>(i) / train_steps;
      const double t2 = static_cast<double>(i + 1) / train_steps;
      betas[i] = std::min(1.0 - alpha_bar(t2) / alpha_bar(t1), 0.999);
    }
  } else if (schedule == "linear") {
    for (int i = 0; i < train_steps; ++i) betas[i] = 1e-4 + (0.02 - 1e-4) * i / (train_steps - 1);
  } else {
    throw Error("noise schedule '" + schedule + "' is unknown (known: squaredcos_cap_v2, linear)");
  }
  betas_.resize(train_steps);
  alphas_cumprod_.resize(train_steps);
  float prod = 1.0f;
  for (int i = 0; i < train_steps; ++i) {
    betas_[i] = static_cast<float>(betas[i]);
    prod *= 1.0f - betas_[i];  // cumulative product in float32
    alphas_cumprod_[i] = prod;
  }
  auto ac = torch::tensor(alphas_cumprod_, torch::kFloat32);
  sqrt_ac_ = torch::sqrt(ac);
  sqrt_one_minus_ac_ = torch::sqrt(1.0f - ac);
}

torch::Tensor NoiseSchedule::AddNoise(const torch::Tensor& x0, const torch::Tensor& noise,
                                      const torch::Tensor& t) const {
  std::vector<int64_t> shape(x0.dim(), 1);
  shape[0] = x0.size(0);
  auto a = sqrt_ac_.index_select(0, t).view(shape);
  auto b = sqrt_one_minus_ac_.index_select(0, t).view(shape);
  return a * x0 + b * noise;
}

Sampler::Sampler(const NoiseSchedule& schedule, SamplerKind kind, int steps, bool clip_sample)
    : schedule_(schedule), kind_(kind), clip_(clip_sample) {
  const int n = schedule.train_steps();
  APPL_CHECK(steps >= 1 && steps <= n, "sampler: ", steps, " steps must lie in [1, ", n, "]");
  APPL_CHECK(kind == SamplerKind::kDdim || steps == n, "sampler: ddpm runs all ", n, " training steps, got ",
             steps);
  step_ratio_ = n / steps;
  for (int i = steps - 1; i >= 0; --i) timesteps_.push_back(static_cast<int64_t>(i) * step_ratio_);
}

torch::Tensor Sampler::Step(const torch::Tensor& eps, int64_t t, const torch::Tensor& x,
                            const std::vector<Rng*>& rngs) const {
  const auto& ac = schedule_.alphas_cumprod();
  const int64_t prev = t - step_ratio_;
  const float a_t = ac[t];
  const float a_prev = prev >= 0 ? ac[prev] : 1.0f;  // the last step goes to alpha = 1
  const float b_t = 1.0f - a_t;
  auto x0 = (x - std::sqrt(b_t) * eps) / std::sqrt(a_t);
  if (clip_) x0 = x0.clamp(-1.0, 1.0);
  if (kind_ == SamplerKind::kDdim) {
    // eta = 0: no noise; the direction term reuses the predicted epsilon.
    return std::sqrt(a_prev) * x0 + std::sqrt(1.0f - a_prev) * eps;
  }
  const float b_prev = 1.0f - a_prev;
  const float alpha_t = a_t / a_prev;
  const float beta_t = 1.0f - alpha_t;
  const float c0 = std::sqrt(a_prev) * beta_t / b_t;
  const float ct = std::sqrt(alpha_t) * b_prev / b_t;
  auto out = c0 * x0 + ct * x;
  if (t > 0) {
    const float variance = std::max(b_prev / b_t * beta_t, 1e-20f);  // fixed_small
    out = out + std::sqrt(variance) * NormalTensor(x.sizes().vec(), rngs);
  }
  return out;
}

torch::Tensor NormalTensor(const std::vector<int64_t>& shape, Rng& rng) {
  auto out = torch::empty(shape, torch::kFloat32);
  float* p = out.data_ptr<float>();
  const int64_t n = out.numel();
  for (int64_t i = 0; i < n; ++i) p[i] = static_cast<float>(rng.Normal());
  return out;
}

torch::Tensor NormalTensor(const std::vector<int64_t>& shape, const std::vector<Rng*>& rngs) {
  APPL_DEMAND(!shape.empty() && shape[0] == static_cast<int64_t>(rngs.size()),
              "one generator per batch row: ", rngs.size(), " for ", shape.empty() ? 0 : shape[0], " rows");
  auto out = torch::empty(shape, torch::kFloat32);
  float* p = out.data_ptr<float>();
  const int64_t per_row = shape[0] > 0 ? out.numel() / shape[0] : 0;
  for (size_t b = 0; b < rngs.size(); ++b)
    for (int64_t i = 0; i < per_row; ++i) p[b * per_row + i] = static_cast<float>(rngs[b]->Normal());
  return out;
}

}  // namespace appl::policy
