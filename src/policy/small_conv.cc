#include "appl/policy/small_conv.h"

#include <ATen/Parallel.h>
#include <ATen/record_function.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "appl/core/error.h"

namespace appl::policy {
namespace {

constexpr int kMaxColumns = 64;  // B·L_out
constexpr int kBlock = 32;       // output channels per panel
constexpr int kTile = 8;         // columns per register tile

// acc[n][c] = bias[c] + Σ_j panel[j][c]·cols[j][n0 + n] for one panel of kBlock output
// channels and NT columns.  The bounds are compile-time constants, so the NT × kBlock
// accumulators (at most 16 AVX-512 registers) stay in registers and the panel, which is
// contiguous, is streamed once from start to end.
template <int NT>
__attribute__((always_inline)) inline void PanelTile(const float* panel, const float* cols, const float* bias,
                                                     float* y, int k_total, int n_cols, int n0, int nc) {
  float acc[NT][kBlock];
  for (int n = 0; n < NT; ++n)
    for (int c = 0; c < kBlock; ++c) acc[n][c] = bias[c];
  for (int j = 0; j < k_total; ++j) {
    const float* w = panel + static_cast<size_t>(j) * kBlock;
    const float* xj = cols + static_cast<size_t>(j) * n_cols + n0;
    for (int n = 0; n < NT; ++n) {
      const float xv = xj[n];
      for (int c = 0; c < kBlock; ++c) acc[n][c] += w[c] * xv;
    }
  }
  for (int n = 0; n < NT; ++n)
    for (int c = 0; c < nc; ++c) y[static_cast<size_t>(c) * n_cols + n0 + n] = acc[n][c];
}

// y[co][n] = bias[co] + Σ_j W[co][j]·cols[j][n] for the panels [panel_begin, panel_end) of
// the packed weight.  The weight is read once per tile of kTile columns: once in all for
// the layers it is used on (at most 8 columns).
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void GemmSmallN(const float* panels, const float* cols, const float* bias, float* y, int k_total,
                int cout, int n_cols, int panel_begin, int panel_end) {
  for (int pi = panel_begin; pi < panel_end; ++pi) {
    const float* panel = panels + static_cast<size_t>(pi) * k_total * kBlock;
    const int co0 = pi * kBlock, nc = std::min(kBlock, cout - co0);
    float* yb = y + static_cast<size_t>(co0) * n_cols;
    const float* bb = bias + co0;
    for (int n0 = 0; n0 < n_cols; n0 += kTile) {
      switch (std::min(kTile, n_cols - n0)) {
        case 8: PanelTile<8>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        case 7: PanelTile<7>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        case 6: PanelTile<6>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        case 5: PanelTile<5>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        case 4: PanelTile<4>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        case 3: PanelTile<3>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        case 2: PanelTile<2>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
        default: PanelTile<1>(panel, cols, bb, yb, k_total, n_cols, n0, nc); break;
      }
    }
  }
}

}  // namespace

int64_t TensorVersion(const torch::Tensor& t) {
  return !t.defined() || t.is_inference() ? 0 : t.unsafeGetTensorImpl()->version_counter().current_version();
}

void PackConv(const torch::Tensor& w, const torch::Tensor& b, PackedConv& packed) {
  // Inference tensors carry no version counter; they are only packed into caches that
  // live as long as the tensors themselves (PreparedCondition), so their address suffices.
  const int64_t version = TensorVersion(w) + TensorVersion(b);
  if (packed.source == w.data_ptr() && packed.version == version) return;
  torch::NoGradGuard no_grad;
  packed.cout = static_cast<int>(w.size(0));
  packed.cin = static_cast<int>(w.size(1));
  packed.kernel = static_cast<int>(w.size(2));
  // (Cout, Cin, K) -> panels of kBlock output channels, each (Cin·K, kBlock) and contiguous;
  // the last panel and the bias are zero-padded to whole panels.
  const int64_t panels = (packed.cout + kBlock - 1) / kBlock, padded = panels * kBlock;
  const int64_t k_total = static_cast<int64_t>(packed.cin) * packed.kernel;
  auto wp = torch::zeros({padded, k_total});
  wp.narrow(0, 0, packed.cout).copy_(w.reshape({packed.cout, k_total}));
  packed.wt = wp.view({panels, kBlock, k_total}).permute({0, 2, 1}).contiguous();
  packed.bias = torch::zeros({padded});
  if (b.defined()) packed.bias.narrow(0, 0, packed.cout).copy_(b);
  packed.source = w.data_ptr();
  packed.version = version;
}

torch::Tensor SmallBatchConv1d(const torch::Tensor& x, const PackedConv& p, int stride, int padding) {
  RECORD_FUNCTION("appl::small_batch_conv1d", std::vector<c10::IValue>());
  const int64_t batch = x.size(0), len = x.size(2);
  APPL_DEMAND(x.size(1) == p.cin && x.scalar_type() == torch::kFloat32);
  const int64_t lout = (len + 2 * padding - p.kernel) / stride + 1;
  const int n_cols = static_cast<int>(batch * lout);
  APPL_DEMAND(n_cols <= kMaxColumns, "small-batch conv with ", n_cols, " columns");
  const int k_total = p.cin * p.kernel;
  // im2col: cols[(ci·K + kk)][b·L_out + lo] = x[b][ci][lo·stride + kk − padding] (0 outside)
  std::vector<float> cols(static_cast<size_t>(k_total) * n_cols, 0.0f);
  const auto xc = x.contiguous();
  const float* xp = xc.data_ptr<float>();
  for (int64_t b = 0; b < batch; ++b)
    for (int ci = 0; ci < p.cin; ++ci)
      for (int kk = 0; kk < p.kernel; ++kk) {
        float* row = &cols[static_cast<size_t>(ci * p.kernel + kk) * n_cols + b * lout];
        const float* src = xp + (b * p.cin + ci) * len;
        for (int64_t lo = 0; lo < lout; ++lo) {
          const int64_t t = lo * stride + kk - padding;
          if (t >= 0 && t < len) row[lo] = src[t];
        }
      }
  auto y = torch::empty({p.cout, n_cols}, torch::kFloat32);
  float* yp = y.data_ptr<float>();
  const float* wt = p.wt.data_ptr<float>();
  const float* bias = p.bias.data_ptr<float>();
  const int panels = (p.cout + kBlock - 1) / kBlock;
  at::parallel_for(0, panels, 1, [&](int64_t begin, int64_t end) {
    GemmSmallN(wt, cols.data(), bias, yp, k_total, p.cout, n_cols, static_cast<int>(begin),
               static_cast<int>(end));
  });
  return y.view({p.cout, batch, lout}).permute({1, 0, 2}).contiguous();
}

bool UseSmallBatchConv(const torch::Tensor& x, const torch::Tensor& weight) {
  // The kernel wins where reading the weight dominates: few columns (B·L ≤ 16) and a
  // weight of at least 16 KB; elsewhere LibTorch's kernels are as fast or faster.
  constexpr int64_t kSmallColumns = 16;
  constexpr int64_t kSmallMinWeightBytes = 16 * 1024;
  return !torch::GradMode::is_enabled() && x.size(0) * x.size(2) <= kSmallColumns &&
         weight.numel() * 4 >= kSmallMinWeightBytes;
}

torch::Tensor Conv1dAuto(torch::nn::Conv1d& conv, PackedConv& cache, const torch::Tensor& x) {
  const auto& opt = conv->options;
  if (!UseSmallBatchConv(x, conv->weight) || opt.groups() != 1 || (*opt.dilation())[0] != 1 ||
      !c10::holds_alternative<torch::ExpandingArray<1>>(opt.padding())) {
    return conv(x);
  }
  PackConv(conv->weight, conv->bias, cache);
  const int pad = static_cast<int>((*c10::get<torch::ExpandingArray<1>>(opt.padding()))[0]);
  return SmallBatchConv1d(x, cache, static_cast<int>((*opt.stride())[0]), pad);
}

namespace {

// exp(x) for x ≤ 20 (the clamp of Mish), vectorizable: 2^n·p(r) with n = round(x·log2 e),
// r = x − n·ln 2 (in two parts) and a degree-6 polynomial; about 1 ulp from expf.
inline float ExpUpTo20(float x) {
  x = std::max(x, -87.0f);
  const float n = std::floor(x * 1.44269504f + 0.5f);
  const float r = (x - n * 0.693359375f) - n * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return p * scale;
}

// Mean and variance of src[0..n) by two passes over 16 independent partial sums (so the
// loops vectorize; one running sum would be a chain of dependent additions).
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void MeanVar(const float* src, int64_t n, float* mean, float* var) {
  constexpr int kLanes = 16;
  float acc[kLanes] = {};
  const int64_t whole = n - n % kLanes;
  for (int64_t i = 0; i < whole; i += kLanes)
    for (int j = 0; j < kLanes; ++j) acc[j] += src[i + j];
  double sum = 0;
  for (int j = 0; j < kLanes; ++j) sum += acc[j];
  for (int64_t i = whole; i < n; ++i) sum += src[i];
  const float m = static_cast<float>(sum / n);
  float sq[kLanes] = {};
  for (int64_t i = 0; i < whole; i += kLanes)
    for (int j = 0; j < kLanes; ++j) {
      const float d = src[i + j] - m;
      sq[j] += d * d;
    }
  double total = 0;
  for (int j = 0; j < kLanes; ++j) total += sq[j];
  for (int64_t i = whole; i < n; ++i) total += static_cast<double>(src[i] - m) * (src[i] - m);
  *mean = m;
  *var = static_cast<float>(total / n);
}

// v[i] = mish(v[i]) in place over a contiguous span.
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void MishInPlace(float* v, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const float e = ExpUpTo20(std::min(v[i], 20.0f));
    const float m = e * (e + 2.0f);
    v[i] = v[i] * m / (m + 2.0f);
  }
}

// dst[r·LEN + l] = src[r·LEN + l]·scale[r] + shift[r] (+ res[r·LEN + l]) for `rows` rows
// of a compile-time length (so the loop over rows vectorizes; src may be dst).
template <int LEN>
__attribute__((always_inline)) inline void AffineRowsOf(const float* src, float* dst, int64_t rows, const float* scale,
                                                        const float* shift, const float* res) {
  if (res) {
    for (int64_t r = 0; r < rows; ++r)
      for (int l = 0; l < LEN; ++l) dst[r * LEN + l] = src[r * LEN + l] * scale[r] + shift[r] + res[r * LEN + l];
  } else {
    for (int64_t r = 0; r < rows; ++r)
      for (int l = 0; l < LEN; ++l) dst[r * LEN + l] = src[r * LEN + l] * scale[r] + shift[r];
  }
}

__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void AffineRows(const float* src, float* dst, int64_t rows, int64_t len, const float* scale, const float* shift,
                const float* res) {
  switch (len) {
    case 4: AffineRowsOf<4>(src, dst, rows, scale, shift, res); return;
    case 8: AffineRowsOf<8>(src, dst, rows, scale, shift, res); return;
    case 16: AffineRowsOf<16>(src, dst, rows, scale, shift, res); return;
    case 32: AffineRowsOf<32>(src, dst, rows, scale, shift, res); return;
    default:
      for (int64_t r = 0; r < rows; ++r)
        for (int64_t l = 0; l < len; ++l)
          dst[r * len + l] = src[r * len + l] * scale[r] + shift[r] + (res ? res[r * len + l] : 0.0f);
  }
}

// The forward pass of GroupNormMish on contiguous tensors; when `mean_out` and `rstd_out`
// are given, also the per-(sample, group) statistics ((B, G) each) for the backward pass.
torch::Tensor GroupNormMishForward(const torch::Tensor& xc, const torch::Tensor& gamma, const torch::Tensor& beta,
                                   int groups, double eps, const torch::Tensor& film, bool film_scale,
                                   const torch::Tensor& residual, float* mean_out, float* rstd_out) {
  const int64_t batch = xc.size(0), channels = xc.size(1), len = xc.size(2);
  APPL_DEMAND(channels % groups == 0 && xc.scalar_type() == torch::kFloat32);
  const auto& fc = film;
  const auto& rc = residual;
  APPL_DEMAND(!fc.defined() || (fc.size(0) == batch && fc.size(1) == (film_scale ? 2 : 1) * channels));
  APPL_DEMAND(!rc.defined() || rc.sizes() == xc.sizes());
  auto y = torch::empty_like(xc);
  const float* xp = xc.data_ptr<float>();
  float* yp = y.data_ptr<float>();
  const float* g = gamma.data_ptr<float>();
  const float* b = beta.data_ptr<float>();
  const float* fp = fc.defined() ? fc.data_ptr<float>() : nullptr;
  const float* rp = rc.defined() ? rc.data_ptr<float>() : nullptr;
  const int64_t film_dim = fc.defined() ? fc.size(1) : 0;
  const int64_t per_group = channels / groups;
  const int64_t n = per_group * len, sample = channels * len;
  // One sample at a time (all its groups): the per-row and element-wise steps then run over
  // the whole sample, (C, L) contiguous, instead of one short group span per call.
  at::parallel_for(0, batch, 1, [&](int64_t begin, int64_t end) {
    std::vector<float> coef(4 * static_cast<size_t>(channels));
    float* scale = coef.data();
    float* shift = scale + channels;
    float* fs = shift + channels;
    float* fb = fs + channels;
    for (int64_t bi = begin; bi < end; ++bi) {
      const float* src = xp + bi * sample;
      float* dst = yp + bi * sample;
      for (int64_t gi = 0; gi < groups; ++gi) {
        float mean = 0, var = 0;
        MeanVar(src + gi * n, n, &mean, &var);
        const float rstd = static_cast<float>(1.0 / std::sqrt(static_cast<double>(var) + eps));
        if (mean_out) {
          mean_out[bi * groups + gi] = mean;
          rstd_out[bi * groups + gi] = rstd;
        }
        for (int64_t ch = gi * per_group; ch < (gi + 1) * per_group; ++ch) {
          scale[ch] = g[ch] * rstd;
          shift[ch] = b[ch] - mean * scale[ch];
        }
      }
      // Normalize and scale per channel row, Mish over the sample, then FiLM and the
      // residual per row.
      AffineRows(src, dst, channels, len, scale, shift, nullptr);
      MishInPlace(dst, sample);
      if (fp || rp) {
        const float* f = fp ? fp + bi * film_dim : nullptr;
        for (int64_t ch = 0; ch < channels; ++ch) {
          fs[ch] = f && film_scale ? f[ch] : 1.0f;
          fb[ch] = f ? (film_scale ? f[channels + ch] : f[ch]) : 0.0f;
        }
        AffineRows(dst, dst, channels, len, fs, fb, rp ? rp + bi * sample : nullptr);
      }
    }
  });
  return y;
}

// One (sample, group) span of n = (C/G)·L contiguous values, backward: from x, the
// statistics and the per-element γ, β and FiLM scale (expanded per channel row), computes
// the normalized input xh, the gradient at Mish's input gv, gv·xh (for γ's gradient) and
// gy·Mish(v) (for the FiLM scale's gradient).  Mish'(v) = t + v·(1 − t²)·σ(v) with t = tanh(softplus(v)); both t
// and σ come from the one exponential e = exp(min(v, 20)) and one reciprocal.
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void MishBackwardSpan(const float* __restrict x, const float* __restrict gy, const float* __restrict gam,
                      const float* __restrict bet, const float* __restrict fsc, float mean, float rstd,
                      int64_t n, float* __restrict xh, float* __restrict gv, float* __restrict gyu,
                      float* __restrict gvxh) {
  for (int64_t i = 0; i < n; ++i) {
    const float h = (x[i] - mean) * rstd;
    const float v = gam[i] * h + bet[i];
    const float e = ExpUpTo20(v < 20.0f ? v : 20.0f);
    const float m = e * (e + 2.0f);
    const float r = 1.0f / (m + 2.0f);
    const float t = m * r;
    // t + v·(1 − t²)·σ(v) with 1 − t² = 4(e + 1)²·r² and σ = e/(e + 1): one division.
    const float d = gy[i] * fsc[i] * (m + 4.0f * v * e * (e + 1.0f) * r) * r;
    xh[i] = h;
    gyu[i] = gy[i] * v * t;
    gv[i] = d;
    gvxh[i] = d * h;
  }
}

// out[r] = Σ_l a[r·LEN + l], in order, for `rows` rows of a compile-time length: the loop
// over rows vectorizes (grouped loads), which it cannot for a run-time length.
template <int LEN>
__attribute__((always_inline)) inline void RowSumsOf(const float* __restrict a, int64_t rows, float* __restrict out) {
  for (int64_t r = 0; r < rows; ++r) {
    float s = 0;
    for (int l = 0; l < LEN; ++l) s += a[r * LEN + l];
    out[r] = s;
  }
}

__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void RowSums(const float* a, int64_t rows, int64_t len, float* out) {
  switch (len) {
    case 4: RowSumsOf<4>(a, rows, out); return;
    case 8: RowSumsOf<8>(a, rows, out); return;
    case 16: RowSumsOf<16>(a, rows, out); return;
    case 32: RowSumsOf<32>(a, rows, out); return;
    default:
      for (int64_t r = 0; r < rows; ++r) {
        float s = 0;
        for (int64_t l = 0; l < len; ++l) s += a[r * len + l];
        out[r] = s;
      }
  }
}

// gx[i] = rstd·(gv·γ − mean(gv·γ) − xh·mean(gv·γ·xh)) over one span: GroupNorm's backward
// to its input (the means over the span, by 16 partial sums).
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void GroupNormInputGradSpan(const float* __restrict gv, const float* __restrict gam, const float* __restrict xh,
                            float rstd, int64_t n, float* __restrict gx) {
  constexpr int kLanes = 16;
  float s1[kLanes] = {}, s2[kLanes] = {};
  const int64_t whole = n - n % kLanes;
  for (int64_t i = 0; i < whole; i += kLanes)
    for (int j = 0; j < kLanes; ++j) {
      const float d = gv[i + j] * gam[i + j];
      s1[j] += d;
      s2[j] += d * xh[i + j];
    }
  double t1 = 0, t2 = 0;
  for (int j = 0; j < kLanes; ++j) {
    t1 += s1[j];
    t2 += s2[j];
  }
  for (int64_t i = whole; i < n; ++i) {
    t1 += gv[i] * gam[i];
    t2 += static_cast<double>(gv[i]) * gam[i] * xh[i];
  }
  const float m1 = static_cast<float>(t1 / n), m2 = static_cast<float>(t2 / n);
  for (int64_t i = 0; i < n; ++i) gx[i] = rstd * (gv[i] * gam[i] - m1 - xh[i] * m2);
}

// What a fused norm's backward pass reads, saved by its forward pass.
struct NormSaved {
  torch::Tensor x, gamma, beta, film, mean, rstd;  // mean and rstd: (B, G)
  int64_t groups;
  bool film_scale;
};

// The gradients a fused norm's backward pass computes: the input's, and per sample those of
// γ, β and the FiLM scale and shift ((B, C) each; the batch sums are taken after).
struct NormGrads {
  torch::Tensor gx, dgamma_part, dbeta_part, dscale, dshift;

  // Uninitialized gradients for an input like x, `channels` wide.
  static NormGrads For(const torch::Tensor& x, int64_t channels) {
    const int64_t batch = x.size(0);
    return {torch::empty_like(x), torch::empty({batch, channels}), torch::empty({batch, channels}),
            torch::empty({batch, channels}), torch::empty({batch, channels})};
  }
};

// GroupNormMish's backward pass: the input gradient and the per-sample parts of the others.
NormGrads PlainNormBackward(const NormSaved& saved, const torch::Tensor& gy) {
  RECORD_FUNCTION("appl::group_norm_mish_backward", std::vector<c10::IValue>());
  const auto& x = saved.x;
  const auto& gamma = saved.gamma;
  const auto& beta = saved.beta;
  const auto& film = saved.film;
  const auto& mean = saved.mean;
  const auto& rstd = saved.rstd;
  const int64_t groups = saved.groups;
  const bool film_scale = saved.film_scale;
  const int64_t batch = x.size(0), channels = x.size(1), len = x.size(2);
  const int64_t per_group = channels / groups, n = per_group * len;
  // dscale = Σ_l gy·Mish(v) and dshift = Σ_l gy are FiLM's gradients.
  NormGrads out = NormGrads::For(x, channels);
  // γ and β expanded along the length once (the same for every sample).  Per sample: the
  // gradient at Mish's input (per group span, which has its own statistics), then per
  // channel the sums over the length (of gy·Mish(v) and gy for FiLM, of gv·xh and gv for γ
  // and β), then the input gradient per group span.  γ's and β's per-sample sums are added
  // over the batch afterwards.
  auto gam_full = torch::empty({channels * len}), bet_full = torch::empty({channels * len});
  {
    const float* g = gamma.data_ptr<float>();
    const float* b = beta.data_ptr<float>();
    float* gf = gam_full.data_ptr<float>();
    float* bf = bet_full.data_ptr<float>();
    for (int64_t c = 0; c < channels; ++c)
      for (int64_t l = 0; l < len; ++l) {
        gf[c * len + l] = g[c];
        bf[c * len + l] = b[c];
      }
  }
  const int64_t film_dim = film.defined() ? film.size(1) : 0;
  const float* xp = x.data_ptr<float>();
  const float* gyp = gy.data_ptr<float>();
  const float* gam = gam_full.data_ptr<float>();
  const float* bet = bet_full.data_ptr<float>();
  const float* fp = film.defined() && film_scale ? film.data_ptr<float>() : nullptr;
  const float* mp = mean.data_ptr<float>();
  const float* rp = rstd.data_ptr<float>();
  float* gxp = out.gx.data_ptr<float>();
  float* dgp = out.dgamma_part.data_ptr<float>();
  float* dbp = out.dbeta_part.data_ptr<float>();
  float* dsp = out.dscale.data_ptr<float>();
  float* dhp = out.dshift.data_ptr<float>();
  const int64_t sample = channels * len;
  at::parallel_for(0, batch, 1, [&](int64_t begin, int64_t end) {
    std::vector<float> buf(5 * static_cast<size_t>(sample));
    float* fsc = buf.data();  // the FiLM scale along the sample
    float* xh = fsc + sample;
    float* gv = xh + sample;
    float* gyu = gv + sample;
    float* gvxh = gyu + sample;
    std::fill(fsc, fsc + sample, 1.0f);
    for (int64_t bi = begin; bi < end; ++bi) {
      const int64_t offset = bi * sample, row0 = bi * channels;
      if (fp) {
        const float* f = fp + bi * film_dim;
        for (int64_t c = 0; c < channels; ++c)
          for (int64_t l = 0; l < len; ++l) fsc[c * len + l] = f[c];
      }
      for (int64_t gi = 0; gi < groups; ++gi) {
        const int64_t at = gi * n, bg = bi * groups + gi;
        MishBackwardSpan(xp + offset + at, gyp + offset + at, gam + at, bet + at, fsc + at, mp[bg], rp[bg], n,
                         xh + at, gv + at, gyu + at, gvxh + at);
      }
      RowSums(gyu, channels, len, dsp + row0);
      RowSums(gyp + offset, channels, len, dhp + row0);
      RowSums(gvxh, channels, len, dgp + row0);
      RowSums(gv, channels, len, dbp + row0);
      for (int64_t gi = 0; gi < groups; ++gi) {
        const int64_t at = gi * n;
        GroupNormInputGradSpan(gv + at, gam + at, xh + at, rp[bi * groups + gi], n, gxp + offset + at);
      }
    }
  });
  return out;
}

// The blocked layout's rows: 16 channels of one position, contiguous.
constexpr int kLanes16 = 16;

// sum[j] = Σ_r src[r·16 + j] over `rows` rows of 16 (one channel block's positions).
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void BlockChannelSums(const float* __restrict src, int64_t rows, float* __restrict sum) {
  float s[kLanes16] = {};
  for (int64_t r = 0; r < rows; ++r)
    for (int j = 0; j < kLanes16; ++j) s[j] += src[r * kLanes16 + j];
  for (int j = 0; j < kLanes16; ++j) sum[j] = s[j];
}

// sq[j] = Σ_r (src[r·16 + j] − center[j])² over `rows` rows of 16.
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void BlockChannelDeviations(const float* __restrict src, int64_t rows, const float* __restrict center,
                            float* __restrict sq) {
  float q[kLanes16] = {};
  for (int64_t r = 0; r < rows; ++r)
    for (int j = 0; j < kLanes16; ++j) {
      const float d = src[r * kLanes16 + j] - center[j];
      q[j] += d * d;
    }
  for (int j = 0; j < kLanes16; ++j) sq[j] = q[j];
}

// dst = mish(src·scale + shift)·fs + fb (+ res) over `rows` rows of 16 channels, with
// per-channel (per-lane) coefficients.
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void BlockNormMish(const float* __restrict src, float* __restrict dst, const float* __restrict res, int64_t rows,
                   const float* __restrict scale, const float* __restrict shift, const float* __restrict fs,
                   const float* __restrict fb) {
  for (int64_t r = 0; r < rows; ++r)
    for (int j = 0; j < kLanes16; ++j) {
      const float v = src[r * kLanes16 + j] * scale[j] + shift[j];
      const float e = ExpUpTo20(std::min(v, 20.0f));
      const float m = e * (e + 2.0f);
      const float y = v * m / (m + 2.0f) * fs[j] + fb[j];
      dst[r * kLanes16 + j] = res ? y + res[r * kLanes16 + j] : y;
    }
}

// GroupNormMishBlocked's forward pass; when `mean_out` and `rstd_out` are given, also the
// per-(sample, group) statistics ((B, G) each) for the backward pass.
torch::Tensor GroupNormMishBlockedForward(const torch::Tensor& x, const torch::Tensor& gamma, const torch::Tensor& beta,
                                          int groups, double eps, const torch::Tensor& film, bool film_scale,
                                          const torch::Tensor& residual, float* mean_out, float* rstd_out) {
  APPL_DEMAND(x.dim() == 4 && x.size(3) == kLanes16 && x.is_contiguous() && x.scalar_type() == torch::kFloat32,
              "GroupNormMishBlocked: x must be a contiguous (B, C/16, L, 16) float tensor");
  const int64_t batch = x.size(0), blocks = x.size(1), len = x.size(2), channels = blocks * kLanes16;
  APPL_DEMAND(channels % groups == 0 && gamma.numel() == channels && beta.numel() == channels);
  APPL_DEMAND(!film.defined() || (film.is_contiguous() && film.size(0) == batch &&
                                  film.size(1) == (film_scale ? 2 : 1) * channels));
  APPL_DEMAND(!residual.defined() || (residual.is_contiguous() && residual.sizes() == x.sizes()));
  const int64_t per_group = channels / groups, sample = channels * len;
  const double count = static_cast<double>(per_group * len);
  auto y = torch::empty_like(x);
  const float* xp = x.data_ptr<float>();
  float* yp = y.data_ptr<float>();
  const float* g = gamma.data_ptr<float>();
  const float* b = beta.data_ptr<float>();
  const float* fp = film.defined() ? film.data_ptr<float>() : nullptr;
  const float* rp = residual.defined() ? residual.data_ptr<float>() : nullptr;
  const int64_t film_dim = film.defined() ? film.size(1) : 0;
  at::parallel_for(0, batch, 1, [&](int64_t begin, int64_t end) {
    // Per channel: the sum, then the group means spread per channel, the squared
    // deviations, the normalization's scale and shift, and FiLM's (ones and zeros where
    // there is no FiLM).
    std::vector<float> buf(7 * static_cast<size_t>(channels));
    float* sum = buf.data();
    float* center = sum + channels;
    float* sq = center + channels;
    float* scale = sq + channels;
    float* shift = scale + channels;
    float* ones = shift + channels;
    float* zeros = ones + channels;
    std::fill(ones, ones + channels, 1.0f);
    std::fill(zeros, zeros + channels, 0.0f);
    for (int64_t bi = begin; bi < end; ++bi) {
      const float* src = xp + bi * sample;
      for (int64_t cb = 0; cb < blocks; ++cb) BlockChannelSums(src + cb * len * kLanes16, len, sum + cb * kLanes16);
      for (int64_t gi = 0; gi < groups; ++gi) {
        double total = 0;
        for (int64_t c = gi * per_group; c < (gi + 1) * per_group; ++c) total += sum[c];
        const float mean = static_cast<float>(total / count);
        for (int64_t c = gi * per_group; c < (gi + 1) * per_group; ++c) center[c] = mean;
      }
      for (int64_t cb = 0; cb < blocks; ++cb)
        BlockChannelDeviations(src + cb * len * kLanes16, len, center + cb * kLanes16, sq + cb * kLanes16);
      for (int64_t gi = 0; gi < groups; ++gi) {
        double total = 0;
        for (int64_t c = gi * per_group; c < (gi + 1) * per_group; ++c) total += sq[c];
        const float rstd = static_cast<float>(1.0 / std::sqrt(total / count + eps));
        if (mean_out) {
          mean_out[bi * groups + gi] = center[gi * per_group];
          rstd_out[bi * groups + gi] = rstd;
        }
        for (int64_t c = gi * per_group; c < (gi + 1) * per_group; ++c) {
          scale[c] = g[c] * rstd;
          shift[c] = b[c] - center[c] * scale[c];
        }
      }
      const float* f = fp ? fp + bi * film_dim : nullptr;
      const float* fs = f && film_scale ? f : ones;
      const float* fb = f ? (film_scale ? f + channels : f) : zeros;
      for (int64_t cb = 0; cb < blocks; ++cb) {
        const int64_t at = bi * sample + cb * len * kLanes16;
        const int64_t co = cb * kLanes16;
        BlockNormMish(xp + at, yp + at, rp ? rp + at : nullptr, len, scale + co, shift + co, fs + co, fb + co);
      }
    }
  });
  return y;
}


// One channel block's backward over `rows` positions: from x, the upstream gradient gy and
// the block's per-lane statistics and coefficients, the gradient at Mish's input gv (kept
// for the input gradient) and the per-lane sums over the positions of gy·Mish(v) (FiLM
// scale), gy (FiLM shift), gv·xh (γ) and gv (β).  The arithmetic is MishBackwardSpan's.
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void BlockMishBackward(const float* __restrict x, const float* __restrict gy, int64_t rows,
                       const float* __restrict mean, const float* __restrict rstd, const float* __restrict gam,
                       const float* __restrict bet, const float* __restrict fsc, float* __restrict gv,
                       float* __restrict sum_gyu, float* __restrict sum_gy, float* __restrict sum_gvxh,
                       float* __restrict sum_gv) {
  float a[kLanes16] = {}, b[kLanes16] = {}, c[kLanes16] = {}, d[kLanes16] = {};
  for (int64_t r = 0; r < rows; ++r)
    for (int j = 0; j < kLanes16; ++j) {
      const int64_t i = r * kLanes16 + j;
      const float h = (x[i] - mean[j]) * rstd[j];
      const float v = gam[j] * h + bet[j];
      const float e = ExpUpTo20(v < 20.0f ? v : 20.0f);
      const float m = e * (e + 2.0f);
      const float q = 1.0f / (m + 2.0f);
      const float g = gy[i] * fsc[j] * (m + 4.0f * v * e * (e + 1.0f) * q) * q;
      gv[i] = g;
      a[j] += gy[i] * v * (m * q);
      b[j] += gy[i];
      c[j] += g * h;
      d[j] += g;
    }
  for (int j = 0; j < kLanes16; ++j) {
    sum_gyu[j] = a[j];
    sum_gy[j] = b[j];
    sum_gvxh[j] = c[j];
    sum_gv[j] = d[j];
  }
}

// gx = rstd·(gv·γ − m1 − xh·m2) over one channel block's positions, with the group means
// m1 = mean(gv·γ) and m2 = mean(gv·γ·xh) spread per lane (GroupNorm's input gradient).
__attribute__((target_clones("avx512f", "avx2", "default"), optimize("O3")))
void BlockNormInputGrad(const float* __restrict x, const float* __restrict gv, int64_t rows,
                        const float* __restrict mean, const float* __restrict rstd, const float* __restrict gam,
                        const float* __restrict m1, const float* __restrict m2, float* __restrict gx) {
  for (int64_t r = 0; r < rows; ++r)
    for (int j = 0; j < kLanes16; ++j) {
      const int64_t i = r * kLanes16 + j;
      const float h = (x[i] - mean[j]) * rstd[j];
      gx[i] = rstd[j] * (gv[i] * gam[j] - m1[j] - h * m2[j]);
    }
}

// GroupNormMishBlocked's backward pass: the input gradient and the per-sample parts of the
// others.
NormGrads BlockedNormBackward(const NormSaved& saved, const torch::Tensor& gy) {
  RECORD_FUNCTION("appl::group_norm_mish_blocked_backward", std::vector<c10::IValue>());
  const auto& x = saved.x;
  const auto& gamma = saved.gamma;
  const auto& beta = saved.beta;
  const auto& film = saved.film;
  const auto& mean = saved.mean;
  const auto& rstd = saved.rstd;
  const int64_t groups = saved.groups;
  const bool film_scale = saved.film_scale;
  const int64_t batch = x.size(0), blocks = x.size(1), len = x.size(2), channels = blocks * kLanes16;
  const int64_t per_group = channels / groups, sample = channels * len;
  const double count = static_cast<double>(per_group * len);
  NormGrads out = NormGrads::For(x, channels);
  const int64_t film_dim = film.defined() ? film.size(1) : 0;
  const float* xp = x.data_ptr<float>();
  const float* gyp = gy.data_ptr<float>();
  const float* g = gamma.data_ptr<float>();
  const float* b = beta.data_ptr<float>();
  const float* fp = film.defined() && film_scale ? film.data_ptr<float>() : nullptr;
  const float* mp = mean.data_ptr<float>();
  const float* rp = rstd.data_ptr<float>();
  float* gxp = out.gx.data_ptr<float>();
  float* dgp = out.dgamma_part.data_ptr<float>();
  float* dbp = out.dbeta_part.data_ptr<float>();
  float* dsp = out.dscale.data_ptr<float>();
  float* dhp = out.dshift.data_ptr<float>();
  at::parallel_for(0, batch, 1, [&](int64_t begin, int64_t end) {
    // Per channel: the statistics and FiLM scale spread from the groups, the group means
    // m1 and m2 spread likewise; per sample: gv.
    std::vector<float> buf(5 * static_cast<size_t>(channels) + static_cast<size_t>(sample));
    float* mean_c = buf.data();
    float* rstd_c = mean_c + channels;
    float* ones = rstd_c + channels;
    float* m1 = ones + channels;
    float* m2 = m1 + channels;
    float* gv = m2 + channels;
    std::fill(ones, ones + channels, 1.0f);
    for (int64_t bi = begin; bi < end; ++bi) {
      const int64_t offset = bi * sample, row0 = bi * channels;
      for (int64_t gi = 0; gi < groups; ++gi) {
        std::fill(mean_c + gi * per_group, mean_c + (gi + 1) * per_group, mp[bi * groups + gi]);
        std::fill(rstd_c + gi * per_group, rstd_c + (gi + 1) * per_group, rp[bi * groups + gi]);
      }
      const float* fsc = fp ? fp + bi * film_dim : ones;
      for (int64_t cb = 0; cb < blocks; ++cb) {
        const int64_t at = cb * len * kLanes16, co = cb * kLanes16;
        BlockMishBackward(xp + offset + at, gyp + offset + at, len, mean_c + co, rstd_c + co, g + co, b + co,
                          fsc + co, gv + at, dsp + row0 + co, dhp + row0 + co, dgp + row0 + co, dbp + row0 + co);
      }
      for (int64_t gi = 0; gi < groups; ++gi) {
        double t1 = 0, t2 = 0;
        for (int64_t c = gi * per_group; c < (gi + 1) * per_group; ++c) {
          t1 += static_cast<double>(g[c]) * dbp[row0 + c];
          t2 += static_cast<double>(g[c]) * dgp[row0 + c];
        }
        for (int64_t c = gi * per_group; c < (gi + 1) * per_group; ++c) {
          m1[c] = static_cast<float>(t1 / count);
          m2[c] = static_cast<float>(t2 / count);
        }
      }
      for (int64_t cb = 0; cb < blocks; ++cb) {
        const int64_t at = cb * len * kLanes16, co = cb * kLanes16;
        BlockNormInputGrad(xp + offset + at, gv + at, len, mean_c + co, rstd_c + co, g + co, m1 + co, m2 + co,
                           gxp + offset + at);
      }
    }
  });
  return out;
}

// A fused GroupNorm + FiLM + Mish as one autograd node, for one layout: Forward computes
// the values and the per-(sample, group) statistics, Backward the gradients from them.
using NormForwardFn = torch::Tensor (*)(const torch::Tensor&, const torch::Tensor&, const torch::Tensor&, int, double,
                                        const torch::Tensor&, bool, const torch::Tensor&, float*, float*);
using NormBackwardFn = NormGrads (*)(const NormSaved&, const torch::Tensor&);

template <NormForwardFn Forward, NormBackwardFn Backward>
class NormMishFunction : public torch::autograd::Function<NormMishFunction<Forward, Backward>> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& gamma, const torch::Tensor& beta,
                               const c10::optional<torch::Tensor>& film_opt, int64_t groups, double eps,
                               bool film_scale) {
    // An optional: LibTorch's custom functions take an absent tensor only in this form.
    const torch::Tensor film = film_opt.has_value() ? *film_opt : torch::Tensor();
    const auto xc = x.contiguous();
    auto mean = torch::empty({xc.size(0), groups});
    auto rstd = torch::empty({xc.size(0), groups});
    auto y = Forward(xc, gamma, beta, static_cast<int>(groups), eps, film, film_scale, {}, mean.data_ptr<float>(),
                     rstd.data_ptr<float>());
    ctx->save_for_backward({xc, gamma, beta, film, mean, rstd});
    ctx->saved_data["groups"] = groups;
    ctx->saved_data["film_scale"] = film_scale;
    return y;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const auto v = ctx->get_saved_variables();
    const NormSaved saved{v[0], v[1], v[2], v[3], v[4], v[5], ctx->saved_data["groups"].toInt(),
                          ctx->saved_data["film_scale"].toBool()};
    const NormGrads g = Backward(saved, grads[0].contiguous());
    torch::Tensor dfilm;
    if (saved.film.defined()) dfilm = saved.film_scale ? torch::cat({g.dscale, g.dshift}, 1) : g.dshift;
    return {g.gx, g.dgamma_part.sum(0), g.dbeta_part.sum(0), dfilm, torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

// The fused norm in one layout: one autograd node when gradients are on and an input
// requires them (the residual added after it), else the forward kernel alone.
template <NormForwardFn Forward, NormBackwardFn Backward>
torch::Tensor FusedNormMish(const torch::Tensor& x, const torch::Tensor& gamma, const torch::Tensor& beta, int groups,
                            double eps, const torch::Tensor& film, bool film_scale, const torch::Tensor& residual) {
  const bool grad = torch::GradMode::is_enabled() &&
                    (x.requires_grad() || gamma.requires_grad() || beta.requires_grad() ||
                     (film.defined() && film.requires_grad()));
  if (grad) {
    const c10::optional<torch::Tensor> f = film.defined() ? c10::optional<torch::Tensor>(film.contiguous())
                                                          : c10::nullopt;
    auto y = NormMishFunction<Forward, Backward>::apply(x, gamma, beta, f, static_cast<int64_t>(groups), eps,
                                                        film_scale);
    return residual.defined() ? y + residual : y;
  }
  return Forward(x.contiguous(), gamma, beta, groups, eps, film.defined() ? film.contiguous() : film, film_scale,
                 residual.defined() ? residual.contiguous() : residual, nullptr, nullptr);
}

}  // namespace

torch::Tensor GroupNormMishBlocked(const torch::Tensor& x, const torch::Tensor& gamma, const torch::Tensor& beta,
                                   int groups, double eps, const torch::Tensor& film, bool film_scale,
                                   const torch::Tensor& residual) {
  RECORD_FUNCTION("appl::group_norm_mish_blocked", std::vector<c10::IValue>());
  return FusedNormMish<GroupNormMishBlockedForward, BlockedNormBackward>(x, gamma, beta, groups, eps, film, film_scale,
                                                                         residual);
}

torch::Tensor GroupNormMish(const torch::Tensor& x, const torch::Tensor& gamma, const torch::Tensor& beta,
                            int groups, double eps, const torch::Tensor& film, bool film_scale,
                            const torch::Tensor& residual) {
  RECORD_FUNCTION("appl::group_norm_mish", std::vector<c10::IValue>());
  return FusedNormMish<GroupNormMishForward, PlainNormBackward>(x, gamma, beta, groups, eps, film, film_scale,
                                                                residual);
}

}  // namespace appl::policy
