#include "appl/policy/unet.h"

#include <cmath>

#include "appl/core/error.h"

namespace appl::policy {
namespace nn = torch::nn;

namespace {

// tanh(softplus(x)) = n / (n + 2), n = e^x (e^x + 2); x is clamped at 20 before exp, where
// the ratio is 1 to float precision.
torch::Tensor TanhSoftplus(const torch::Tensor& x) {
  auto e = x.clamp_max(20.0).exp_();
  auto n = (e + 2.0).mul_(e);
  return n.div_(n + 2.0);
}

class MishFunction : public torch::autograd::Function<MishFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x) {
    auto t = TanhSoftplus(x);
    ctx->save_for_backward({x, t});
    return x * t;
  }
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grad) {
    const auto saved = ctx->get_saved_variables();
    const auto& x = saved[0];
    const auto& t = saved[1];
    // d/dx x·tanh(sp(x)) = tanh(sp) + x·(1 − tanh²(sp))·sigmoid(x)
    auto d = t + x * (1.0 - t * t) * torch::sigmoid(x);
    return {grad[0] * d};
  }
};

}  // namespace

std::pair<torch::Tensor, torch::Tensor> UpsampleAsConv(const torch::Tensor& w, const torch::Tensor& b) {
  // ConvTranspose1d(k 4, stride 2, padding 1): y[2m] = W1·x[m] + W3·x[m−1] and
  // y[2m+1] = W2·x[m] + W0·x[m+1] (W[i][o][k]).  One ordinary conv of kernel 3 computes the
  // even and the odd outputs as 2·C channels, which are then interleaved.  LibTorch's
  // transposed conv takes a slow generic path on CPU; this one goes through oneDNN.
  auto wt = w.permute({1, 0, 2});  // (out, in, 4)
  auto zero = torch::zeros_like(wt.select(2, 0));
  auto even = torch::stack({wt.select(2, 3), wt.select(2, 1), zero}, 2);
  auto odd = torch::stack({zero, wt.select(2, 2), wt.select(2, 0)}, 2);
  return {torch::cat({even, odd}, 0), torch::cat({b, b})};
}

namespace {
torch::Tensor Interleave(const torch::Tensor& y, int64_t n, int64_t c, int64_t len) {
  return y.view({n, 2, c, len}).permute({0, 2, 3, 1}).reshape({n, c, 2 * len});
}
}  // namespace

torch::Tensor Upsample2xWith(const torch::Tensor& x, const torch::Tensor& conv_w,
                             const torch::Tensor& conv_b, PackedConv& packed) {
  const int64_t n = x.size(0), c = conv_w.size(0) / 2, len = x.size(2);
  if (UseSmallBatchConv(x, conv_w)) {
    PackConv(conv_w, conv_b, packed);
    return Interleave(SmallBatchConv1d(x, packed, 1, 1), n, c, len);
  }
  return Interleave(torch::conv1d(x, conv_w, conv_b, 1, 1), n, c, len);
}

torch::Tensor Upsample2x(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b) {
  const auto [cw, cb] = UpsampleAsConv(w, b);
  auto y = torch::conv1d(x, cw, cb, 1, 1);
  return Interleave(y, x.size(0), w.size(1), x.size(2));
}

torch::Tensor Mish(const torch::Tensor& x) {
  if (torch::GradMode::is_enabled() && x.requires_grad()) return MishFunction::apply(x);
  return x * TanhSoftplus(x);
}

torch::Tensor SinusoidalEmbedding(const torch::Tensor& t, int dim) {
  const int half = dim / 2;
  const double step = std::log(10000.0) / (half - 1);
  auto freqs = torch::exp(torch::arange(half, torch::kFloat32) * -step);
  auto args = t.to(torch::kFloat32).unsqueeze(1) * freqs.unsqueeze(0);
  return torch::cat({torch::sin(args), torch::cos(args)}, 1);
}

Conv1dBlockImpl::Conv1dBlockImpl(int in, int out, int kernel, int groups) {
  conv_ = register_module("conv", nn::Conv1d(nn::Conv1dOptions(in, out, kernel).padding(kernel / 2)));
  norm_ = register_module("norm", nn::GroupNorm(nn::GroupNormOptions(groups, out)));
}

torch::Tensor Conv1dBlockImpl::forward(const torch::Tensor& x) {
  if (x.is_cpu()) return ForwardFused(x, {}, true, {});
  return Mish(norm_(Conv1dAuto(conv_, packed_, x)));
}

torch::Tensor Conv1dBlockImpl::ForwardFused(const torch::Tensor& x, const torch::Tensor& film,
                                            bool film_scale, const torch::Tensor& residual) {
  return GroupNormMish(Conv1dAuto(conv_, packed_, x), norm_->weight, norm_->bias,
                       static_cast<int>(norm_->options.num_groups()), norm_->options.eps(), film,
                       film_scale, residual);
}

ResidualBlockImpl::ResidualBlockImpl(int in, int out, int cond_dim, int kernel, int groups,
                                     bool predict_scale)
    : out_(out), film_dim_(predict_scale ? 2 * out : out), predict_scale_(predict_scale) {
  block0_ = register_module("block0", Conv1dBlock(in, out, kernel, groups));
  block1_ = register_module("block1", Conv1dBlock(out, out, kernel, groups));
  cond_encoder_ = register_module("cond_encoder", nn::Linear(cond_dim, film_dim_));
  if (in != out) residual_ = register_module("residual", nn::Conv1d(nn::Conv1dOptions(in, out, 1)));
}

torch::Tensor ResidualBlockImpl::FilmStepPart(const torch::Tensor& mish_step, int step_dim) {
  return torch::matmul(mish_step, cond_encoder_->weight.narrow(1, 0, step_dim).t());
}

torch::Tensor ResidualBlockImpl::FilmGlobalPart(const torch::Tensor& mish_global, int step_dim) {
  const auto& w = cond_encoder_->weight;
  return torch::addmm(cond_encoder_->bias, mish_global,
                      w.narrow(1, step_dim, w.size(1) - step_dim).t());
}

torch::Tensor ResidualBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& film) {
  if (x.is_cpu()) {
    const auto h = block0_->ForwardFused(x, film, predict_scale_, {});
    return block1_->ForwardFused(h, {}, true, residual_ ? Conv1dAuto(residual_, residual_packed_, x) : x);
  }
  auto out = block0_(x);
  auto f = film.unsqueeze(2);  // (B, film_dim, 1)
  if (predict_scale_) {
    out = f.narrow(1, 0, out_) * out + f.narrow(1, out_, out_);
  } else {
    out = out + f;
  }
  out = block1_(out);
  return out + (residual_ ? Conv1dAuto(residual_, residual_packed_, x) : x);
}

ConditionalUnet1DImpl::ConditionalUnet1DImpl(int input_dim, int global_cond_dim,
                                             const NetworkConfig& config)
    : input_dim_(input_dim), global_cond_dim_(global_cond_dim), config_(config) {
  APPL_CHECK(input_dim > 0, "network: trajectory dimension ", input_dim, " must be positive");
  APPL_CHECK(global_cond_dim >= 0, "network: global condition dimension ", global_cond_dim,
             " must be >= 0");
  const int dsed = config.step_embed_dim;
  const int k = config.kernel_size, g = config.n_groups;
  const bool ps = config.cond_predict_scale;
  step_fc1_ = register_module("step_fc1", nn::Linear(dsed, 4 * dsed));
  step_fc2_ = register_module("step_fc2", nn::Linear(4 * dsed, dsed));
  const int cond_dim = dsed + global_cond_dim;
  std::vector<int> dims = {input_dim};
  dims.insert(dims.end(), config.down_dims.begin(), config.down_dims.end());
  const int levels = static_cast<int>(config.down_dims.size());
  for (int i = 0; i < levels; ++i) {
    const std::string n = std::to_string(i);
    down_a_.push_back(register_module("down" + n + "_a", ResidualBlock(dims[i], dims[i + 1], cond_dim, k, g, ps)));
    down_b_.push_back(register_module("down" + n + "_b", ResidualBlock(dims[i + 1], dims[i + 1], cond_dim, k, g, ps)));
    if (i + 1 < levels) {
      downsample_packed_.emplace_back();
      downsample_.push_back(register_module(
          "down" + n + "_sample",
          nn::Conv1d(nn::Conv1dOptions(dims[i + 1], dims[i + 1], 3).stride(2).padding(1))));
    }
  }
  const int mid = dims.back();
  for (int i = 0; i < 2; ++i)
    mid_.push_back(register_module("mid" + std::to_string(i), ResidualBlock(mid, mid, cond_dim, k, g, ps)));
  // Up path over the reversed level pairs except the first: (out -> in) with the skip
  // concatenated (2·out input channels), and an upsampling on every up level.
  for (int i = levels - 1; i >= 1; --i) {
    const int in = dims[i], out = dims[i + 1];
    const std::string n = std::to_string(levels - 1 - i);
    up_a_.push_back(register_module("up" + n + "_a", ResidualBlock(2 * out, in, cond_dim, k, g, ps)));
    up_b_.push_back(register_module("up" + n + "_b", ResidualBlock(in, in, cond_dim, k, g, ps)));
    upsample_.push_back(register_module(
        "up" + n + "_sample", nn::ConvTranspose1d(nn::ConvTranspose1dOptions(in, in, 4).stride(2).padding(1))));
  }
  const int start = config.down_dims.front();
  final_block_ = register_module("final_block", Conv1dBlock(start, start, k, g));
  final_conv_ = register_module("final_conv", nn::Conv1d(nn::Conv1dOptions(start, input_dim, 1)));
}

std::vector<ResidualBlock> ConditionalUnet1DImpl::AllBlocks() const {
  std::vector<ResidualBlock> all;
  for (size_t i = 0; i < down_a_.size(); ++i) {
    all.push_back(down_a_[i]);
    all.push_back(down_b_[i]);
  }
  for (const auto& b : mid_) all.push_back(b);
  for (size_t i = 0; i < up_a_.size(); ++i) {
    all.push_back(up_a_[i]);
    all.push_back(up_b_[i]);
  }
  return all;
}

torch::Tensor ConditionalUnet1DImpl::Run(torch::Tensor x, const std::vector<torch::Tensor>& films,
                                         const PreparedCondition* prepared) {
  size_t f = 0;
  std::vector<torch::Tensor> skips;
  for (size_t i = 0; i < down_a_.size(); ++i) {
    x = down_a_[i](x, films[f++]);
    x = down_b_[i](x, films[f++]);
    skips.push_back(x);
    if (i < downsample_.size()) x = Conv1dAuto(downsample_[i], downsample_packed_[i], x);
  }
  for (auto& b : mid_) x = b(x, films[f++]);
  for (size_t i = 0; i < up_a_.size(); ++i) {
    x = torch::cat({x, skips.back()}, 1);
    skips.pop_back();
    x = up_a_[i](x, films[f++]);
    x = up_b_[i](x, films[f++]);
    x = prepared ? Upsample2xWith(x, prepared->up_weight[i], prepared->up_bias[i], prepared->up_packed[i])
                 : Upsample2x(x, upsample_[i]->weight, upsample_[i]->bias);
  }
  return Conv1dAuto(final_conv_, final_packed_, final_block_(x));
}

torch::Tensor ConditionalUnet1DImpl::forward(const torch::Tensor& sample, const torch::Tensor& timesteps,
                                             const torch::Tensor& global_cond) {
  const int64_t b = sample.size(0);
  APPL_CHECK(sample.dim() == 3 && sample.size(2) == input_dim_, "network: sample has shape ",
             sample.sizes(), "; expected (B, T, ", input_dim_, ")");
  APPL_CHECK(global_cond.dim() == 2 && global_cond.size(0) == b &&
                 global_cond.size(1) == global_cond_dim_,
             "network: global condition has shape ", global_cond.sizes(), "; expected (", b, ", ",
             global_cond_dim_, ")");
  auto t = timesteps.dim() == 0 ? timesteps.expand({b}) : timesteps;
  auto step = step_fc2_(Mish(step_fc1_(SinusoidalEmbedding(t, config_.step_embed_dim))));
  const auto cond = torch::cat({step, global_cond}, 1);
  // Every block's FiLM vector Linear_i(Mish(cond)) from one Mish and one matrix product
  // with the blocks' weights stacked (12 small products, and their backward, were mostly
  // per-call overhead).
  const auto blocks = AllBlocks();
  std::vector<torch::Tensor> weights, biases;
  std::vector<int64_t> dims;
  for (const auto& block : blocks) {
    weights.push_back(block->film_weight());
    biases.push_back(block->film_bias());
    dims.push_back(block->film_dim());
  }
  const auto all = torch::addmm(torch::cat(biases), Mish(cond), torch::cat(weights).t());
  const std::vector<torch::Tensor> films = all.split_with_sizes(dims, 1);
  if (UsesBlockedLayout(sample)) return RunBlocked(sample.transpose(1, 2), films).transpose(1, 2);
  return Run(sample.transpose(1, 2), films, nullptr).transpose(1, 2);
}

PreparedCondition ConditionalUnet1DImpl::PrepareCondition(const torch::Tensor& global_cond) {
  APPL_CHECK(global_cond.dim() == 2 && global_cond.size(1) == global_cond_dim_,
             "network: global condition has shape ", global_cond.sizes(), "; expected (B, ",
             global_cond_dim_, ")");
  PreparedCondition p;
  const auto mg = Mish(global_cond);
  for (auto& block : AllBlocks()) p.global_film.push_back(block->FilmGlobalPart(mg, config_.step_embed_dim));
  for (auto& up : upsample_) {
    auto [w, b] = UpsampleAsConv(up->weight, up->bias);
    p.up_weight.push_back(w);
    p.up_bias.push_back(b);
  }
  p.up_packed.resize(upsample_.size());
  return p;
}

int64_t ConditionalUnet1DImpl::WeightsVersion() const {
  int64_t v = 0;
  for (const auto& p : parameters()) v += TensorVersion(p);
  return v;
}

const std::vector<torch::Tensor>& ConditionalUnet1DImpl::StepFilms(int64_t t) {
  const int64_t version = WeightsVersion();
  if (version != step_films_version_) {
    step_films_.clear();
    step_films_version_ = version;
  }
  auto it = step_films_.find(t);
  if (it != step_films_.end()) return it->second;
  torch::NoGradGuard no_grad;
  auto ts = torch::full({1}, static_cast<float>(t));
  auto step = step_fc2_(Mish(step_fc1_(SinusoidalEmbedding(ts, config_.step_embed_dim))));
  const auto ms = Mish(step);  // (1, dsed), shared by the batch
  std::vector<torch::Tensor> parts;
  for (auto& block : AllBlocks()) parts.push_back(block->FilmStepPart(ms, config_.step_embed_dim));
  return step_films_.emplace(t, std::move(parts)).first->second;
}

torch::Tensor ConditionalUnet1DImpl::Denoise(const torch::Tensor& sample, int64_t t,
                                             const PreparedCondition& cond) {
  const auto& step = StepFilms(t);
  std::vector<torch::Tensor> films;
  for (size_t i = 0; i < step.size(); ++i) films.push_back(cond.global_film[i] + step[i]);
  if (UsesBlockedLayout(sample)) return RunBlocked(sample.transpose(1, 2), films).transpose(1, 2);
  return Run(sample.transpose(1, 2), films, &cond).transpose(1, 2);
}

int64_t ConditionalUnet1DImpl::ParameterCount() const {
  int64_t n = 0;
  for (const auto& p : parameters()) n += p.numel();
  return n;
}

int64_t ConditionalUnet1DImpl::MacsPerSample(int horizon) const {
  // Count from the layer shapes: a Conv1d over length L costs in·out·k·L MACs.
  int64_t macs = 0;
  const int k = config_.kernel_size;
  const int dsed = config_.step_embed_dim;
  macs += static_cast<int64_t>(dsed) * 4 * dsed * 2;  // step encoder
  std::vector<int> dims = {input_dim_};
  dims.insert(dims.end(), config_.down_dims.begin(), config_.down_dims.end());
  const int levels = static_cast<int>(config_.down_dims.size());
  const int cond_dim = dsed + global_cond_dim_;
  const int fm = config_.cond_predict_scale ? 2 : 1;
  auto res = [&](int in, int out, int len) {
    int64_t m = static_cast<int64_t>(in) * out * k * len + static_cast<int64_t>(out) * out * k * len;
    if (in != out) m += static_cast<int64_t>(in) * out * len;
    m += static_cast<int64_t>(cond_dim) * fm * out;
    return m;
  };
  int len = horizon;
  std::vector<int> lens;
  for (int i = 0; i < levels; ++i) {
    macs += res(dims[i], dims[i + 1], len) + res(dims[i + 1], dims[i + 1], len);
    lens.push_back(len);
    if (i + 1 < levels) {
      macs += static_cast<int64_t>(dims[i + 1]) * dims[i + 1] * 3 * (len / 2);
      len /= 2;
    }
  }
  macs += 2 * res(dims.back(), dims.back(), len);
  for (int i = levels - 1; i >= 1; --i) {
    const int in = dims[i], out = dims[i + 1];
    macs += res(2 * out, in, len) + res(in, in, len);
    macs += static_cast<int64_t>(in) * in * 4 * len;  // transposed conv, per input position
    len *= 2;
  }
  const int start = config_.down_dims.front();
  macs += static_cast<int64_t>(start) * start * k * len + static_cast<int64_t>(start) * input_dim_ * len;
  return macs;
}

}  // namespace appl::policy
