#include "appl/policy/unet.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {

TEST(UnetTest, CheckFigureParameterCount) {
  // action dim 4, global condition 90 (2 x 45), step embedding 128, [64, 128, 256],
  // kernel 5, 8 groups, FiLM scale on.
  ConditionalUnet1D net(4, 90, NetworkConfig{});
  EXPECT_EQ(net->ParameterCount(), 4739652);
  // ~19.1 M multiply-adds per sample per forward at horizon 16
  EXPECT_NEAR(net->MacsPerSample(16) / 1e6, 19.1, 0.2);
}

TEST(UnetTest, ForwardShapesAndFastPathAgree) {
  torch::manual_seed(0);
  NetworkConfig cfg;
  cfg.down_dims = {16, 32, 64};
  cfg.step_embed_dim = 32;
  ConditionalUnet1D net(3, 10, cfg);
  net->eval();
  auto x = torch::randn({5, 16, 3});
  auto g = torch::randn({5, 10});
  torch::NoGradGuard no_grad;
  auto y = net->forward(x, torch::full({5}, 37, torch::kInt64), g);
  EXPECT_EQ(y.sizes(), x.sizes());
  auto fast = net->Denoise(x, 37, net->PrepareCondition(g));
  EXPECT_LT((fast - y).abs().max().item<float>(), 1e-5);
  // the output depends on the timestep and on the condition
  auto y2 = net->forward(x, torch::full({5}, 5, torch::kInt64), g);
  EXPECT_GT((y2 - y).abs().max().item<float>(), 1e-3);
  auto y3 = net->forward(x, torch::full({5}, 37, torch::kInt64), g + 1);
  EXPECT_GT((y3 - y).abs().max().item<float>(), 1e-3);
}

TEST(UnetTest, ShapeErrorsAreClear) {
  NetworkConfig cfg;
  cfg.down_dims = {16, 32};
  cfg.step_embed_dim = 16;
  ConditionalUnet1D net(4, 6, cfg);
  APPL_EXPECT_THROWS_MESSAGE(net->forward(torch::zeros({2, 16, 3}), torch::zeros({2}), torch::zeros({2, 6})),
                             Error, "expected (B, T, 4)");
  APPL_EXPECT_THROWS_MESSAGE(net->forward(torch::zeros({2, 16, 4}), torch::zeros({2}), torch::zeros({2, 5})),
                             Error, "global condition has shape [2, 5]; expected (2, 6)");
}

}  // namespace
}  // namespace appl::policy

namespace appl::policy {
namespace {

TEST(UnetTest, FastMishMatchesTorchValuesAndGradients) {
  auto x = torch::linspace(-30, 30, 2001).requires_grad_(true);
  auto y = Mish(x);
  auto ref_x = x.detach().clone().requires_grad_(true);
  auto ref = torch::mish(ref_x);
  EXPECT_LT((y - ref).abs().max().item<float>(), 2e-6);
  y.sum().backward();
  ref.sum().backward();
  EXPECT_LT((x.grad() - ref_x.grad()).abs().max().item<float>(), 2e-5);
  torch::NoGradGuard no_grad;
  EXPECT_LT((Mish(x) - torch::mish(x)).abs().max().item<float>(), 2e-6);
}

}  // namespace
}  // namespace appl::policy

namespace appl::policy {
namespace {

TEST(UnetTest, UpsampleEqualsTransposedConvolution) {
  torch::manual_seed(1);
  torch::nn::ConvTranspose1d up(torch::nn::ConvTranspose1dOptions(6, 6, 4).stride(2).padding(1));
  auto x = torch::randn({3, 6, 5}, torch::requires_grad());
  auto ref = up(x);
  auto ours = Upsample2x(x, up->weight, up->bias);
  ASSERT_EQ(ours.sizes(), ref.sizes());
  EXPECT_LT((ours - ref).abs().max().item<float>(), 1e-5);
  // gradients reach the weights and the input the same way
  auto gw = torch::autograd::grad({ours.pow(2).sum()}, {up->weight, x});
  auto rw = torch::autograd::grad({ref.pow(2).sum()}, {up->weight, x});
  EXPECT_LT((gw[0] - rw[0]).abs().max().item<float>(), 1e-4);
  EXPECT_LT((gw[1] - rw[1]).abs().max().item<float>(), 1e-4);
}

}  // namespace
}  // namespace appl::policy
