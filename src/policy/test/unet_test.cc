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
  net->set_blocked_layout(false);  // the reference: LibTorch's convolutions
  auto y = net->forward(x, torch::full({5}, 37, torch::kInt64), g);
  EXPECT_EQ(y.sizes(), x.sizes());
  for (bool blocked : {true, false}) {  // oneDNN's blocked layout; LibTorch's convolutions
    net->set_blocked_layout(blocked);
    EXPECT_EQ(net->UsesBlockedLayout(x), blocked && BlockedConvs::Supported());
    auto fast = net->Denoise(x, 37, net->PrepareCondition(g));
    EXPECT_LT((fast - y).abs().max().item<float>(), 1e-5) << "blocked " << blocked;
    auto full = net->forward(x, torch::full({5}, 37, torch::kInt64), g);
    EXPECT_LT((full - y).abs().max().item<float>(), 1e-5) << "blocked " << blocked;
  }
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

namespace appl::policy {
namespace {

TEST(UnetTest, SmallBatchConvolutionMatchesTorch) {
  torch::manual_seed(2);
  for (auto [cin, cout, k, stride, pad, len, batch] :
       std::vector<std::array<int, 7>>{{4, 64, 5, 1, 2, 16, 1}, {256, 256, 5, 1, 2, 4, 1},
                                       {64, 64, 3, 2, 1, 16, 2}, {96, 70, 1, 1, 0, 8, 4}}) {
    auto w = torch::randn({cout, cin, k});
    auto b = torch::randn({cout});
    auto x = torch::randn({batch, cin, len});
    PackedConv packed;
    PackConv(w, b, packed);
    auto ours = SmallBatchConv1d(x, packed, stride, pad);
    auto ref = torch::conv1d(x, w, b, stride, pad);
    ASSERT_EQ(ours.sizes(), ref.sizes());
    // float rounding only: sums of up to Cin·K products in another order
    auto rel = [](const torch::Tensor& a, const torch::Tensor& r) {
      return ((a - r).abs().max() / r.abs().max()).item<float>();
    };
    EXPECT_LT(rel(ours, ref), 1e-5) << cin << "->" << cout;
    // a changed weight is repacked
    w.mul_(2);
    PackConv(w, b, packed);
    EXPECT_LT(rel(SmallBatchConv1d(x, packed, stride, pad), torch::conv1d(x, w, b, stride, pad)), 1e-5);
  }
}

TEST(UnetTest, FusedGroupNormMishMatchesTheModules) {
  torch::manual_seed(4);
  torch::nn::GroupNorm gn(torch::nn::GroupNormOptions(8, 64));
  torch::NoGradGuard no_grad;
  gn->weight.uniform_(0.5, 1.5);
  gn->bias.uniform_(-0.5, 0.5);
  auto x = torch::randn({2, 64, 16}) * 3 + 1;
  auto ours = GroupNormMish(x, gn->weight, gn->bias, 8, 1e-5);
  auto ref = torch::mish(gn(x));
  EXPECT_LT((ours - ref).abs().max().item<float>(), 1e-5);
  // the exponential's whole range, from far below zero to past Mish's clamp at 20:
  // normalized values ~N(0, 1) times gamma 35 plus beta -30 span about [-135, 75]
  auto wide = torch::randn({1, 64, 16});
  auto gamma = torch::full({64}, 35.0f), beta = torch::full({64}, -30.0f);
  auto ref_wide = torch::mish(torch::group_norm(wide, 8, gamma, beta, 1e-5));
  auto ours_wide = GroupNormMish(wide, gamma, beta, 8, 1e-5);
  EXPECT_LT(((ours_wide - ref_wide).abs() / ref_wide.abs().clamp_min(1)).max().item<float>(), 1e-5);
  EXPECT_GT(ref_wide.max().item<float>(), 25);
  // with FiLM and a residual
  auto film = torch::randn({1, 128});
  auto res = torch::randn({1, 64, 16});
  auto fused = GroupNormMish(wide, gamma, beta, 8, 1e-5, film, true, res);
  auto unfused = film.narrow(1, 0, 64).unsqueeze(2) * ref_wide + film.narrow(1, 64, 64).unsqueeze(2) + res;
  EXPECT_LT(((fused - unfused).abs() / unfused.abs().clamp_min(1)).max().item<float>(), 1e-5);
}

TEST(UnetTest, FusedGroupNormMishGradientsMatchAutograd) {
  torch::manual_seed(6);
  // (batch, channels, length, FiLM: 0 none, 1 bias only, 2 scale and bias); lengths 4 and
  // 5 make rows shorter than a vector and groups not a multiple of one.
  const int cases[][4] = {{3, 64, 16, 2}, {2, 32, 5, 1}, {4, 16, 4, 0}};
  for (const auto& c : cases) {
    const int b = c[0], ch = c[1], len = c[2], film_kind = c[3];
    auto x = (torch::randn({b, ch, len}) * 2 + 0.5).requires_grad_(true);
    auto gamma = torch::empty({ch}).uniform_(0.5, 3.0).requires_grad_(true);
    auto beta = torch::empty({ch}).uniform_(-1.0, 1.0).requires_grad_(true);
    torch::Tensor film;
    if (film_kind > 0) film = torch::randn({b, film_kind * ch}).requires_grad_(true);
    auto res = torch::randn({b, ch, len}).requires_grad_(true);
    auto gy = torch::randn({b, ch, len});

    auto fused = GroupNormMish(x, gamma, beta, 8, 1e-5, film, film_kind == 2, res);
    auto h = torch::mish(torch::group_norm(x, 8, gamma, beta, 1e-5));
    if (film_kind == 2) h = film.narrow(1, 0, ch).unsqueeze(2) * h + film.narrow(1, ch, ch).unsqueeze(2);
    if (film_kind == 1) h = h + film.unsqueeze(2);
    auto ref = h + res;
    EXPECT_LT((fused - ref).abs().max().item<float>(), 1e-5);

    std::vector<torch::Tensor> inputs = {x, gamma, beta, res};
    if (film.defined()) inputs.push_back(film);
    const auto ours = torch::autograd::grad({fused}, inputs, {gy});
    const auto theirs = torch::autograd::grad({ref}, inputs, {gy});
    const char* names[] = {"x", "gamma", "beta", "residual", "film"};
    for (size_t i = 0; i < inputs.size(); ++i) {
      const double scale = theirs[i].abs().max().item<double>();
      EXPECT_GT(scale, 0) << names[i];
      EXPECT_LT((ours[i] - theirs[i]).abs().max().item<double>(), 1e-4 * std::max(1.0, scale))
          << "gradient to " << names[i] << ", case " << b << "x" << ch << "x" << len << " film " << film_kind;
    }
  }
}

TEST(UnetTest, SmallAndLargeBatchSamplingPathsAgree) {
  torch::manual_seed(3);
  ConditionalUnet1D net(4, 90, NetworkConfig{});
  net->eval();
  auto x = torch::randn({1, 16, 4});
  auto g = torch::randn({1, 90});
  torch::NoGradGuard no_grad;
  net->set_blocked_layout(false);
  auto small = net->Denoise(x, 20, net->PrepareCondition(g));  // small-batch kernels
  auto big = net->Denoise(x.repeat({16, 1, 1}), 20, net->PrepareCondition(g.repeat({16, 1})));  // LibTorch path
  EXPECT_LT((small[0] - big[0]).abs().max().item<float>(), 1e-4);
}

TEST(UnetTest, BlockedKernelsArePresentWithAvx512) {
  // Where this machine has AVX-512, oneDNN has fast kernels for every blocked convolution,
  // so the tests below run rather than skip.
  if (!__builtin_cpu_supports("avx512f")) GTEST_SKIP() << "no AVX-512 on this machine";
  EXPECT_TRUE(BlockedConvs::Supported());
}

TEST(UnetTest, BlockedGroupNormMishMatchesThePlainOne) {
  if (!BlockedConvs::Supported()) GTEST_SKIP() << "oneDNN has no fast blocked kernels on this machine";
  torch::manual_seed(7);
  torch::NoGradGuard no_grad;
  // (channels, groups): 4, 8, 16 and 32 channels per group, i.e. part of a block of 16,
  // one block and two; lengths 16 and 4; FiLM none, bias only, scale and bias.
  const int shapes[][3] = {{32, 8, 16}, {64, 8, 4}, {128, 8, 16}, {256, 8, 4}};
  for (const auto& s : shapes) {
    const int c = s[0], groups = s[1], len = s[2];
    auto x = torch::randn({3, c, len}) * 2 + 0.5;
    auto gamma = torch::rand({c}) + 0.5, beta = torch::rand({c}) - 0.5;
    auto res = torch::randn({3, c, len});
    for (int film_kind = 0; film_kind < 3; ++film_kind) {
      const bool scale = film_kind == 2;
      torch::Tensor film;
      if (film_kind > 0) film = torch::randn({3, (scale ? 2 : 1) * c});
      for (bool with_res : {false, true}) {
        const torch::Tensor r = with_res ? res : torch::Tensor();
        auto plain = GroupNormMish(x, gamma, beta, groups, 1e-5, film, scale, r);
        auto blocked = GroupNormMishBlocked(ToBlocked(x), gamma, beta, groups, 1e-5, film, scale,
                                            with_res ? ToBlocked(res) : torch::Tensor());
        EXPECT_LT((FromBlocked(blocked) - plain).abs().max().item<float>(), 2e-5)
            << c << " channels, " << len << " long, FiLM " << film_kind << ", residual " << with_res;
      }
    }
  }
  EXPECT_TRUE(torch::equal(FromBlocked(ToBlocked(torch::arange(2 * 32 * 3).view({2, 32, 3}).to(torch::kFloat32))),
                           torch::arange(2 * 32 * 3).view({2, 32, 3}).to(torch::kFloat32)));
}

TEST(UnetTest, BlockedConvolutionGradientsMatchLibTorch) {
  if (!BlockedConvs::Supported()) GTEST_SKIP() << "oneDNN has no fast blocked kernels on this machine";
  torch::manual_seed(9);
  BlockedConvs convs;
  // (in, out, kernel, stride, length): blocked to blocked, strided, 1x1, plain input (no
  // input gradient), plain output
  const int shapes[][5] = {{32, 48, 5, 1, 8}, {64, 64, 3, 2, 16}, {32, 16, 1, 1, 4}, {4, 32, 5, 1, 16}, {32, 4, 1, 1, 16}};
  int layer = 0;
  for (const auto& s : shapes) {
    const int cin = s[0], cout = s[1], k = s[2], stride = s[3], len = s[4];
    const bool plain_in = cin % 16 != 0;
    auto x = torch::randn({3, cin, len}).requires_grad_(!plain_in);
    auto w = (torch::randn({cout, cin, k}) * 0.2).requires_grad_(true);
    auto b = torch::randn({cout}).requires_grad_(true);
    auto ref = torch::conv1d(x, w, b, stride, k / 2);
    auto gy = torch::randn_like(ref);
    auto grads = torch::autograd::grad({ref}, plain_in ? std::vector<torch::Tensor>{w, b} : std::vector<torch::Tensor>{x, w, b}, {gy});
    auto xb = plain_in ? x.detach() : ToBlocked(x.detach()).requires_grad_(true);
    auto y = convs.Run(layer, xb, w, b, stride, k / 2);
    auto y_plain = cout % 16 == 0 ? FromBlocked(y) : y;
    EXPECT_LT((y_plain - ref).abs().max().item<float>(), 1e-4) << "layer " << layer;
    auto ours = torch::autograd::grad({y_plain}, plain_in ? std::vector<torch::Tensor>{w, b} : std::vector<torch::Tensor>{xb, w, b}, {gy});
    for (size_t i = 0; i < ours.size(); ++i) {
      auto mine = (!plain_in && i == 0) ? FromBlocked(ours[i]) : ours[i];
      EXPECT_LT((mine - grads[i]).abs().max().item<float>(), 1e-3 * (1 + grads[i].abs().max().item<float>()))
          << "layer " << layer << ", gradient " << i;
    }
    ++layer;
  }
}

TEST(UnetTest, BlockedGroupNormMishGradientsMatchThePlainOne) {
  if (!BlockedConvs::Supported()) GTEST_SKIP() << "oneDNN has no fast blocked kernels on this machine";
  torch::manual_seed(10);
  const int shapes[][3] = {{32, 8, 16}, {64, 8, 4}, {256, 8, 4}};  // (channels, groups, length)
  for (const auto& s : shapes) {
    const int c = s[0], groups = s[1], len = s[2];
    for (int film_kind = 0; film_kind < 3; ++film_kind) {
      const bool scale = film_kind == 2;
      auto x = (torch::randn({3, c, len}) * 2).requires_grad_(true);
      auto gamma = (torch::rand({c}) + 0.5).requires_grad_(true);
      auto beta = (torch::rand({c}) - 0.5).requires_grad_(true);
      auto film = torch::randn({3, (scale ? 2 : 1) * c}).requires_grad_(true);
      auto res = torch::randn({3, c, len}).requires_grad_(true);
      const torch::Tensor f = film_kind > 0 ? film : torch::Tensor();
      auto gy = torch::randn({3, c, len});
      std::vector<torch::Tensor> inputs = {x, gamma, beta, res};
      if (film_kind > 0) inputs.push_back(film);
      auto ref = torch::autograd::grad({GroupNormMish(x, gamma, beta, groups, 1e-5, f, scale, res)}, inputs, {gy});
      auto xb = ToBlocked(x.detach()).requires_grad_(true);
      auto rb = ToBlocked(res.detach()).requires_grad_(true);
      std::vector<torch::Tensor> ours_in = {xb, gamma, beta, rb};
      if (film_kind > 0) ours_in.push_back(film);
      auto y = GroupNormMishBlocked(xb, gamma, beta, groups, 1e-5, f, scale, rb);
      auto ours = torch::autograd::grad({y}, ours_in, {ToBlocked(gy)});
      for (size_t i = 0; i < ours.size(); ++i) {
        auto mine = (i == 0 || i == 3) ? FromBlocked(ours[i]) : ours[i];
        EXPECT_LT((mine - ref[i]).abs().max().item<float>(), 1e-4 * (1 + ref[i].abs().max().item<float>()))
            << c << " channels, FiLM " << film_kind << ", gradient " << i;
      }
    }
  }
}

TEST(UnetTest, BlockedTrainingPassMatchesLibTorchPath) {
  if (!BlockedConvs::Supported()) GTEST_SKIP() << "oneDNN has no fast blocked kernels on this machine";
  torch::manual_seed(11);
  NetworkConfig cfg;
  cfg.down_dims = {32, 64, 128};
  cfg.step_embed_dim = 32;
  ConditionalUnet1D net(4, 12, cfg);
  auto x = torch::randn({6, 16, 4});
  auto t = torch::randint(0, 100, {6}, torch::kInt64);
  auto g = torch::randn({6, 12});
  auto target = torch::randn({6, 16, 4});
  std::vector<std::vector<torch::Tensor>> grads;
  std::vector<float> losses;
  for (bool blocked : {false, true}) {
    net->set_blocked_layout(blocked);
    ASSERT_EQ(net->UsesBlockedLayout(x), blocked);
    auto loss = (net->forward(x, t, g) - target).pow(2).mean();
    grads.push_back(torch::autograd::grad({loss}, net->parameters()));
    losses.push_back(loss.item<float>());
  }
  EXPECT_NEAR(losses[0], losses[1], 1e-5 * (1 + losses[0]));
  for (size_t i = 0; i < grads[0].size(); ++i) {
    const float scale = grads[0][i].abs().max().item<float>();
    EXPECT_LT((grads[0][i] - grads[1][i]).abs().max().item<float>(), 1e-3 * scale + 1e-7) << "parameter " << i;
  }
  // the same inputs give bitwise the same gradients
  auto again = torch::autograd::grad({(net->forward(x, t, g) - target).pow(2).mean()}, net->parameters());
  for (size_t i = 0; i < again.size(); ++i) EXPECT_TRUE(torch::equal(again[i], grads[1][i])) << "parameter " << i;
}

TEST(UnetTest, BlockedSamplingMatchesLibTorchPath) {
  if (!BlockedConvs::Supported()) GTEST_SKIP() << "oneDNN has no fast blocked kernels on this machine";
  torch::manual_seed(8);
  torch::NoGradGuard no_grad;
  struct Case {
    int input_dim;
    std::vector<int> down_dims;
    int groups;
    bool predict_scale;
  };
  // the check-figure shape; a trajectory width that is itself a multiple of 16 (enters
  // blocked); bias-only FiLM with 4 groups and a width of 3 blocks
  const Case cases[] = {{4, {64, 128, 256}, 8, true}, {16, {32, 64}, 8, true}, {7, {48, 96}, 4, false}};
  for (const auto& c : cases) {
    NetworkConfig cfg;
    cfg.down_dims = c.down_dims;
    cfg.n_groups = c.groups;
    cfg.cond_predict_scale = c.predict_scale;
    ConditionalUnet1D net(c.input_dim, 12, cfg);
    net->eval();
    for (int64_t batch : {1, 3, 16}) {
      auto x = torch::randn({batch, 16, c.input_dim});
      auto g = torch::randn({batch, 12});
      const auto prepared = net->PrepareCondition(g);
      net->set_blocked_layout(true);
      ASSERT_TRUE(net->UsesBlockedLayout(x));
      auto blocked = net->Denoise(x, 40, prepared);
      auto again = net->Denoise(x, 40, prepared);
      net->set_blocked_layout(false);
      auto plain = net->Denoise(x, 40, prepared);
      EXPECT_TRUE(torch::equal(blocked, again)) << "the blocked pass is deterministic";
      EXPECT_LT((blocked - plain).abs().max().item<float>(), 1e-4)
          << "input " << c.input_dim << ", batch " << batch;
      EXPECT_GT(plain.abs().max().item<float>(), 1e-2);
    }
  }
  // many input shapes (a rollout's batch shrinks as episodes finish): past its limit the
  // plan cache starts afresh and the results stay the same
  {
    NetworkConfig cfg;
    cfg.down_dims = {16, 32};
    ConditionalUnet1D net(4, 12, cfg);  // 23 convolutions: 50 batch sizes exceed 1024 plans
    net->eval();
    auto x = torch::randn({50, 16, 4});
    auto g = torch::randn({50, 12});
    const auto first = net->Denoise(x.narrow(0, 0, 7), 40, net->PrepareCondition(g.narrow(0, 0, 7)));
    for (int64_t b = 1; b <= 50; ++b) net->Denoise(x.narrow(0, 0, b), 40, net->PrepareCondition(g.narrow(0, 0, b)));
    const auto after = net->Denoise(x.narrow(0, 0, 7), 40, net->PrepareCondition(g.narrow(0, 0, 7)));
    EXPECT_TRUE(torch::equal(first, after));
  }
  // a width that is not a multiple of 16 keeps LibTorch's path
  NetworkConfig odd;
  odd.down_dims = {8, 24};
  odd.n_groups = 4;
  ConditionalUnet1D net(4, 12, odd);
  EXPECT_FALSE(net->UsesBlockedLayout(torch::zeros({2, 16, 4})));
}

}  // namespace
}  // namespace appl::policy

#include "appl/policy/optimizer.h"

namespace appl::policy {
namespace {

TEST(UnetTest, InferenceCachesFollowOptimizerUpdates) {
  // The step-FiLM cache, the packed small-batch weights and the blocked pass's converted
  // weights all follow the weights' version counters.
  for (bool blocked : {true, false}) {
    torch::manual_seed(5);
    ConditionalUnet1D net(4, 90, NetworkConfig{});
    net->set_blocked_layout(blocked);
    FlatAdamW opt(net->parameters(), {});
    auto x = torch::randn({1, 16, 4});
    auto g = torch::randn({1, 90});
    auto t = torch::full({1}, 30, torch::kInt64);
    {
      torch::NoGradGuard no_grad;
      net->Denoise(x, 30, net->PrepareCondition(g));  // fills the caches
    }
    opt.grads().normal_();
    opt.Step(1e-2);  // changes every weight through the flat buffer
    torch::NoGradGuard no_grad;
    auto cached = net->Denoise(x, 30, net->PrepareCondition(g));
    auto fresh = net->forward(x, t, g);
    EXPECT_LT((cached - fresh).abs().max().item<float>(), 1e-4) << "blocked " << blocked;
  }
}

}  // namespace
}  // namespace appl::policy
