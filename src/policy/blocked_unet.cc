// ConditionalUnet1D's pass on oneDNN's channel-blocked layout (see blocked_conv.h), for
// sampling and training.  The topology is Run's (unet.cc), layer for layer; UnetTest
// compares the two passes, values and gradients.
#include <ATen/record_function.h>

#include "appl/core/error.h"
#include "appl/policy/unet.h"

namespace appl::policy {

bool ConditionalUnet1DImpl::UsesBlockedLayout(const torch::Tensor& sample) const {
  if (!blocked_layout_ || !sample.is_cpu() || !BlockedConvs::Supported()) return false;
  for (int d : config_.down_dims)
    if (d % 16 != 0) return false;
  return true;
}

torch::Tensor ConditionalUnet1DImpl::RunBlocked(const torch::Tensor& x, const std::vector<torch::Tensor>& films) {
  RECORD_FUNCTION("appl::unet_blocked_pass", std::vector<c10::IValue>());
  if (!blocked_convs_) blocked_convs_ = std::make_shared<BlockedConvs>();
  BlockedConvs& convs = *blocked_convs_;
  int layer = 0;  // the same number for the same convolution on every pass
  auto conv = [&](torch::nn::Conv1d& c, const torch::Tensor& in) {
    const auto& o = c->options;
    const int pad = static_cast<int>((*c10::get<torch::ExpandingArray<1>>(o.padding()))[0]);
    return convs.Run(layer++, in, c->weight, c->bias, static_cast<int>((*o.stride())[0]), pad);
  };
  auto norm = [&](Conv1dBlockImpl& blk, const torch::Tensor& in, const torch::Tensor& film, bool film_scale,
                  const torch::Tensor& residual) {
    const auto& n = blk.norm_;
    return GroupNormMishBlocked(conv(blk.conv_, in), n->weight, n->bias, static_cast<int>(n->options.num_groups()),
                                n->options.eps(), film, film_scale, residual);
  };
  auto block = [&](ResidualBlockImpl& r, const torch::Tensor& in, const torch::Tensor& film) {
    const auto h = norm(*r.block0_, in, film.contiguous(), r.predict_scale_, {});
    const auto res = r.residual_ ? conv(r.residual_, in) : in;
    return norm(*r.block1_, h, {}, true, res);
  };
  size_t f = 0;
  // A trajectory width that is a multiple of 16 enters (and leaves) blocked as well.
  const bool io_blocked = x.size(1) % 16 == 0;
  torch::Tensor h = io_blocked ? ToBlocked(x) : x.contiguous();
  std::vector<torch::Tensor> skips;
  for (size_t i = 0; i < down_a_.size(); ++i) {
    h = block(*down_a_[i], h, films[f++]);
    h = block(*down_b_[i], h, films[f++]);
    skips.push_back(h);
    if (i < downsample_.size()) h = conv(downsample_[i], h);
  }
  for (auto& b : mid_) h = block(*b, h, films[f++]);
  blocked_up_.resize(upsample_.size());
  for (size_t i = 0; i < up_a_.size(); ++i) {
    h = torch::cat({h, skips.back()}, 1);  // along the channel blocks: the channel concatenation
    skips.pop_back();
    h = block(*up_a_[i], h, films[f++]);
    h = block(*up_b_[i], h, films[f++]);
    // Upsample2x: one kernel-3 conv to 2C channels, even outputs then odd ones, interleaved
    // along the length (whole rows of 16 channels move).
    // With gradients on, the conv's weights are derived anew (and differentiably) on each
    // pass; for sampling, once per change of the weights.
    torch::Tensor up_w, up_b;
    if (torch::GradMode::is_enabled()) {
      std::tie(up_w, up_b) = UpsampleAsConv(upsample_[i]->weight, upsample_[i]->bias);
    } else {
      auto& up = blocked_up_[i];
      const int64_t version = TensorVersion(upsample_[i]->weight) + TensorVersion(upsample_[i]->bias);
      if (!up.weight.defined() || up.version != version) {
        std::tie(up.weight, up.bias) = UpsampleAsConv(upsample_[i]->weight, upsample_[i]->bias);
        up.version = version;
      }
      up_w = up.weight;
      up_b = up.bias;
    }
    const auto y = convs.Run(layer++, h, up_w, up_b, 1, 1);  // (B, 2C/16, L, 16)
    const int64_t n = y.size(0), cb = y.size(1) / 2, len = y.size(2);
    h = y.view({n, 2, cb, len, 16}).permute({0, 2, 3, 1, 4}).reshape({n, cb, 2 * len, 16});
  }
  h = norm(*final_block_, h, {}, true, {});
  const auto out = conv(final_conv_, h);
  return io_blocked ? FromBlocked(out) : out;  // (B, input_dim, T)
}

}  // namespace appl::policy
