// The prior-program compiler, expressions: parsing into typed nodes, name resolution,
// type and shape checks, frames, and the analyses of compiled nodes (the fields, frames
// and lookback they read; how they move under a translation of world points).
#include <algorithm>
#include <functional>
#include <map>
#include <set>

#include "compiler.h"

namespace appl::prior::detail {

std::string TypeName(const Type& t) {
  std::string geo = t.geo == Geo::kPoint ? " (world point)" : t.geo == Geo::kVector ? " (world vector)" : "";
  switch (t.base) {
    case Base::kBool: return "condition";
    case Base::kQuat: return "quaternion";
    case Base::kYaw: return "yaw (cos, sin)";
    case Base::kNum: return t.dim == 1 ? "number" : "vector of " + std::to_string(t.dim) + geo;
  }
  return "?";
}

const std::set<std::string>& FunctionNames() {
  static const std::set<std::string> names = {
      "dot", "cross", "norm", "dist", "abs", "sqrt", "sin", "cos", "tanh", "atan2", "min", "max",
      "clip", "P_xy", "rotate", "conj", "yaw", "angle", "step", "smooth", "select", "prev",
      "latch", "future", "call_steps"};
  return names;
}

const std::regex& NameRe() {
  static const std::regex re("[A-Za-z_][A-Za-z0-9_]*");
  return re;
}

// ---------------------------------------------------------------------------------------
// Expressions

int Compiler::Build(const Expr& e) {
  // Let expansion and frame compilation recurse through here; bound the depth.
  struct Guard {
    int& d;
    explicit Guard(int& x) : d(x) { ++d; }
    ~Guard() { --d; }
  } guard(depth_);
  if (depth_ > kMaxHeight) Fail("range", At(e) + "expressions nest deeper than " + std::to_string(kMaxHeight) +
                                             " levels once lets and frames are expanded");
  switch (e.kind) {
    case Expr::Kind::kNumber: {
      Node n;
      n.op = Op::kConst;
      n.value = e.number;
      return Add(std::move(n));
    }
    case Expr::Kind::kString:
      Fail("type", At(e) + "a string (\"" + e.name + "\") is only allowed as latch()'s second argument");
    case Expr::Kind::kName: {
      if (e.name == "obs") {
        Node n;
        n.op = Op::kObs;
        n.type = {Base::kNum, p_.obs.dim(), Geo::kPlain};
        return Add(std::move(n));
      }
      auto let = lets_.find(e.name);
      if (let != lets_.end()) {
        if (let->second.busy) Fail("cycle", At(e) + "let '" + e.name + "' refers to itself");
        if (!let->second.ast || let->second.failed) {  // its own error is reported at /let/<name>
          Fail("unknown-name", At(e) + "let '" + e.name + "' does not compile (see /let/" + e.name + ")");
        }
        let->second.busy = true;
        int id;
        try {
          id = Build(*let->second.ast);
        } catch (const Failure& f) {
          let->second.busy = false;
          // Name the innermost let only: chains of lets would repeat the prefix.
          if (f.message.find("in let '") != std::string::npos) throw;
          Fail(f.rule, At(e) + "in let '" + e.name + "': " + f.message);
        }
        let->second.busy = false;
        return id;
      }
      // A field read: the task's observation fields, then the argument fields (whose
      // slots follow the task's row).
      const FieldSpec* f = nullptr;
      int offset = 0;
      if (p_.obs.Has(e.name)) {
        f = &p_.obs.Field(e.name);
        offset = p_.obs.OffsetOf(e.name);
      } else if (const int af = ArgField(e.name); af >= 0) {
        f = &p_.arg_fields[af];
        offset = p_.obs.dim() + p_.arg_field_defs[af].slot;
      }
      if (f != nullptr) {
        Node n;
        n.op = Op::kField;
        n.offset = offset;
        switch (f->kind) {
          case FieldKind::kPoint: n.type = {Base::kNum, 3, f->frame == "world" ? Geo::kPoint : Geo::kPlain}; break;
          case FieldKind::kVector: n.type = {Base::kNum, 3, f->frame == "world" ? Geo::kVector : Geo::kPlain}; break;
          case FieldKind::kQuat: n.type = {Base::kQuat, 4, Geo::kPlain}; break;
          case FieldKind::kYaw: n.type = {Base::kYaw, 2, Geo::kPlain}; break;
          case FieldKind::kScalar: n.type = {Base::kNum, f->dim, Geo::kPlain}; break;
        }
        return Add(std::move(n));
      }
      if (frame_json_.count(e.name) || e.name == "world")
        Fail("type", At(e) + "'" + e.name + "' is a frame, not a value; use " + e.name + ".point(p), " + e.name +
                         ".vec(v), " + e.name + ".world_point(p) or " + e.name + ".world_vec(v)");
      if (FunctionNames().count(e.name)) Fail("syntax", At(e) + "'" + e.name + "' is a function; call it");
      std::vector<std::string> names;
      for (const auto& f : p_.obs.fields()) names.push_back(f.name);
      for (const auto& f : p_.arg_fields) names.push_back(f.name + " (argument)");
      std::vector<std::string> lets;
      for (const auto& [k, v] : lets_) lets.push_back(k);
      Fail("unknown-field", At(e) + "unknown name '" + e.name + "'; observation fields of '" + p_.obs.name() +
                                "': " + Join(names, ", ") + (lets.empty() ? "" : "; lets: " + Join(lets, ", ")));
    }
    case Expr::Kind::kCall: return BuildCall(e);
    case Expr::Kind::kMethod: return BuildMethod(e);
    case Expr::Kind::kMember:
    case Expr::Kind::kIndex: {
      const int a = Build(*e.args[0]);
      const Type t = N(a).type;
      int index = e.index;
      if (e.kind == Expr::Kind::kMember) {
        const std::string& m = e.name;
        if (t.base == Base::kQuat) {
          const std::string comps = "wxyz";
          if (m.size() != 1 || comps.find(m[0]) == std::string::npos)
            Fail("type", At(e) + "a quaternion has components .w .x .y .z, not ." + m);
          index = static_cast<int>(comps.find(m[0]));
        } else {
          const std::string comps = "xyz";
          if (m.size() != 1 || comps.find(m[0]) == std::string::npos)
            Fail("type", At(e) + "unknown member ." + m + " (components are .x .y .z; frames have methods)");
          index = static_cast<int>(comps.find(m[0]));
        }
      }
      if (t.base == Base::kBool) Fail("type", At(e) + "a condition has no components");
      if (index >= t.dim)
        Fail("dimension-mismatch", At(e) + "component " + std::to_string(index) + " of a " + TypeName(t) +
                                       " (valid: 0.." + std::to_string(t.dim - 1) + ")");
      Node n;
      n.op = Op::kComponent;
      n.kids = {a};
      n.offset = index;
      n.type = {Base::kNum, 1, Geo::kPlain};
      return Add(std::move(n));
    }
    case Expr::Kind::kUnary: {
      const int a = Build(*e.args[0]);
      Node n;
      n.kids = {a};
      if (e.name == "!") {
        Expect(a, e, Base::kBool, 1, "the operand of '!'");
        n.op = Op::kNot;
        n.type = {Base::kBool, 1, Geo::kPlain};
      } else {
        const Type t = Expect(a, *e.args[0], Base::kNum, 0, "the operand of unary '-'");
        n.op = Op::kNeg;
        n.type = {Base::kNum, t.dim, t.geo == Geo::kVector ? Geo::kVector : Geo::kPlain};
      }
      return Add(std::move(n));
    }
    case Expr::Kind::kBinary: return BuildBinary(e);
    case Expr::Kind::kVector: {
      Node n;
      n.op = Op::kConcat;
      int dim = 0;
      for (const auto& a : e.args) {
        const int id = Build(*a);
        dim += N(id).type.dim;
        n.kids.push_back(id);
      }
      if (dim > 1024) Fail("range", At(e) + "vector of " + std::to_string(dim) + " values; at most 1024");
      n.type = {Base::kNum, dim, Geo::kPlain};
      return Add(std::move(n));
    }
  }
  Fail("syntax", At(e) + "unsupported expression");
}

int Compiler::BuildBinary(const Expr& e) {
  const std::string& op = e.name;
  const int a = Build(*e.args[0]);
  const int b = Build(*e.args[1]);
  const Type ta = N(a).type, tb = N(b).type;
  Node n;
  n.kids = {a, b};
  if (op == "&&" || op == "||") {
    Expect(a, *e.args[0], Base::kBool, 1, "the left operand of '" + op + "'");
    Expect(b, *e.args[1], Base::kBool, 1, "the right operand of '" + op + "'");
    n.op = op == "&&" ? Op::kAnd : Op::kOr;
    n.type = {Base::kBool, 1, Geo::kPlain};
    return Add(std::move(n));
  }
  if (op == "<" || op == "<=" || op == ">" || op == ">=" || op == "==" || op == "!=") {
    Expect(a, *e.args[0], Base::kNum, 1, "the left operand of '" + op + "'");
    Expect(b, *e.args[1], Base::kNum, 1, "the right operand of '" + op + "'");
    n.op = op == "<" ? Op::kLt : op == "<=" ? Op::kLe : op == ">" ? Op::kGt : op == ">=" ? Op::kGe
           : op == "==" ? Op::kEq : Op::kNe;
    n.type = {Base::kBool, 1, Geo::kPlain};
    return Add(std::move(n));
  }
  Expect(a, *e.args[0], Base::kNum, 0, "the left operand of '" + op + "'");
  Expect(b, *e.args[1], Base::kNum, 0, "the right operand of '" + op + "'");
  const auto mismatch = [&](const char* rule_hint) {
    Fail("dimension-mismatch", At(e) + "'" + op + "' between a " + TypeName(ta) + " and a " + TypeName(tb) +
                                   rule_hint);
  };
  if (op == "+" || op == "-") {
    if (ta.dim != tb.dim) mismatch(" (operands must have the same dimension)");
    n.op = op == "+" ? Op::kAdd : Op::kSub;
    Geo g = Geo::kPlain;
    using G = Geo;
    if (op == "-" && ta.geo == G::kPoint && tb.geo == G::kPoint) g = G::kVector;
    else if (ta.geo == G::kPoint && tb.geo == G::kVector) g = G::kPoint;
    else if (op == "+" && ta.geo == G::kVector && tb.geo == G::kPoint) g = G::kPoint;
    else if (ta.geo == G::kVector && tb.geo == G::kVector) g = G::kVector;
    n.type = {Base::kNum, ta.dim, g};
    return Add(std::move(n));
  }
  // '*' and '/': scalar with anything, or element-wise between equal dimensions.
  if (op == "/" && ta.dim == 1 && tb.dim > 1) mismatch(" (only a vector divided by a number, or element-wise)");
  if (ta.dim != tb.dim && ta.dim != 1 && tb.dim != 1) mismatch(" (one operand must be a number, or both the same dimension)");
  n.op = op == "*" ? Op::kMul : Op::kDiv;
  Geo g = Geo::kPlain;
  if (ta.dim == 1 && tb.geo == Geo::kVector && op == "*") g = Geo::kVector;
  if (tb.dim == 1 && ta.geo == Geo::kVector) g = Geo::kVector;
  n.type = {Base::kNum, std::max(ta.dim, tb.dim), g};
  return Add(std::move(n));
}

int Compiler::BuildCall(const Expr& e) {
  const std::string& f = e.name;
  const auto nargs = [&](size_t lo, size_t hi) {
    if (e.args.size() < lo || e.args.size() > hi) {
      Fail("syntax", At(e) + f + "() takes " + (lo == hi ? std::to_string(lo) : std::to_string(lo) + " or " +
                                                                                   std::to_string(hi)) +
                         " argument" + (hi == 1 ? "" : "s") + ", got " + std::to_string(e.args.size()));
    }
  };
  const auto int_arg = [&](size_t i, int lo, int hi, const char* what) {
    const Expr& a = *e.args[i];
    if (a.kind != Expr::Kind::kNumber || !(a.number >= lo && a.number <= hi) || a.number != static_cast<int>(a.number))
      Fail("range", At(a) + f + "(): " + what + " must be an integer literal in [" + std::to_string(lo) + ", " +
                        std::to_string(hi) + "]");
    return static_cast<int>(a.number);
  };
  if (!FunctionNames().count(f)) {
    Fail("unknown-name", At(e) + "unknown function '" + f + "' (known: " +
                             Join(std::vector<std::string>(FunctionNames().begin(), FunctionNames().end()), ", ") + ")");
  }
  Node n;
  // Time operators.
  if (f == "prev" || f == "future") {
    nargs(f == "prev" ? 1 : 2, 2);
    const int k = e.args.size() == 2 ? int_arg(1, 1, f == "prev" ? 64 : 256, "the step count") : 1;
    const int a = Build(*e.args[0]);
    n.op = f == "prev" ? Op::kPrev : Op::kFuture;
    n.k = k;
    n.kids = {a};
    n.type = N(a).type;
    const int id = Add(std::move(n));
    if (f == "future") p_.nodes[id].future = true;
    return id;
  }
  if (f == "latch") {
    nargs(2, 2);
    const Expr& mode = *e.args[1];
    if (mode.kind != Expr::Kind::kString || (mode.name != "chunk" && mode.name != "call"))
      Fail("syntax", At(mode) + "latch()'s second argument must be \"chunk\" or \"call\"");
    const int a = Build(*e.args[0]);
    n.op = mode.name == "chunk" ? Op::kLatchChunk : Op::kLatchCall;
    n.kids = {a};
    n.type = N(a).type;
    return Add(std::move(n));
  }
  if (f == "call_steps") {  // rows since row 0: how far the call (the segment in training) has come
    nargs(0, 0);
    n.op = Op::kCallSteps;
    n.type = {Base::kNum, 1, Geo::kPlain};
    return Add(std::move(n));
  }
  if (f == "smooth") {
    nargs(2, 2);
    const Expr& w = *e.args[1];
    if (w.kind != Expr::Kind::kNumber || !(w.number > 0))
      Fail("range", At(w) + "smooth(x, width): width must be a positive number literal");
    const int a = Build(*e.args[0]);
    const Type t = Expect(a, *e.args[0], Base::kNum, 0, "smooth()'s first argument");
    n.op = Op::kSmooth;
    n.value = w.number;
    n.kids = {a};
    n.type = {Base::kNum, t.dim, Geo::kPlain};
    return Add(std::move(n));
  }
  std::vector<int> a;
  for (const auto& arg : e.args) a.push_back(Build(*arg));
  n.kids = a;
  const auto T = [&](size_t i) { return N(a[i]).type; };
  const auto num = [&](size_t i, int dim, const char* what) { return Expect(a[i], *e.args[i], Base::kNum, dim, what); };
  if (f == "dot" || f == "dist") {
    nargs(2, 2);
    num(0, 0, "the first argument");
    num(1, T(0).dim, "the second argument");
    n.op = f == "dot" ? Op::kDot : Op::kDist;
    n.type = {Base::kNum, 1, Geo::kPlain};
  } else if (f == "cross") {
    nargs(2, 2);
    num(0, 3, "cross()'s first argument");
    num(1, 3, "cross()'s second argument");
    n.op = Op::kCross;
    n.type = {Base::kNum, 3, T(0).geo == Geo::kVector && T(1).geo == Geo::kVector ? Geo::kVector : Geo::kPlain};
  } else if (f == "norm") {
    nargs(1, 1);
    num(0, 0, "norm()'s argument");
    n.op = Op::kNorm;
    n.type = {Base::kNum, 1, Geo::kPlain};
  } else if (f == "abs" || f == "sqrt" || f == "sin" || f == "cos" || f == "tanh" || f == "step") {
    nargs(1, 1);
    const Type t = num(0, 0, (f + "()'s argument").c_str());
    n.op = f == "abs" ? Op::kAbs : f == "sqrt" ? Op::kSqrt : f == "sin" ? Op::kSin : f == "cos" ? Op::kCos
           : f == "tanh" ? Op::kTanh : Op::kStep;
    n.type = {Base::kNum, t.dim, Geo::kPlain};
  } else if (f == "atan2") {
    nargs(2, 2);
    num(0, 1, "atan2()'s first argument (y)");
    num(1, 1, "atan2()'s second argument (x)");
    n.op = Op::kAtan2;
    n.type = {Base::kNum, 1, Geo::kPlain};
  } else if (f == "min" || f == "max") {
    nargs(2, 2);
    const Type t0 = num(0, 0, "the first argument"), t1 = num(1, 0, "the second argument");
    if (t0.dim != t1.dim && t0.dim != 1 && t1.dim != 1)
      Fail("dimension-mismatch", At(e) + f + "() of a " + TypeName(t0) + " and a " + TypeName(t1));
    n.op = f == "min" ? Op::kMin : Op::kMax;
    n.type = {Base::kNum, std::max(t0.dim, t1.dim), Geo::kPlain};
  } else if (f == "clip") {
    nargs(3, 3);
    const Type t = num(0, 0, "clip()'s value");
    for (size_t i = 1; i < 3; ++i) {
      const Type b = num(i, 0, i == 1 ? "clip()'s lower bound" : "clip()'s upper bound");
      if (b.dim != 1 && b.dim != t.dim)
        Fail("dimension-mismatch", At(*e.args[i]) + "clip()'s bounds must be numbers or match the value's dimension " +
                                       std::to_string(t.dim));
    }
    n.op = Op::kClip;
    n.type = {Base::kNum, t.dim, Geo::kPlain};
  } else if (f == "P_xy") {
    nargs(1, 1);
    const Type t = num(0, 3, "P_xy()'s argument");
    n.op = Op::kPxy;
    n.type = {Base::kNum, 3, t.geo};
  } else if (f == "rotate") {
    nargs(2, 2);
    Expect(a[0], *e.args[0], Base::kQuat, 4, "rotate()'s first argument");
    const Type v = num(1, 3, "rotate()'s second argument");
    n.op = Op::kRotate;
    n.type = {Base::kNum, 3, v.geo == Geo::kVector ? Geo::kVector : Geo::kPlain};
  } else if (f == "conj") {
    nargs(1, 1);
    Expect(a[0], *e.args[0], Base::kQuat, 4, "conj()'s argument");
    n.op = Op::kConj;
    n.type = {Base::kQuat, 4, Geo::kPlain};
  } else if (f == "yaw") {
    nargs(1, 1);
    Expect(a[0], *e.args[0], Base::kQuat, 4, "yaw()'s argument");
    n.op = Op::kYawOfQuat;
    n.type = {Base::kNum, 1, Geo::kPlain};
  } else if (f == "angle") {
    nargs(1, 1);
    Expect(a[0], *e.args[0], Base::kYaw, 2, "angle()'s argument");
    n.op = Op::kAngle;
    n.type = {Base::kNum, 1, Geo::kPlain};
  } else if (f == "select") {
    nargs(3, 3);
    Expect(a[0], *e.args[0], Base::kBool, 1, "select()'s condition");
    const Type t1 = T(1), t2 = T(2);
    if (t1.base != t2.base || t1.dim != t2.dim)
      Fail("dimension-mismatch", At(e) + "select()'s branches differ: " + TypeName(t1) + " and " + TypeName(t2));
    n.op = Op::kSelect;
    n.type = {t1.base, t1.dim, t1.geo == t2.geo ? t1.geo : Geo::kPlain};
  } else {
    APPL_DEMAND(false, "function ", f, " listed but not built");
  }
  return Add(std::move(n));
}

int Compiler::BuildMethod(const Expr& e) {
  const Expr& obj = *e.args[0];
  if (obj.kind != Expr::Kind::kName)
    Fail("type", At(e) + "methods exist on frames only (e.g. C.point(p)); '." + e.name + "(...)' follows an expression");
  const int f = Frame(obj.name, obj);
  static const std::set<std::string> methods = {"point", "vec", "world_point", "world_vec"};
  if (!methods.count(e.name))
    Fail("unknown-name", At(e) + "frames have the methods point, vec, world_point and world_vec, not " + e.name);
  if (e.args.size() != 2)
    Fail("syntax", At(e) + obj.name + "." + e.name + "() takes 1 argument, got " + std::to_string(e.args.size() - 1));
  const int a = Build(*e.args[1]);
  const Type t = Expect(a, *e.args[1], Base::kNum, 3, obj.name + "." + e.name + "()'s argument");
  const bool world = f == 0;
  Node n;
  n.kids = {a};
  n.k = f;
  if (e.name == "point") {
    if (t.geo == Geo::kVector)
      Fail("frame-mismatch", At(e) + obj.name + ".point() expects a world point, got a world vector; use " + obj.name +
                                 ".vec() for directions and differences");
    n.op = Op::kFramePoint;
    n.type = {Base::kNum, 3, world ? t.geo : Geo::kPlain};
  } else if (e.name == "vec") {
    if (t.geo == Geo::kPoint)
      Fail("frame-mismatch", At(e) + obj.name + ".vec() expects a world vector, got a world point; use " + obj.name +
                                 ".point() for positions");
    n.op = Op::kFrameVec;
    n.type = {Base::kNum, 3, world ? t.geo : Geo::kPlain};
  } else {
    if (t.geo != Geo::kPlain && !world)
      Fail("frame-mismatch", At(e) + obj.name + "." + e.name + "() expects coordinates in frame " + obj.name +
                                 ", got a value already in world coordinates");
    n.op = e.name == "world_point" ? Op::kFrameWorldPoint : Op::kFrameWorldVec;
    n.type = {Base::kNum, 3, e.name == "world_point" ? Geo::kPoint : Geo::kVector};
  }
  return Add(std::move(n));
}

int Compiler::Frame(const std::string& name, const Expr& at) {
  if (name == "world") return 0;
  auto it = frame_ids_.find(name);
  if (it != frame_ids_.end()) return it->second;
  if (!frame_json_.count(name)) {
    std::vector<std::string> known = {"world"};
    for (const auto& [k, v] : frame_json_) known.push_back(k);
    Fail("unknown-name", At(at) + "unknown frame '" + name + "' (frames: " + Join(known, ", ") + ")");
  }
  if (frames_busy_.count(name)) Fail("cycle", At(at) + "frame '" + name + "' is defined in terms of itself");
  frames_busy_.insert(name);
  try {
    const int id = CompileFrame(name);
    frames_busy_.erase(name);
    return id;
  } catch (const Failure& f) {
    frames_busy_.erase(name);
    Fail(f.rule, At(at) + "in frame '" + name + "': " + f.message);
  }
}

int Compiler::CompileFrame(const std::string& name) {
  const nlohmann::json& j = frame_json_.at(name);
  const std::string what = "frame '" + name + "'";
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    Fail("missing-key", what + " needs a string \"type\": world, point, pose, yaw, tcp or switch");
  const std::string type = j["type"].get<std::string>();
  FrameDef fr;
  fr.name = name;
  const auto point_expr = [&](const std::string& text, const char* key) {
    const int id = Compile(text);
    const Type t = N(id).type;
    if (t.base != Base::kNum || t.dim != 3 || t.geo == Geo::kVector)
      Fail("type", what + "." + key + " must be a world point, got " + TypeName(t));
    return id;
  };
  if (type == "world") {
    Keys(j, what, {"type"}, {});
    fr.kind = FrameDef::Kind::kWorld;
  } else if (type == "point" || type == "pose" || type == "yaw" || type == "tcp") {
    if (type == "point") Keys(j, what, {"type", "origin"}, {"origin"});
    if (type == "pose") Keys(j, what, {"type", "origin", "quat"}, {"origin", "quat"});
    if (type == "yaw") Keys(j, what, {"type", "origin", "yaw"}, {"origin", "yaw"});
    if (type == "tcp") Keys(j, what, {"type", "origin", "quat"}, {});
    fr.kind = type == "point" ? FrameDef::Kind::kPoint : type == "yaw" ? FrameDef::Kind::kYaw : FrameDef::Kind::kPose;
    std::string origin = j.contains("origin") ? Str(j, "origin", what) : "";
    std::string orient = j.contains("quat") ? Str(j, "quat", what) : j.contains("yaw") ? Str(j, "yaw", what) : "";
    if (type == "tcp") {
      if (origin.empty()) {
        if (p_.obs.Has("hand_pos")) origin = "hand_pos";
        else if (p_.obs.Has("tcp_pos")) origin = "tcp_pos";
        else Fail("unknown-field", what + ": the schema has no hand_pos or tcp_pos field; give \"origin\"");
      }
      if (orient.empty() && p_.obs.Has("tcp_quat")) orient = "tcp_quat";
    }
    fr.origin = point_expr(origin, "origin");
    if (!orient.empty()) {
      fr.orient = Compile(orient);
      const Type t = N(fr.orient).type;
      const bool ok = type == "yaw" ? (t.base == Base::kYaw || (t.base == Base::kNum && t.dim == 1))
                                    : t.base == Base::kQuat;
      if (!ok)
        Fail("type", what + (type == "yaw" ? ".yaw must be a yaw field (cos, sin) or an angle in radians, got "
                                           : ".quat must be a quaternion, got ") + TypeName(t));
    }
  } else if (type == "switch") {
    Keys(j, what, {"type", "when", "then", "else"}, {"when", "then", "else"});
    fr.kind = FrameDef::Kind::kSwitch;
    fr.when = Compile(Str(j, "when", what));
    if (N(fr.when).type.base != Base::kBool)
      Fail("type", what + ".when must be a condition, got " + TypeName(N(fr.when).type));
    Expr dummy;
    dummy.kind = Expr::Kind::kName;
    fr.then_frame = Frame(Str(j, "then", what), dummy);
    fr.else_frame = Frame(Str(j, "else", what), dummy);
  } else {
    Fail("type", what + ": unknown type '" + type + "' (known: world, point, pose, yaw, tcp, switch)");
  }
  for (int node : {fr.origin, fr.orient, fr.when}) {
    if (node < 0) continue;
    // Frames place inputs and actions at run time, where no future exists.
    if (N(node).future)
      Fail("non-causal", what + " reads future(...); frames are evaluated at run time, so they must be causal");
    fr.cost += N(node).cost;
    fr.height = std::max(fr.height, 1 + N(node).height);
  }
  for (int f : {fr.then_frame, fr.else_frame}) {
    if (f < 0) continue;
    fr.cost = std::max(fr.cost, N(fr.when).cost + p_.frames[f].cost);
    fr.height = std::max(fr.height, 1 + p_.frames[f].height);
  }
  if (fr.height > kMaxHeight) Fail("range", what + " nests deeper than " + std::to_string(kMaxHeight) + " levels");
  if (fr.cost > kMaxCost) Fail("range", what + " costs more than " + std::to_string(static_cast<long>(kMaxCost)) +
                                            " node evaluations");
  p_.frames.push_back(fr);
  const int id = static_cast<int>(p_.frames.size()) - 1;
  frame_ids_[name] = id;
  return id;
}

// ---------------------------------------------------------------------------------------
// Analysis

void Compiler::FrameDeps(int f, std::set<std::string>& fields, std::set<std::string>& frames, int& lookback,
                         bool& latched, bool origin) const {
  const FrameDef& fr = p_.frames[f];
  if (f != 0) frames.insert(fr.name);
  for (int id : {origin ? fr.origin : -1, fr.orient, fr.when})
    if (id >= 0) Deps(id, fields, frames, lookback, latched);
  for (int g : {fr.then_frame, fr.else_frame})
    if (g >= 0) FrameDeps(g, fields, frames, lookback, latched, origin);
}

void Compiler::Deps(int id, std::set<std::string>& fields, std::set<std::string>& frames, int& lookback,
                    bool& latched) const {
  const Node& n = N(id);
  if (n.op == Op::kField) {
    for (const auto& f : p_.obs.fields())
      if (p_.obs.OffsetOf(f.name) == n.offset) fields.insert(f.name);
    if (const int af = ArgFieldAt(n.offset); af >= 0) fields.insert(p_.arg_fields[af].name);
  } else if (n.op == Op::kObs) {
    for (const auto& f : p_.obs.fields()) fields.insert(f.name);
  } else if (n.op == Op::kLatchCall || n.op == Op::kLatchChunk) {
    latched = true;
  } else if (n.op == Op::kFramePoint || n.op == Op::kFrameVec || n.op == Op::kFrameWorldPoint ||
             n.op == Op::kFrameWorldVec) {
    int lb = 0;
    FrameDeps(n.k, fields, frames, lb, latched, n.op == Op::kFramePoint || n.op == Op::kFrameWorldPoint);
    lookback = std::max(lookback, lb);
  }
  int deepest = 0;
  for (int k : n.kids) {
    int lb = 0;
    Deps(k, fields, frames, lb, latched);
    deepest = std::max(deepest, lb);
  }
  lookback = std::max(lookback, deepest + (n.op == Op::kPrev ? n.k : 0));
}

// How a value responds when the points at `moved` (observation offsets of point fields)
// all translate by one offset.
Motion Compiler::Moves(int id, const std::set<int>& moved) const {
  const Node& n = N(id);
  using M = Motion;
  std::vector<M> k;
  for (int c : n.kids) k.push_back(Moves(c, moved));
  const auto all_inv = [&] {
    return std::all_of(k.begin(), k.end(), [](M m) { return m == M::kInvariant; });
  };
  switch (n.op) {
    case Op::kConst: return M::kInvariant;
    case Op::kField: {
      if (n.offset < p_.obs.dim()) return moved.count(n.offset) ? M::kCovariant : M::kInvariant;
      // An argument field moves with the object the call names: for every object it may
      // name alike, or the motion depends on the call.  Numbers and instructions have no
      // sources and never move.
      const std::vector<int>& sources = p_.arg_field_defs[ArgFieldAt(n.offset)].sources;
      const auto count = std::count_if(sources.begin(), sources.end(), [&](int o) { return moved.count(o) > 0; });
      if (count == 0) return M::kInvariant;
      return count == static_cast<std::ptrdiff_t>(sources.size()) ? M::kCovariant : M::kVariant;
    }
    case Op::kObs: return moved.empty() ? M::kInvariant : M::kVariant;
    case Op::kPrev:
    case Op::kLatchChunk:
    case Op::kLatchCall:
    case Op::kFuture: return k[0];
    case Op::kAdd:
      if (all_inv()) return M::kInvariant;
      if ((k[0] == M::kCovariant) != (k[1] == M::kCovariant) && k[0] != M::kVariant && k[1] != M::kVariant)
        return M::kCovariant;
      return M::kVariant;
    case Op::kSub:
      if (all_inv()) return M::kInvariant;
      if (k[0] == M::kCovariant && k[1] == M::kCovariant) return M::kInvariant;
      if (k[0] == M::kCovariant && k[1] == M::kInvariant) return M::kCovariant;
      return M::kVariant;
    case Op::kSelect:
      if (k[0] != M::kInvariant) return M::kVariant;
      return k[1] == k[2] ? k[1] : M::kVariant;
    case Op::kFramePoint:
    case Op::kFrameVec:
    case Op::kFrameWorldPoint:
    case Op::kFrameWorldVec: {
      bool orient_variant = false;
      const M o = FrameOriginMoves(n.k, moved, orient_variant);
      if (orient_variant || o == M::kVariant) return M::kVariant;
      if (n.op == Op::kFrameVec || n.op == Op::kFrameWorldVec) return k[0] == M::kInvariant ? M::kInvariant : M::kVariant;
      if (n.op == Op::kFramePoint) return k[0] == o ? M::kInvariant : M::kVariant;
      return k[0] == M::kInvariant ? o : M::kVariant;  // world_point: moves with the origin
    }
    default: return all_inv() ? M::kInvariant : M::kVariant;
  }
}

Motion Compiler::FrameOriginMoves(int f, const std::set<int>& moved, bool& orient_variant) const {
  const FrameDef& fr = p_.frames[f];
  if (fr.kind == FrameDef::Kind::kWorld) return Motion::kInvariant;
  if (fr.kind == FrameDef::Kind::kSwitch) {
    if (Moves(fr.when, moved) != Motion::kInvariant) orient_variant = true;
    const Motion a = FrameOriginMoves(fr.then_frame, moved, orient_variant);
    const Motion b = FrameOriginMoves(fr.else_frame, moved, orient_variant);
    return a == b ? a : Motion::kVariant;
  }
  if (fr.orient >= 0 && Moves(fr.orient, moved) != Motion::kInvariant) orient_variant = true;
  return fr.origin >= 0 ? Moves(fr.origin, moved) : Motion::kInvariant;
}

}  // namespace appl::prior::detail
