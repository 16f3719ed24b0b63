#include "appl/policy/scheduler.h"

#include <gtest/gtest.h>

#include <cmath>

#include "appl/core/rng.h"
#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {

// ᾱ_t from the closed form, in double, independently of the implementation:
// ᾱ_t = Π_{i<=t} (1 − min(1 − f(i+1)/f(i), 0.999)), f(s) = cos²((s/T + 0.008)/1.008 · π/2).
double AlphaBar(int t, int T) {
  auto f = [&](double s) {
    const double c = std::cos((s / T + 0.008) / 1.008 * M_PI / 2);
    return c * c;
  };
  double prod = 1;
  for (int i = 0; i <= t; ++i) prod *= 1 - std::min(1 - f(i + 1) / f(i), 0.999);
  return prod;
}

TEST(SchedulerTest, CosineScheduleMatchesClosedForm) {
  const NoiseSchedule s(100, "squaredcos_cap_v2");
  for (int t : {0, 1, 10, 50, 98, 99}) {
    EXPECT_NEAR(s.alphas_cumprod()[t], AlphaBar(t, 100), 2e-6 + 1e-5 * AlphaBar(t, 100)) << t;
  }
  // the 0.999 cap bites at the very end
  EXPECT_FLOAT_EQ(s.betas()[99], 0.999f);
  APPL_EXPECT_THROWS_MESSAGE(NoiseSchedule(100, "cosine"), Error, "noise schedule 'cosine' is unknown");
}

TEST(SchedulerTest, AddNoiseIsTheForwardProcess) {
  const NoiseSchedule s(100, "squaredcos_cap_v2");
  auto x0 = torch::full({2, 3, 1}, 0.5f);
  auto eps = torch::full({2, 3, 1}, -1.0f);
  auto t = torch::tensor({3, 70}, torch::kInt64);
  auto xt = s.AddNoise(x0, eps, t);
  for (int b = 0; b < 2; ++b) {
    const double a = AlphaBar(b == 0 ? 3 : 70, 100);
    EXPECT_NEAR(xt[b][1][0].item<float>(), std::sqrt(a) * 0.5 - std::sqrt(1 - a), 1e-5);
  }
}

TEST(SchedulerTest, DdimVisitsEvenlySpacedStepsAndStepsInClosedForm) {
  const NoiseSchedule s(100, "squaredcos_cap_v2");
  const Sampler ddim(s, SamplerKind::kDdim, 16, true);
  ASSERT_EQ(ddim.timesteps().size(), 16u);
  EXPECT_EQ(ddim.timesteps().front(), 90);
  EXPECT_EQ(ddim.timesteps()[1], 84);
  EXPECT_EQ(ddim.timesteps().back(), 0);
  Rng rng(1);
  auto x = torch::tensor({0.3f, -0.2f}).view({1, 2, 1});
  auto eps = torch::tensor({0.1f, 0.4f}).view({1, 2, 1});
  auto prev = ddim.Step(eps, 42, x, {&rng});
  const double a = AlphaBar(42, 100), ap = AlphaBar(36, 100);
  for (int i = 0; i < 2; ++i) {
    const double xi = x[0][i][0].item<float>(), ei = eps[0][i][0].item<float>();
    const double x0 = std::clamp((xi - std::sqrt(1 - a) * ei) / std::sqrt(a), -1.0, 1.0);
    EXPECT_NEAR(prev[0][i][0].item<float>(), std::sqrt(ap) * x0 + std::sqrt(1 - ap) * ei, 1e-5);
  }
  // the last step goes to alpha = 1: the result is the (clipped) x0 estimate
  auto last = ddim.Step(eps, 0, x, {&rng});
  const double a0 = AlphaBar(0, 100);
  EXPECT_NEAR(last[0][0][0].item<float>(), (0.3 - std::sqrt(1 - a0) * 0.1) / std::sqrt(a0), 1e-5);
}

TEST(SchedulerTest, DdpmStepUsesFixedSmallVariance) {
  const NoiseSchedule s(100, "squaredcos_cap_v2");
  const Sampler ddpm(s, SamplerKind::kDdpm, 100, true);
  EXPECT_EQ(ddpm.timesteps().front(), 99);
  auto x = torch::tensor({0.3f}).view({1, 1, 1});
  auto eps = torch::tensor({-0.5f}).view({1, 1, 1});
  Rng rng(7), copy(7);
  auto prev = ddpm.Step(eps, 30, x, {&rng});
  const double a = AlphaBar(30, 100), ap = AlphaBar(29, 100);
  const double alpha = a / ap, beta = 1 - alpha;
  const double x0 = std::clamp((0.3 + 0.5 * std::sqrt(1 - a)) / std::sqrt(a), -1.0, 1.0);
  const double mean = std::sqrt(ap) * beta / (1 - a) * x0 + std::sqrt(alpha) * (1 - ap) / (1 - a) * 0.3;
  const double var = (1 - ap) / (1 - a) * beta;
  const double z = static_cast<float>(copy.Normal());
  EXPECT_NEAR(prev.item<float>(), mean + std::sqrt(var) * z, 2e-5);
  // no noise at t = 0
  Rng r0(7);
  auto p0 = ddpm.Step(eps, 0, x, {&r0});
  const double a0 = AlphaBar(0, 100);
  const double x00 = std::clamp((0.3 + 0.5 * std::sqrt(1 - a0)) / std::sqrt(a0), -1.0, 1.0);
  EXPECT_NEAR(p0.item<float>(), x00, 1e-5);
  APPL_EXPECT_THROWS_MESSAGE(Sampler(s, SamplerKind::kDdpm, 10, true), Error, "ddpm runs all 100 training steps");
}

}  // namespace
}  // namespace appl::policy
