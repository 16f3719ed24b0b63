#include "appl/policy/blocked_conv.h"

#include <ATen/record_function.h>

#include <map>
#include <oneapi/dnnl/dnnl.hpp>
#include <string>
#include <tuple>
#include <unordered_map>

#include "appl/core/error.h"

namespace appl::policy {
namespace {

constexpr int64_t kBlock = 16;
using dnnl::memory;
using Tag = memory::format_tag;

memory::desc Desc(int64_t batch, int64_t channels, int64_t len, bool blocked) {
  return memory::desc({batch, channels, len}, memory::data_type::f32, blocked ? Tag::nCw16c : Tag::ncw);
}

// The convolution's primitive descriptor: the input in our layout (blocked, or plain for
// a width that is not a multiple of 16), the output blocked or, for such a width, in
// whatever layout oneDNN's fast kernels write (its plain-output kernels are the reference
// ones), the weights in the layout the primitive chooses.
dnnl::convolution_forward::primitive_desc Describe(const dnnl::engine& engine, int64_t batch, int64_t cin,
                                                   int64_t cout, int64_t len, int64_t lout, int64_t k, bool has_bias,
                                                   bool in_blocked, int64_t stride, int64_t pad_l, int64_t pad_r) {
  const memory::desc src = Desc(batch, cin, len, in_blocked);
  const memory::desc dst = cout % kBlock == 0 ? Desc(batch, cout, lout, true)
                                              : memory::desc({batch, cout, lout}, memory::data_type::f32, Tag::any);
  const memory::desc wei({cout, cin, k}, memory::data_type::f32, Tag::any);
  const memory::desc bias = has_bias ? memory::desc({cout}, memory::data_type::f32, Tag::a) : memory::desc();
  dnnl::convolution_forward::desc d(dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct, src, wei,
                                    bias, dst, {stride}, {pad_l}, {pad_r});
  return dnnl::convolution_forward::primitive_desc(d, engine);
}

}  // namespace

torch::Tensor ToBlocked(const torch::Tensor& x) {
  APPL_DEMAND(x.dim() == 3 && x.size(1) % kBlock == 0, "ToBlocked: shape ", x.sizes());
  return x.view({x.size(0), x.size(1) / kBlock, kBlock, x.size(2)}).permute({0, 1, 3, 2}).contiguous();
}

torch::Tensor FromBlocked(const torch::Tensor& x) {
  APPL_DEMAND(x.dim() == 4 && x.size(3) == kBlock, "FromBlocked: shape ", x.sizes());
  return x.permute({0, 1, 3, 2}).reshape({x.size(0), x.size(1) * kBlock, x.size(2)});
}

struct BlockedConvs::Impl {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  dnnl::stream stream{engine};
  struct Plan {
    dnnl::convolution_forward primitive;
    memory::desc src, weights, dst;
    // A plain output (Cout not a multiple of 16): the primitive writes its own layout `dst`
    // and this reorder converts it to `plain`.
    memory::desc plain;
    dnnl::reorder to_plain;
  };
  struct Weights {
    torch::Tensor source;   // held, so that another tensor cannot take its place unseen
    int64_t version = -1;
    memory::desc desc;
    torch::Tensor storage;  // the converted weights
  };
  std::map<std::tuple<int, int64_t, int64_t>, Plan> plans;  // (layer, batch, length)
  std::map<int, Weights> weights;

  const Plan& PlanFor(int layer, const torch::Tensor& x, const torch::Tensor& w, bool has_bias, int stride,
                      int padding) {
    const bool in_blocked = x.dim() == 4;
    const int64_t batch = x.size(0), cin = in_blocked ? x.size(1) * kBlock : x.size(1);
    const int64_t len = x.size(2), cout = w.size(0), k = w.size(2);
    const auto key = std::make_tuple(layer, batch, len);
    auto it = plans.find(key);
    if (it != plans.end()) return it->second;
    APPL_DEMAND(w.size(1) == cin, "BlockedConvs: layer ", layer, " has ", w.size(1), " input channels; x has ", cin);
    const int64_t lout = (len + 2 * padding - k) / stride + 1;
    // The right padding that makes oneDNN's output length lout (it may be less than the
    // left one when the stride skips the last input positions).
    const int64_t pad_r = (lout - 1) * stride + k - len - padding;
    const auto pd = Describe(engine, batch, cin, cout, len, lout, k, has_bias, in_blocked, stride, padding, pad_r);
    Plan plan{dnnl::convolution_forward(pd), pd.src_desc(), pd.weights_desc(), pd.dst_desc(), {}, {}};
    if (cout % kBlock != 0) {
      plan.plain = Desc(batch, cout, lout, false);
      plan.to_plain = dnnl::reorder(dnnl::reorder::primitive_desc(engine, plan.dst, engine, plan.plain));
    }
    return plans.emplace(key, std::move(plan)).first->second;
  }

  const torch::Tensor& WeightsFor(int layer, const torch::Tensor& w, const memory::desc& desc) {
    auto& cached = weights[layer];
    const int64_t version = w.is_inference() ? 0 : w.unsafeGetTensorImpl()->version_counter().current_version();
    if (cached.source.defined() && cached.source.is_same(w) && cached.version == version && cached.desc == desc)
      return cached.storage;
    const auto plain = w.contiguous();
    cached.storage = torch::empty({static_cast<int64_t>(desc.get_size() / sizeof(float))}, torch::kFloat32);
    const memory::desc user({plain.size(0), plain.size(1), plain.size(2)}, memory::data_type::f32, Tag::oiw);
    memory from(user, engine, plain.data_ptr());
    memory to(desc, engine, cached.storage.data_ptr());
    dnnl::reorder(from, to).execute(stream, from, to);
    stream.wait();
    cached.source = w;
    cached.version = version;
    cached.desc = desc;
    return cached.storage;
  }
};

BlockedConvs::BlockedConvs() : impl_(std::make_unique<Impl>()) {}

bool BlockedConvs::Supported() {
  static const bool supported = [] {
    try {
      dnnl::engine engine(dnnl::engine::kind::cpu, 0);
      // (in channels, out channels, kernel) of the first, a middle and the last layer.
      const int64_t shapes[][3] = {{4, 64, 5}, {64, 64, 5}, {64, 4, 1}};
      for (const auto& s : shapes) {
        const auto pd = Describe(engine, 8, s[0], s[1], 16, 16, s[2], true, s[0] % kBlock == 0, 1, s[2] / 2, s[2] / 2);
        if (std::string(pd.impl_info_str()).rfind("ref", 0) == 0) return false;
      }
      return true;
    } catch (const dnnl::error&) {
      return false;
    }
  }();
  return supported;
}
BlockedConvs::~BlockedConvs() = default;

torch::Tensor BlockedConvs::Run(int layer, const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                                int stride, int padding) {
  RECORD_FUNCTION("appl::blocked_conv1d", std::vector<c10::IValue>());
  APPL_DEMAND((x.dim() == 4 && x.size(3) == kBlock) || (x.dim() == 3 && x.size(1) % kBlock != 0),
              "BlockedConvs: input of shape ", x.sizes());
  APPL_DEMAND(x.is_contiguous() && x.scalar_type() == torch::kFloat32 && w.dim() == 3);
  try {
    const auto& plan = impl_->PlanFor(layer, x, w, b.defined(), stride, padding);
    const auto& weights = impl_->WeightsFor(layer, w, plan.weights);
    const auto dims = plan.dst.dims();  // (B, Cout, L_out)
    const bool out_blocked = dims[1] % kBlock == 0;
    auto y = out_blocked ? torch::empty({dims[0], dims[1] / kBlock, dims[2], kBlock})
                         : torch::empty({static_cast<int64_t>(plan.dst.get_size() / sizeof(float))});
    auto& engine = impl_->engine;
    memory src(plan.src, engine, x.data_ptr());
    memory wei(plan.weights, engine, weights.data_ptr());
    memory dst(plan.dst, engine, y.data_ptr());
    std::unordered_map<int, memory> args{{DNNL_ARG_SRC, src}, {DNNL_ARG_WEIGHTS, wei}, {DNNL_ARG_DST, dst}};
    torch::Tensor bc;
    if (b.defined()) {
      bc = b.contiguous();
      args.emplace(DNNL_ARG_BIAS, memory(memory::desc({dims[1]}, memory::data_type::f32, Tag::a), engine, bc.data_ptr()));
    }
    plan.primitive.execute(impl_->stream, args);
    if (!out_blocked) {
      auto plain = torch::empty({dims[0], dims[1], dims[2]});
      memory out(plan.plain, engine, plain.data_ptr());
      plan.to_plain.execute(impl_->stream, dst, out);
      y = plain;
    }
    impl_->stream.wait();
    return y;
  } catch (const dnnl::error& e) {
    throw InternalError(std::string("oneDNN convolution (layer ") + std::to_string(layer) + "): " + e.what());
  }
}

}  // namespace appl::policy
