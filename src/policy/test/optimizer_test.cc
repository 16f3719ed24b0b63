// FlatAdamW against LibTorch's own AdamW, gradient clipping and an EMA written out op by op.
#include "appl/policy/optimizer.h"

#include <gtest/gtest.h>

namespace appl::policy {
namespace {

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

TEST(OptimizerTest, FusedStepMatchesLibTorchAdamWClippingAndEma) {
  torch::manual_seed(11);
  // Sizes that are not multiples of a vector or of the parallel grain.
  std::vector<torch::Tensor> ours = {torch::randn({37, 5}), torch::randn({70001}), torch::randn({3})};
  std::vector<torch::Tensor> ref;
  for (auto& p : ours) {
    p.set_requires_grad(true);
    ref.push_back(p.detach().clone().set_requires_grad(true));
  }
  const double lr = 3e-3, wd = 0.05, clip = 0.5, decay = 0.9;
  FlatAdamW opt(ours, {0.9, 0.95, 1e-8, wd});
  torch::optim::AdamW torch_opt(ref, torch::optim::AdamWOptions(lr).betas({0.9, 0.95}).eps(1e-8).weight_decay(wd));
  torch::Tensor ema = opt.params().clone();
  std::vector<torch::Tensor> ref_ema;
  for (auto& p : ref) ref_ema.push_back(p.detach().clone());

  for (int step = 0; step < 6; ++step) {
    std::vector<torch::Tensor> grads;
    for (auto& p : ref) grads.push_back(torch::randn(p.sizes()) * (step + 1));
    opt.ZeroGrad();
    torch_opt.zero_grad();
    // Gradients through autograd on both sides (ours accumulate into the flat buffer).
    torch::Tensor loss_ours = torch::zeros({}), loss_ref = torch::zeros({});
    for (size_t i = 0; i < ours.size(); ++i) {
      loss_ours = loss_ours + (ours[i] * grads[i]).sum();
      loss_ref = loss_ref + (ref[i] * grads[i]).sum();
    }
    loss_ours.backward();
    loss_ref.backward();
    const double norm = opt.ClipGradNorm(clip);
    const double ref_norm = torch::nn::utils::clip_grad_norm_(ref, clip);
    EXPECT_NEAR(norm, ref_norm, 1e-4 * ref_norm);
    EXPECT_GT(norm, clip);  // the clipping is exercised
    opt.Step(lr, &ema, decay);
    torch_opt.step();
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < ref.size(); ++i) {
      ref_ema[i].mul_(decay).add_(ref[i], 1.0 - decay);
      EXPECT_LT(MaxAbsDiff(ours[i], ref[i]), 2e-6) << "step " << step << ", tensor " << i;
    }
  }
  int64_t off = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    const int64_t n = ref[i].numel();
    EXPECT_LT(MaxAbsDiff(ema.narrow(0, off, n).view(ref[i].sizes()), ref_ema[i]), 2e-6);
    off += n;
  }
  // Step zeroed the gradients, and a later backward is not lost to a skipped ZeroGrad.
  EXPECT_EQ(opt.grads().abs().max().item<float>(), 0.0f);
  (ours[0] * 2).sum().backward();
  EXPECT_EQ(opt.grads().narrow(0, 0, ours[0].numel()).min().item<float>(), 2.0f);
  opt.ZeroGrad();
  EXPECT_EQ(opt.grads().abs().max().item<float>(), 0.0f);
}

TEST(OptimizerTest, ResultDoesNotDependOnTheThreadCount) {
  auto run = [](int threads) {
    torch::set_num_threads(threads);
    torch::manual_seed(12);
    std::vector<torch::Tensor> params = {torch::randn({300000})};
    FlatAdamW opt(params, {0.9, 0.999, 1e-8, 0.01});
    torch::Tensor ema = opt.params().clone();
    for (int step = 0; step < 3; ++step) {
      opt.grads().copy_(torch::randn({300000}));
      opt.ClipGradNorm(1.0);
      opt.Step(1e-3, &ema, 0.99);
    }
    return std::make_pair(opt.params().clone(), ema.clone());
  };
  const int before = torch::get_num_threads();
  const auto one = run(1);
  const auto two = run(2);
  torch::set_num_threads(before);
  EXPECT_TRUE(torch::equal(one.first, two.first));
  EXPECT_TRUE(torch::equal(one.second, two.second));
}

}  // namespace
}  // namespace appl::policy
