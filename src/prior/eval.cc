// The evaluator of compiled prior programs: a tree walk over typed nodes writing into a
// scratch buffer, plus the action codecs.  Training and acting call the same functions.
#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "internal.h"

namespace appl::prior {
namespace detail {
namespace {

int Clamp(const Timeline& tl, int t) { return std::clamp(t, 0, tl.length - 1); }

// Offsets at or past the end of the task's row are argument slots: an object argument's
// slot reads the bound object's field (augmentation shifts included), a number's is its
// value.
double Read(const Ctx& ctx, int t, int off) {
  const Timeline& tl = *ctx.tl;
  if (off >= tl.dim) {
    const int j = off - tl.dim;
    const int src = ctx.args->source(j);
    if (src < 0) return ctx.args->value(j);
    off = src;
  }
  const double v = tl.obs[static_cast<size_t>(Clamp(tl, t)) * tl.dim + off];
  return tl.shift ? v + tl.shift[off] : v;
}

Eigen::Matrix3d QuatMatrix(const double* q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(n > 1e-12)) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond(q[0] / n, q[1] / n, q[2] / n, q[3] / n).toRotationMatrix();
}

Eigen::Matrix3d YawMatrix(double c, double s) {
  const double n = std::hypot(c, s);
  if (!(n > 1e-12)) return Eigen::Matrix3d::Identity();
  c /= n;
  s /= n;
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

}  // namespace

void EvalFrame(Ctx& ctx, int f, int t, Eigen::Matrix3d& R, Eigen::Vector3d& o) {
  const Impl& p = *ctx.p;
  const FrameDef& fr = p.frames[f];
  switch (fr.kind) {
    case FrameDef::Kind::kWorld:
      R.setIdentity();
      o.setZero();
      return;
    case FrameDef::Kind::kSwitch: {
      Eval(ctx, fr.when, t);
      const bool on = ctx.s[p.nodes[fr.when].slot] != 0;
      EvalFrame(ctx, on ? fr.then_frame : fr.else_frame, t, R, o);
      return;
    }
    default: break;
  }
  o.setZero();
  if (fr.origin >= 0) {
    Eval(ctx, fr.origin, t);
    const double* v = ctx.s + p.nodes[fr.origin].slot;
    o = Eigen::Vector3d(v[0], v[1], v[2]);
  }
  R.setIdentity();
  if (fr.orient >= 0) {
    Eval(ctx, fr.orient, t);
    const Node& n = p.nodes[fr.orient];
    const double* v = ctx.s + n.slot;
    if (n.type.base == Base::kQuat) {
      R = QuatMatrix(v);
    } else if (n.type.base == Base::kYaw) {
      R = YawMatrix(v[0], v[1]);
    } else {
      R = YawMatrix(std::cos(v[0]), std::sin(v[0]));
    }
  }
}

void Eval(Ctx& ctx, int id, int t) {
  const Impl& p = *ctx.p;
  const Node& n = p.nodes[id];
  double* out = ctx.s + n.slot;
  const int d = n.type.dim;
  auto kid = [&](int i) -> const double* { return ctx.s + p.nodes[n.kids[i]].slot; };
  auto kid_dim = [&](int i) { return p.nodes[n.kids[i]].type.dim; };
  auto eval_kids = [&]() {
    for (int k : n.kids) Eval(ctx, k, t);
  };
  switch (n.op) {
    case Op::kConst:
      out[0] = n.value;
      return;
    case Op::kField:
      for (int i = 0; i < d; ++i) out[i] = Read(ctx, t, n.offset + i);
      return;
    case Op::kObs:
      for (int i = 0; i < d; ++i) out[i] = Read(ctx, t, i);
      return;
    case Op::kPrev:
      Eval(ctx, n.kids[0], t - n.k);
      std::copy_n(kid(0), d, out);
      return;
    case Op::kLatchChunk:
      Eval(ctx, n.kids[0], ctx.chunk_t);
      std::copy_n(kid(0), d, out);
      return;
    case Op::kLatchCall:
      Eval(ctx, n.kids[0], 0);
      std::copy_n(kid(0), d, out);
      return;
    case Op::kCallSteps:
      out[0] = static_cast<double>(Clamp(*ctx.tl, t));
      return;
    case Op::kFuture:
      if (t + n.k > ctx.tl->length - 1) ctx.future_beyond_end = true;
      Eval(ctx, n.kids[0], t + n.k);
      std::copy_n(kid(0), d, out);
      return;
    case Op::kFramePoint:
    case Op::kFrameVec:
    case Op::kFrameWorldPoint:
    case Op::kFrameWorldVec: {
      Eval(ctx, n.kids[0], t);
      const double* a = kid(0);
      const Eigen::Vector3d v(a[0], a[1], a[2]);
      Eigen::Matrix3d R;
      Eigen::Vector3d o;
      EvalFrame(ctx, n.k, t, R, o);
      Eigen::Vector3d r;
      if (n.op == Op::kFramePoint) r = R.transpose() * (v - o);
      else if (n.op == Op::kFrameVec) r = R.transpose() * v;
      else if (n.op == Op::kFrameWorldPoint) r = R * v + o;
      else r = R * v;
      out[0] = r[0];
      out[1] = r[1];
      out[2] = r[2];
      return;
    }
    case Op::kSelect: {
      Eval(ctx, n.kids[0], t);
      const bool c = kid(0)[0] != 0;
      Eval(ctx, n.kids[c ? 1 : 2], t);
      std::copy_n(kid(c ? 1 : 2), d, out);
      return;
    }
    case Op::kAnd: {  // short-circuit
      Eval(ctx, n.kids[0], t);
      if (kid(0)[0] == 0) {
        out[0] = 0;
        return;
      }
      Eval(ctx, n.kids[1], t);
      out[0] = kid(1)[0] != 0;
      return;
    }
    case Op::kOr: {
      Eval(ctx, n.kids[0], t);
      if (kid(0)[0] != 0) {
        out[0] = 1;
        return;
      }
      Eval(ctx, n.kids[1], t);
      out[0] = kid(1)[0] != 0;
      return;
    }
    default: break;
  }
  eval_kids();
  switch (n.op) {
    case Op::kConcat: {
      int j = 0;
      for (size_t i = 0; i < n.kids.size(); ++i) {
        std::copy_n(kid(static_cast<int>(i)), kid_dim(static_cast<int>(i)), out + j);
        j += kid_dim(static_cast<int>(i));
      }
      return;
    }
    case Op::kComponent: out[0] = kid(0)[n.offset]; return;
    case Op::kNeg:
      for (int i = 0; i < d; ++i) out[i] = -kid(0)[i];
      return;
    case Op::kNot: out[0] = kid(0)[0] == 0; return;
    case Op::kAdd:
    case Op::kSub:
    case Op::kMul:
    case Op::kDiv:
    case Op::kMin:
    case Op::kMax: {
      const double* a = kid(0);
      const double* b = kid(1);
      const int sa = kid_dim(0) == 1 ? 0 : 1;  // broadcast a scalar operand
      const int sb = kid_dim(1) == 1 ? 0 : 1;
      for (int i = 0; i < d; ++i) {
        const double x = a[i * sa], y = b[i * sb];
        switch (n.op) {
          case Op::kAdd: out[i] = x + y; break;
          case Op::kSub: out[i] = x - y; break;
          case Op::kMul: out[i] = x * y; break;
          case Op::kDiv: out[i] = x / y; break;
          case Op::kMin: out[i] = std::min(x, y); break;
          default: out[i] = std::max(x, y); break;
        }
      }
      return;
    }
    case Op::kLt: out[0] = kid(0)[0] < kid(1)[0]; return;
    case Op::kLe: out[0] = kid(0)[0] <= kid(1)[0]; return;
    case Op::kGt: out[0] = kid(0)[0] > kid(1)[0]; return;
    case Op::kGe: out[0] = kid(0)[0] >= kid(1)[0]; return;
    case Op::kEq: out[0] = kid(0)[0] == kid(1)[0]; return;
    case Op::kNe: out[0] = kid(0)[0] != kid(1)[0]; return;
    case Op::kDot: {
      double s = 0;
      for (int i = 0; i < kid_dim(0); ++i) s += kid(0)[i] * kid(1)[i];
      out[0] = s;
      return;
    }
    case Op::kCross: {
      const double* a = kid(0);
      const double* b = kid(1);
      out[0] = a[1] * b[2] - a[2] * b[1];
      out[1] = a[2] * b[0] - a[0] * b[2];
      out[2] = a[0] * b[1] - a[1] * b[0];
      return;
    }
    case Op::kNorm: {
      double s = 0;
      for (int i = 0; i < kid_dim(0); ++i) s += kid(0)[i] * kid(0)[i];
      out[0] = std::sqrt(s);
      return;
    }
    case Op::kDist: {
      double s = 0;
      for (int i = 0; i < kid_dim(0); ++i) {
        const double e = kid(0)[i] - kid(1)[i];
        s += e * e;
      }
      out[0] = std::sqrt(s);
      return;
    }
    case Op::kAbs:
    case Op::kSqrt:
    case Op::kSin:
    case Op::kCos:
    case Op::kTanh:
    case Op::kStep:
      for (int i = 0; i < d; ++i) {
        const double x = kid(0)[i];
        out[i] = n.op == Op::kAbs    ? std::abs(x)
                 : n.op == Op::kSqrt ? std::sqrt(x)
                 : n.op == Op::kSin  ? std::sin(x)
                 : n.op == Op::kCos  ? std::cos(x)
                 : n.op == Op::kTanh ? std::tanh(x)
                                     : (x > 0 ? 1.0 : 0.0);
      }
      return;
    case Op::kSmooth:
      for (int i = 0; i < d; ++i) out[i] = 1.0 / (1.0 + std::exp(-kid(0)[i] / n.value));
      return;
    case Op::kAtan2: out[0] = std::atan2(kid(0)[0], kid(1)[0]); return;
    case Op::kClip: {
      const int sl = kid_dim(1) == 1 ? 0 : 1;
      const int sh = kid_dim(2) == 1 ? 0 : 1;
      for (int i = 0; i < d; ++i) out[i] = std::min(std::max(kid(0)[i], kid(1)[i * sl]), kid(2)[i * sh]);
      return;
    }
    case Op::kPxy:
      out[0] = kid(0)[0];
      out[1] = kid(0)[1];
      out[2] = 0;
      return;
    case Op::kRotate: {
      const Eigen::Vector3d r = QuatMatrix(kid(0)) * Eigen::Vector3d(kid(1)[0], kid(1)[1], kid(1)[2]);
      out[0] = r[0];
      out[1] = r[1];
      out[2] = r[2];
      return;
    }
    case Op::kConj:
      out[0] = kid(0)[0];
      for (int i = 1; i < 4; ++i) out[i] = -kid(0)[i];
      return;
    case Op::kYawOfQuat: {
      const Eigen::Vector3d x = QuatMatrix(kid(0)).col(0);
      out[0] = std::atan2(x[1], x[0]);
      return;
    }
    case Op::kAngle: out[0] = std::atan2(kid(0)[1], kid(0)[0]); return;
    default: break;
  }
  APPL_DEMAND(false, "unhandled prior op ", static_cast<int>(n.op));
}

}  // namespace detail

using detail::Ctx;
using detail::Eval;
using detail::EvalFrame;

namespace {

struct Scratch {
  std::vector<double> buf;
  double* Get(size_t n) {
    if (buf.size() < n) buf.resize(n);
    return buf.data();
  }
};

Ctx MakeCtx(const detail::Impl& p, const Timeline& tl, int chunk_t) {
  APPL_CHECK(tl.length > 0 && tl.obs != nullptr, "prior program '", p.id, "': empty timeline");
  APPL_CHECK(tl.dim == p.obs.dim(), "prior program '", p.id, "': observation rows have ", tl.dim,
             " values; the schema of task '", p.task, "' has ", p.obs.dim());
  thread_local Scratch scratch;
  Ctx ctx;
  ctx.p = &p;
  ctx.tl = &tl;
  ctx.args = tl.args && tl.args->slots() > 0 ? tl.args : &p.default_args;
  APPL_CHECK(ctx.args->slots() == p.arg_slots, "prior program '", p.id, "': the argument binding has ",
             ctx.args->slots(), " slots; the program's arguments have ", p.arg_slots);
  ctx.chunk_t = chunk_t;
  ctx.s = scratch.Get(static_cast<size_t>(p.scratch));
  return ctx;
}

// The codec's transformation T of one action field and its inverse, at a row.
struct FieldTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // world from frame
  Eigen::Vector3d o = Eigen::Vector3d::Zero();       // frame origin
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // target codec: displaced point
  // Residual: the base term's value in the scratch buffer (the term is c.gain times it),
  // valid until the next evaluation; null for other codecs.
  const double* base = nullptr;
};

FieldTransform Prepare(Ctx& ctx, const CodecSpec& c, const detail::CodecDef& def, int t) {
  const detail::Impl& p = *ctx.p;
  FieldTransform f;
  if (c.codec == Codec::kNative) return f;
  EvalFrame(ctx, def.frame, t, f.R, f.o);
  if (def.origin >= 0) {
    Eval(ctx, def.origin, t);
    const double* v = ctx.s + p.nodes[def.origin].slot;
    f.origin = Eigen::Vector3d(v[0], v[1], v[2]);
  }
  if (def.base >= 0) {
    Eval(ctx, def.base, t);
    f.base = ctx.s + p.nodes[def.base].slot;
  }
  return f;
}

// T(a) without the residual term.
void Forward(const CodecSpec& c, const detail::CodecDef& def, const FieldTransform& f, const double* a, double* z) {
  using Map = detail::CodecDef::Map;
  if (def.map == Map::kIdentity) {
    std::copy_n(a, c.dim, z);
    return;
  }
  const Eigen::Vector3d v(a[0], a[1], a[2]);
  Eigen::Vector3d r;
  switch (def.map) {
    case Map::kDisplacedTarget: r = f.R.transpose() * (f.origin + c.scale * v - f.o); break;
    case Map::kPoint: r = f.R.transpose() * (v - f.o); break;
    default: r = f.R.transpose() * v; break;
  }
  z[0] = r[0];
  z[1] = r[1];
  z[2] = r[2];
}

void Backward(const CodecSpec& c, const detail::CodecDef& def, const FieldTransform& f, const double* z, double* a) {
  using Map = detail::CodecDef::Map;
  if (def.map == Map::kIdentity) {
    std::copy_n(z, c.dim, a);
    return;
  }
  const Eigen::Vector3d v(z[0], z[1], z[2]);
  Eigen::Vector3d r;
  switch (def.map) {
    case Map::kDisplacedTarget: r = (f.R * v + f.o - f.origin) / c.scale; break;
    case Map::kPoint: r = f.R * v + f.o; break;
    default: r = f.R * v; break;
  }
  a[0] = r[0];
  a[1] = r[1];
  a[2] = r[2];
}

}  // namespace

void Program::Inputs(const Timeline& tl, int t, double* phi, double* gate) const {
  const detail::Impl& p = *impl_;
  Ctx ctx = MakeCtx(p, tl, t);
  for (size_t i = 0; i < p.inputs.size(); ++i) {
    const int root = p.input_roots[i];
    Eval(ctx, root, t);
    std::copy_n(ctx.s + p.nodes[root].slot, p.inputs[i].dim, phi + p.inputs[i].offset);
  }
  thread_local std::vector<double> g;  // per-gate multipliers, reused across calls
  g.resize(p.gates.size());
  for (size_t k = 0; k < p.gates.size(); ++k) {
    const int root = p.gate_roots[k];
    Eval(ctx, root, t);
    double v = ctx.s[p.nodes[root].slot];
    if (p.gates[k].smooth) v = std::clamp(v, 0.0, 1.0);
    else v = v != 0 ? 1.0 : 0.0;
    g[k] = v + (1 - v) * p.gates[k].factor;
  }
  for (int j = 0; j < p.input_dim; ++j) {
    const int k = p.gate_of_component[j];
    gate[j] = k < 0 ? 1.0 : g[k];
  }
}

void Program::Encode(const Timeline& tl, int chunk_t, int step_t, const double* a, double* z) const {
  const detail::Impl& p = *impl_;
  Ctx ctx = MakeCtx(p, tl, chunk_t);
  for (size_t i = 0; i < p.codecs.size(); ++i) {
    const CodecSpec& c = p.codecs[i];
    const FieldTransform f = Prepare(ctx, c, p.codec_defs[i], c.at == CodecAt::kStep ? step_t : chunk_t);
    Forward(c, p.codec_defs[i], f, a + c.offset, z + c.offset);
    if (f.base)
      for (int j = 0; j < c.dim; ++j) z[c.offset + j] += f.base[j] * c.gain;
  }
}

void Program::Decode(const Timeline& tl, int chunk_t, int step_t, const double* z, double* a) const {
  const detail::Impl& p = *impl_;
  Ctx ctx = MakeCtx(p, tl, chunk_t);
  thread_local std::vector<double> zz;  // z less the residual terms, reused across calls
  zz.assign(z, z + p.act.dim());
  for (size_t i = 0; i < p.codecs.size(); ++i) {
    const CodecSpec& c = p.codecs[i];
    const FieldTransform f = Prepare(ctx, c, p.codec_defs[i], c.at == CodecAt::kStep ? step_t : chunk_t);
    if (f.base)
      for (int j = 0; j < c.dim; ++j) zz[c.offset + j] -= f.base[j] * c.gain;
    Backward(c, p.codec_defs[i], f, zz.data() + c.offset, a + c.offset);
  }
}

bool Program::AuxTarget(const Timeline& tl, int t, int head, double* target) const {
  const detail::Impl& p = *impl_;
  APPL_DEMAND(head >= 0 && head < static_cast<int>(p.aux.size()), "aux head ", head);
  Ctx ctx = MakeCtx(p, tl, t);
  const int root = p.aux_target_roots[head];
  Eval(ctx, root, t);
  std::copy_n(ctx.s + p.nodes[root].slot, p.aux[head].dim, target);
  bool valid = !ctx.future_beyond_end;
  const int mask = p.aux_mask_roots[head];
  if (valid && mask >= 0) {
    Eval(ctx, mask, t);
    valid = ctx.s[p.nodes[mask].slot] != 0 && !ctx.future_beyond_end;
  }
  return valid;
}

void Program::FitGains(const std::vector<Trajectory>& data) {
  detail::Impl& p = *impl_;
  const int D = p.obs.dim(), A = p.act.dim();
  for (size_t i = 0; i < p.codecs.size(); ++i) {
    CodecSpec& c = p.codecs[i];
    if (!c.fit_gain) continue;
    double num = 0, den = 0;
    std::vector<double> ta(c.dim);
    for (const Trajectory& tr : data) {
      const Timeline tl = tr.timeline(D);
      for (int t = 0; t < tr.length; ++t) {
        Ctx ctx = MakeCtx(p, tl, t);
        const FieldTransform f = Prepare(ctx, c, p.codec_defs[i], t);  // the base at gain 1
        Forward(c, p.codec_defs[i], f, tr.actions.data() + static_cast<size_t>(t) * A + c.offset, ta.data());
        for (int j = 0; j < c.dim; ++j) {
          num += ta[j] * f.base[j];
          den += f.base[j] * f.base[j];
        }
      }
    }
    APPL_CHECK(den > 1e-12, "prior program '", p.id, "': /action/", c.field,
               "/base: the residual's base term is zero on every training step, so its gain "
               "cannot be fitted; give a number instead of \"fit\"");
    c.gain = -num / den;
    c.fit_gain = false;
    p.json["action"][c.field]["fitted_gain"] = c.gain;
  }
}

}  // namespace appl::prior
