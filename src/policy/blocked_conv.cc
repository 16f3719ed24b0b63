#include "appl/policy/blocked_conv.h"

#include <ATen/record_function.h>

#include <map>
#include <oneapi/dnnl/dnnl.hpp>
#include <string>
#include <tuple>
#include <unordered_map>

#include "appl/core/error.h"
#include "appl/policy/small_conv.h"

namespace appl::policy {
namespace {

constexpr int64_t kBlock = 16;
using dnnl::memory;
using Tag = memory::format_tag;
using Args = std::unordered_map<int, memory>;

memory::desc Desc(int64_t batch, int64_t channels, int64_t len, bool blocked) {
  return memory::desc({batch, channels, len}, memory::data_type::f32, blocked ? Tag::nCw16c : Tag::ncw);
}

// One convolution's shape, with the right padding that makes oneDNN's output length the
// one conv1d gives (less than the left padding where the stride skips the last positions).
struct Shape {
  int64_t batch, cin, cout, len, lout, k, stride, pad_l, pad_r;
  bool in_blocked, has_bias;

  Shape(const torch::Tensor& x, const torch::Tensor& w, bool bias, int s, int padding)
      : batch(x.size(0)), cin(x.dim() == 4 ? x.size(1) * kBlock : x.size(1)), cout(w.size(0)), len(x.size(2)),
        lout(0), k(w.size(2)), stride(s), pad_l(padding), pad_r(0), in_blocked(x.dim() == 4), has_bias(bias) {
    lout = (len + 2 * padding - k) / stride + 1;
    pad_r = (lout - 1) * stride + k - len - padding;
  }
  bool out_blocked() const { return cout % kBlock == 0; }
  memory::desc src() const { return Desc(batch, cin, len, in_blocked); }
  // The output blocked or, for a width that is not a multiple of 16, in whatever layout
  // oneDNN's fast kernels write (its plain-output kernels are the reference ones).
  memory::desc dst() const {
    return out_blocked() ? Desc(batch, cout, lout, true)
                         : memory::desc({batch, cout, lout}, memory::data_type::f32, Tag::any);
  }
  memory::desc weights_any() const { return memory::desc({cout, cin, k}, memory::data_type::f32, Tag::any); }
  memory::desc weights_plain() const { return memory::desc({cout, cin, k}, memory::data_type::f32, Tag::oiw); }
  memory::desc bias() const {
    return has_bias ? memory::desc({cout}, memory::data_type::f32, Tag::a) : memory::desc();
  }
};

dnnl::convolution_forward::primitive_desc Forward(const dnnl::engine& engine, const Shape& s, dnnl::prop_kind kind) {
  dnnl::convolution_forward::desc d(kind, dnnl::algorithm::convolution_direct, s.src(), s.weights_any(), s.bias(),
                                    s.dst(), {s.stride}, {s.pad_l}, {s.pad_r});
  return dnnl::convolution_forward::primitive_desc(d, engine);
}

// Backward-weights for the forward primitive `fwd`: the input and output gradient in the
// forward's layouts when the input is blocked, else in the primitive's choice.
dnnl::convolution_backward_weights::primitive_desc BackwardWeights(
    const dnnl::engine& engine, const Shape& s, const dnnl::convolution_forward::primitive_desc& fwd) {
  const auto any = [](int64_t b, int64_t c, int64_t l) {
    return memory::desc({b, c, l}, memory::data_type::f32, Tag::any);
  };
  const memory::desc src = s.in_blocked ? fwd.src_desc() : any(s.batch, s.cin, s.len);
  const memory::desc diff_dst = s.in_blocked ? fwd.dst_desc() : any(s.batch, s.cout, s.lout);
  dnnl::convolution_backward_weights::desc d(dnnl::algorithm::convolution_direct, src, s.weights_any(), s.bias(),
                                             diff_dst, {s.stride}, {s.pad_l}, {s.pad_r});
  return dnnl::convolution_backward_weights::primitive_desc(d, engine, fwd);
}

// A float tensor of a memory descriptor's size (oneDNN's layouts may pad).
torch::Tensor Buffer(const memory::desc& d) {
  return torch::empty({static_cast<int64_t>(d.get_size() / sizeof(float))}, torch::kFloat32);
}

// Our tensor for an output of dimensions (B, C, L): blocked or plain.
torch::Tensor OutputTensor(const memory::dims& dims, bool blocked) {
  return blocked ? torch::empty({dims[0], dims[1] / kBlock, dims[2], kBlock}) : torch::empty({dims[0], dims[1], dims[2]});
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

  // The primitives of one layer at one input shape.  A plain output (Cout not a multiple
  // of 16) is written in the primitive's own layout `dst` and converted to `plain` (and its
  // gradient back).
  struct Plan {
    dnnl::convolution_forward forward;
    memory::desc src, weights, dst, plain;
    dnnl::reorder to_plain, from_plain;
    // training only
    bool trainable = false;
    dnnl::convolution_backward_data backward_data;  // for a blocked input
    dnnl::convolution_backward_weights backward_weights;
    memory::desc backward_data_weights, diff_weights;
    // For a plain input, backward-weights reads the input and the output gradient in
    // layouts of its choosing (blocks of 8: its kernels for a plain input are the
    // reference ones).
    memory::desc backward_weights_src, backward_weights_diff_dst;
    dnnl::reorder to_backward_weights_src, to_backward_weights_diff_dst;
  };
  // Converted weights of one layer for one use (inference, training forward, backward).
  struct Weights {
    const void* impl = nullptr;  // the source tensor, by identity
    const void* data = nullptr;
    int64_t version = -1;
    torch::Tensor keep;          // holds the source's storage, so its address is not reused unseen
    memory::desc desc;
    torch::Tensor storage;
  };
  enum Use { kInference = 0, kTrainForward = 1, kTrainBackward = 2 };
  std::map<std::tuple<int, bool, int64_t, int64_t>, Plan> plans;  // (layer, training, batch, length)
  std::map<std::pair<int, int>, Weights> weights;                // (layer, use)

  // Batched rollouts shrink the batch as episodes finish, so a long evaluation meets many
  // shapes; past this many plans all are dropped (oneDNN's own primitive cache makes
  // recreating them cheap).
  static constexpr size_t kMaxPlans = 1024;

  const Plan& PlanFor(int layer, bool training, const Shape& s) {
    const auto key = std::make_tuple(layer, training, s.batch, s.len);
    auto it = plans.find(key);
    if (it != plans.end()) return it->second;
    if (plans.size() >= kMaxPlans) plans.clear();
    Plan p;
    const auto fwd = Forward(engine, s, training ? dnnl::prop_kind::forward_training : dnnl::prop_kind::forward_inference);
    p.forward = dnnl::convolution_forward(fwd);
    p.src = fwd.src_desc();
    p.weights = fwd.weights_desc();
    p.dst = fwd.dst_desc();
    if (!s.out_blocked()) {
      p.plain = Desc(s.batch, s.cout, s.lout, false);
      p.to_plain = dnnl::reorder(dnnl::reorder::primitive_desc(engine, p.dst, engine, p.plain));
      if (training) p.from_plain = dnnl::reorder(dnnl::reorder::primitive_desc(engine, p.plain, engine, p.dst));
    }
    if (training) {
      p.trainable = true;
      if (s.in_blocked) {
        dnnl::convolution_backward_data::desc d(dnnl::algorithm::convolution_direct, p.src, s.weights_any(), p.dst,
                                                {s.stride}, {s.pad_l}, {s.pad_r});
        dnnl::convolution_backward_data::primitive_desc pd(d, engine, fwd);
        p.backward_data = dnnl::convolution_backward_data(pd);
        p.backward_data_weights = pd.weights_desc();
      }
      const auto pd = BackwardWeights(engine, s, fwd);
      p.backward_weights = dnnl::convolution_backward_weights(pd);
      p.diff_weights = pd.diff_weights_desc();
      p.backward_weights_src = pd.src_desc();
      p.backward_weights_diff_dst = pd.diff_dst_desc();
      if (p.backward_weights_src != p.src)
        p.to_backward_weights_src =
            dnnl::reorder(dnnl::reorder::primitive_desc(engine, p.src, engine, p.backward_weights_src));
      if (p.backward_weights_diff_dst != p.dst)
        p.to_backward_weights_diff_dst =
            dnnl::reorder(dnnl::reorder::primitive_desc(engine, p.dst, engine, p.backward_weights_diff_dst));
    }
    return plans.emplace(key, std::move(p)).first->second;
  }

  const torch::Tensor& WeightsFor(int layer, Use use, const torch::Tensor& w, const memory::desc& desc) {
    auto& c = weights[{layer, static_cast<int>(use)}];
    const int64_t version = TensorVersion(w);
    if (c.impl == w.unsafeGetTensorImpl() && c.data == w.data_ptr() && c.version == version && c.desc == desc)
      return c.storage;
    torch::NoGradGuard no_grad;
    const auto plain = w.detach().contiguous();
    c.storage = Buffer(desc);
    const memory::desc from({plain.size(0), plain.size(1), plain.size(2)}, memory::data_type::f32, Tag::oiw);
    memory src(from, engine, plain.data_ptr());
    memory dst(desc, engine, c.storage.data_ptr());
    dnnl::reorder(src, dst).execute(stream, src, dst);
    stream.wait();
    c.impl = w.unsafeGetTensorImpl();
    c.data = w.data_ptr();
    c.version = version;
    c.keep = w.detach();
    c.desc = desc;
    return c.storage;
  }

  // The forward pass of `plan` on x; the result in our layout.
  torch::Tensor RunForward(const Plan& plan, Use use, int layer, const torch::Tensor& x, const torch::Tensor& w,
                           const torch::Tensor& b) {
    const auto& wt = WeightsFor(layer, use, w, plan.weights);
    const auto dims = plan.dst.dims();
    const bool out_blocked = dims[1] % kBlock == 0;
    auto y = out_blocked ? OutputTensor(dims, true) : Buffer(plan.dst);
    memory dst(plan.dst, engine, y.data_ptr());
    Args args{{DNNL_ARG_SRC, memory(plan.src, engine, x.data_ptr())},
              {DNNL_ARG_WEIGHTS, memory(plan.weights, engine, wt.data_ptr())},
              {DNNL_ARG_DST, dst}};
    torch::Tensor bc;
    if (b.defined()) {
      bc = b.detach().contiguous();
      args.emplace(DNNL_ARG_BIAS, memory(memory::desc({dims[1]}, memory::data_type::f32, Tag::a), engine, bc.data_ptr()));
    }
    plan.forward.execute(stream, args);
    if (!out_blocked) {
      auto plain = OutputTensor(dims, false);
      memory out(plan.plain, engine, plain.data_ptr());
      plan.to_plain.execute(stream, dst, out);
      y = plain;
    }
    stream.wait();
    return y;
  }
};

namespace {

// The trainable convolution: forward through oneDNN's training primitive, backward through
// its backward-data (input gradient, for a blocked input) and backward-weights primitives.
class BlockedConvFunction : public torch::autograd::Function<BlockedConvFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x, const torch::Tensor& w,
                               const torch::Tensor& b, BlockedConvs::Impl* impl, int64_t layer, int64_t stride,
                               int64_t padding) {
    const Shape s(x, w, b.defined(), static_cast<int>(stride), static_cast<int>(padding));
    const auto& plan = impl->PlanFor(static_cast<int>(layer), true, s);
    auto y = impl->RunForward(plan, BlockedConvs::Impl::kTrainForward, static_cast<int>(layer), x, w, b);
    ctx->save_for_backward({x, w, b});
    ctx->saved_data["impl"] = reinterpret_cast<int64_t>(impl);
    ctx->saved_data["layer"] = layer;
    ctx->saved_data["stride"] = stride;
    ctx->saved_data["padding"] = padding;
    return y;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    RECORD_FUNCTION("appl::blocked_conv1d_backward", std::vector<c10::IValue>());
    auto* impl = reinterpret_cast<BlockedConvs::Impl*>(ctx->saved_data["impl"].toInt());
    const int layer = static_cast<int>(ctx->saved_data["layer"].toInt());
    const auto saved = ctx->get_saved_variables();
    const auto& x = saved[0];
    const auto& w = saved[1];
    const auto& b = saved[2];
    const Shape s(x, w, b.defined(), static_cast<int>(ctx->saved_data["stride"].toInt()),
                  static_cast<int>(ctx->saved_data["padding"].toInt()));
    const auto& plan = impl->PlanFor(layer, true, s);
    auto& engine = impl->engine;
    auto& stream = impl->stream;
    const auto gy = grads[0].contiguous();
    // The output gradient in the primitive's layout.
    torch::Tensor gy_native = gy;
    if (!s.out_blocked()) {
      gy_native = Buffer(plan.dst);
      memory from(plan.plain, engine, gy.data_ptr());
      memory to(plan.dst, engine, gy_native.data_ptr());
      plan.from_plain.execute(stream, from, to);
    }
    memory diff_dst(plan.dst, engine, gy_native.data_ptr());
    torch::Tensor gx;
    if (ctx->needs_input_grad(0)) {
      APPL_DEMAND(s.in_blocked, "BlockedConvs: an input gradient needs a blocked input (layer ", layer, ")");
      const auto& wt = impl->WeightsFor(layer, BlockedConvs::Impl::kTrainBackward, w, plan.backward_data_weights);
      gx = torch::empty_like(x);
      plan.backward_data.execute(stream, {{DNNL_ARG_DIFF_DST, diff_dst},
                                          {DNNL_ARG_WEIGHTS, memory(plan.backward_data_weights, engine, wt.data_ptr())},
                                          {DNNL_ARG_DIFF_SRC, memory(plan.src, engine, gx.data_ptr())}});
    }
    torch::Tensor gw, gb;
    if (ctx->needs_input_grad(1) || (b.defined() && ctx->needs_input_grad(2))) {
      auto gw_native = Buffer(plan.diff_weights);
      memory diff_w(plan.diff_weights, engine, gw_native.data_ptr());
      memory src(plan.src, engine, x.data_ptr());
      torch::Tensor x_native;
      if (plan.backward_weights_src != plan.src) {
        x_native = Buffer(plan.backward_weights_src);
        memory converted(plan.backward_weights_src, engine, x_native.data_ptr());
        plan.to_backward_weights_src.execute(stream, src, converted);
        src = converted;
      }
      memory bw_diff_dst = diff_dst;
      torch::Tensor gy_bw;
      if (plan.backward_weights_diff_dst != plan.dst) {
        gy_bw = Buffer(plan.backward_weights_diff_dst);
        bw_diff_dst = memory(plan.backward_weights_diff_dst, engine, gy_bw.data_ptr());
        plan.to_backward_weights_diff_dst.execute(stream, diff_dst, bw_diff_dst);
      }
      Args args{{DNNL_ARG_SRC, src}, {DNNL_ARG_DIFF_DST, bw_diff_dst}, {DNNL_ARG_DIFF_WEIGHTS, diff_w}};
      if (b.defined()) {
        gb = torch::empty({s.cout});
        args.emplace(DNNL_ARG_DIFF_BIAS, memory(s.bias(), engine, gb.data_ptr()));
      }
      plan.backward_weights.execute(stream, args);
      gw = torch::empty({s.cout, s.cin, s.k});
      memory plain_w(s.weights_plain(), engine, gw.data_ptr());
      dnnl::reorder(diff_w, plain_w).execute(stream, diff_w, plain_w);
    }
    stream.wait();
    return {gx, gw, gb, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

BlockedConvs::BlockedConvs() : impl_(std::make_unique<Impl>()) {}
BlockedConvs::~BlockedConvs() = default;

bool BlockedConvs::Supported() {
  static const bool supported = [] {
    try {
      dnnl::engine engine(dnnl::engine::kind::cpu, 0);
      // (in channels, out channels, kernel) of the first, a middle and the last layer,
      // for inference and for training (forward and both backward passes).
      const int64_t shapes[][3] = {{4, 64, 5}, {64, 64, 5}, {64, 4, 1}};
      auto fast = [](const char* impl) { return std::string(impl).rfind("ref", 0) != 0; };
      for (const auto& sh : shapes) {
        const auto x = sh[0] % kBlock == 0 ? torch::empty({8, sh[0] / kBlock, 16, kBlock}) : torch::empty({8, sh[0], 16});
        const Shape s(x, torch::empty({sh[1], sh[0], sh[2]}), true, 1, static_cast<int>(sh[2] / 2));
        if (!fast(Forward(engine, s, dnnl::prop_kind::forward_inference).impl_info_str())) return false;
        const auto fwd = Forward(engine, s, dnnl::prop_kind::forward_training);
        if (!fast(fwd.impl_info_str())) return false;
        if (!fast(BackwardWeights(engine, s, fwd).impl_info_str())) return false;
        if (s.in_blocked) {
          dnnl::convolution_backward_data::desc bd(dnnl::algorithm::convolution_direct, fwd.src_desc(),
                                                   s.weights_any(), fwd.dst_desc(), {1}, {s.pad_l}, {s.pad_r});
          if (!fast(dnnl::convolution_backward_data::primitive_desc(bd, engine, fwd).impl_info_str())) return false;
        }
      }
      return true;
    } catch (const dnnl::error&) {
      return false;
    }
  }();
  return supported;
}

torch::Tensor BlockedConvs::Run(int layer, const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                                int stride, int padding) {
  APPL_DEMAND((x.dim() == 4 && x.size(3) == kBlock) || (x.dim() == 3 && x.size(1) % kBlock != 0),
              "BlockedConvs: input of shape ", x.sizes());
  APPL_DEMAND(x.is_contiguous() && x.scalar_type() == torch::kFloat32 && w.dim() == 3);
  const Shape s(x, w, b.defined(), stride, padding);
  APPL_DEMAND(w.size(1) == s.cin, "BlockedConvs: layer ", layer, " has ", w.size(1), " input channels; x has ", s.cin);
  try {
    const bool grad = torch::GradMode::is_enabled() &&
                      (x.requires_grad() || w.requires_grad() || (b.defined() && b.requires_grad()));
    if (grad) {
      RECORD_FUNCTION("appl::blocked_conv1d_train", std::vector<c10::IValue>());
      return BlockedConvFunction::apply(x, w, b, impl_.get(), static_cast<int64_t>(layer), static_cast<int64_t>(stride),
                                        static_cast<int64_t>(padding));
    }
    RECORD_FUNCTION("appl::blocked_conv1d", std::vector<c10::IValue>());
    return impl_->RunForward(impl_->PlanFor(layer, false, s), Impl::kInference, layer, x, w, b);
  } catch (const dnnl::error& e) {
    throw InternalError(std::string("oneDNN convolution (layer ") + std::to_string(layer) + "): " + e.what());
  }
}

}  // namespace appl::policy
