// The prior-program compiler: JSON structure checks, name resolution, type checking,
// causality, invertibility, static translation-invariance (for augmentations), and the
// layout of inputs, gates, encoders, auxiliary heads and codecs.
#include <algorithm>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>

#include "appl/core/hash.h"
#include "appl/core/strings.h"
#include "appl/prior/expr.h"
#include "internal.h"

namespace appl::prior {

// ---------------------------------------------------------------------------------------
// Diagnostics

nlohmann::json Diagnostic::ToJson() const {
  return {{"program", program}, {"path", path}, {"value", value}, {"rule", rule}, {"message", message}};
}

std::string Diagnostic::ToString() const {
  std::string out = program + ": " + (path.empty() ? "/" : path) + ": " + message + " [rule " + rule;
  if (!value.empty()) out += "; value " + value;
  return out + "]";
}

namespace {
std::string JoinDiagnostics(const std::vector<Diagnostic>& d) {
  std::vector<std::string> lines;
  for (const auto& x : d) lines.push_back(x.ToString());
  return Join(lines, "\n");
}
}  // namespace

ProgramError::ProgramError(std::vector<Diagnostic> diagnostics)
    : Error(JoinDiagnostics(diagnostics)), diagnostics_(std::move(diagnostics)) {}

nlohmann::json ProgramError::ToJson() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& d : diagnostics_) out.push_back(d.ToJson());
  return out;
}

nlohmann::json StateHistoryProgram(const std::string& task, int n_obs_steps) {
  APPL_CHECK(n_obs_steps >= 1 && n_obs_steps <= 16, "state-history program: n_obs_steps ", n_obs_steps,
             " is outside [1, 16]");
  nlohmann::json inputs = nlohmann::json::array();
  for (int k = n_obs_steps - 1; k >= 1; --k) {
    inputs.push_back({{"name", "obs_" + std::to_string(k) + "_back"},
                      {"expr", k == 1 ? std::string("prev(obs)") : "prev(obs, " + std::to_string(k) + ")"}});
  }
  inputs.push_back({{"name", "obs_now"}, {"expr", "obs"}});
  return {{"id", task + ".B0"},
          {"task", task},
          {"summary", "the standardized history of the last " + std::to_string(n_obs_steps) +
                          " observations, every field, native actions (vanilla Diffusion Policy)"},
          {"inputs", inputs}};
}

std::vector<std::string> WorldPointFields(const ObservationSchema& obs) {
  std::vector<std::string> out;
  for (const auto& f : obs.fields())
    if (f.kind == FieldKind::kPoint && f.frame == "world") out.push_back(f.name);
  return out;
}

namespace detail {
namespace {

// One failure inside an expression or a section: turned into a Diagnostic by the caller.
struct Failure {
  std::string rule, message;
};

[[noreturn]] void Fail(std::string rule, std::string message) {
  throw Failure{std::move(rule), std::move(message)};
}

// The length of the valid UTF-8 sequence starting at s[i], or 0 when it is not one
// (overlong forms, surrogates and code points above U+10FFFF are invalid).
size_t Utf8SequenceLength(const std::string& s, size_t i) {
  const auto b = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  if (c < 0x80) return 1;
  size_t n = 0;
  unsigned cp = 0;
  if (c >= 0xC2 && c <= 0xDF) n = 2, cp = c & 0x1F;
  else if (c >= 0xE0 && c <= 0xEF) n = 3, cp = c & 0x0F;
  else if (c >= 0xF0 && c <= 0xF4) n = 4, cp = c & 0x07;
  else return 0;
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b(i + k) & 0x3F);
  }
  if ((n == 3 && cp < 0x800) || (n == 4 && (cp < 0x10000 || cp > 0x10FFFF)) || (cp >= 0xD800 && cp <= 0xDFFF))
    return 0;
  return n;
}

// The byte offset of the first invalid UTF-8 sequence in s, or npos.
size_t FirstInvalidUtf8(const std::string& s) {
  for (size_t i = 0; i < s.size();) {
    const size_t n = Utf8SequenceLength(s, i);
    if (n == 0) return i;
    i += n;
  }
  return std::string::npos;
}

// A JSON value as diagnostic text: never throws (bytes that are not UTF-8 are shown as
// U+FFFD) and is cut to at most `max` bytes on a character boundary.
std::string Show(const nlohmann::json& j, size_t max = std::string::npos) {
  std::string text = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() <= max) return text;
  size_t n = max;
  while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;
  return text.substr(0, n);
}

constexpr int kMaxJsonDepth = 64;  // programs nest a few levels; deeper input is refused

// Walks the keys and strings of j. Returns true, with the JSON pointer of the place in
// *where and the rule in *rule, at the first key or string that is not valid UTF-8
// ("encoding") or the first value nested deeper than kMaxJsonDepth ("range").  Programs
// parsed from text are valid UTF-8; a program built in memory may not be.
bool FindBadJson(const nlohmann::json& j, const std::string& path, int depth, std::string* where, std::string* rule) {
  if (depth > kMaxJsonDepth) {
    *where = path;
    *rule = "range";
    return true;
  }
  if (j.is_string()) {
    if (FirstInvalidUtf8(j.get_ref<const std::string&>()) == std::string::npos) return false;
    *where = path;
    *rule = "encoding";
    return true;
  }
  if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i)
      if (FindBadJson(j[i], path + "/" + std::to_string(i), depth + 1, where, rule)) return true;
  } else if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (FirstInvalidUtf8(it.key()) != std::string::npos) {
        *where = path;
        *rule = "encoding";
        return true;
      }
      if (FindBadJson(it.value(), path + "/" + it.key(), depth + 1, where, rule)) return true;
    }
  }
  return false;
}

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
      "latch", "future"};
  return names;
}

const std::regex& NameRe() {
  static const std::regex re("[A-Za-z_][A-Za-z0-9_]*");
  return re;
}

constexpr double kMaxCost = 2e5;
constexpr size_t kMaxDiagnostics = 50;
constexpr int kMaxHeight = 400;
constexpr size_t kMaxNodes = 500000;

// Translation behaviour of a value when a group of world points moves by the same offset:
// unchanged, moves with it (a point), or anything else.
enum class Motion { kInvariant, kCovariant, kVariant };

class Compiler {
 public:
  Compiler(Impl& p, std::string name) : p_(p), name_(std::move(name)) {}

  void Run(const nlohmann::json& j);

 private:
  struct Let {
    std::string text;
    ExprPtr ast;
    bool busy = false;
    bool failed = false;  ///< did not type-check: later uses fail at once
  };

  // --- diagnostics -----------------------------------------------------------------
  void Report(const std::string& path, const std::string& rule, const std::string& value,
              const std::string& message) {
    if (diags_.size() < kMaxDiagnostics) {
      diags_.push_back(Diagnostic{name_, path, value, rule, message});
    } else if (diags_.size() == kMaxDiagnostics) {
      diags_.push_back(Diagnostic{name_, "", "", "too-many-errors",
                                  "more problems follow; fix these first (at most " +
                                      std::to_string(kMaxDiagnostics) + " are reported)"});
    }
  }
  template <typename F>
  bool Try(const std::string& path, const std::string& value, F&& f) {
    try {
      f();
      return true;
    } catch (const Failure& e) {
      Report(path, e.rule, value, e.message);
    } catch (const Error& e) {
      Report(path, "syntax", value, e.what());
    }
    return false;
  }

  // --- JSON helpers ----------------------------------------------------------------
  static void Keys(const nlohmann::json& j, const std::string& what, std::set<std::string> allowed,
                   std::set<std::string> required) {
    if (!j.is_object()) Fail("type", what + " must be a JSON object, got " + std::string(j.type_name()));
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!allowed.count(it.key())) {
        Fail("unknown-key", "unknown key '" + it.key() + "' in " + what + " (allowed: " +
                                Join(std::vector<std::string>(allowed.begin(), allowed.end()), ", ") + ")");
      }
    }
    for (const auto& r : required)
      if (!j.contains(r)) Fail("missing-key", what + " needs the key '" + r + "'");
  }
  static std::string Str(const nlohmann::json& j, const std::string& key, const std::string& what) {
    if (!j.at(key).is_string())
      Fail("type", what + "." + key + " must be a string, got " + std::string(j.at(key).type_name()));
    return j.at(key).get<std::string>();
  }
  static double Num(const nlohmann::json& j, const std::string& key, const std::string& what, double lo,
                    double hi) {
    const auto& v = j.at(key);
    if (!v.is_number()) Fail("type", what + "." + key + " must be a number, got " + std::string(v.type_name()));
    const double x = v.get<double>();
    if (!(x >= lo && x <= hi))
      Fail("range", what + "." + key + " = " + FormatDouble(x) + " is outside [" + FormatDouble(lo) + ", " +
                        FormatDouble(hi) + "]");
    return x;
  }
  static std::vector<int> Widths(const nlohmann::json& j, const std::string& key, const std::string& what) {
    std::vector<int> out;
    if (!j.contains(key)) return out;
    const auto& v = j.at(key);
    if (!v.is_array()) Fail("type", what + "." + key + " must be an array of layer widths");
    if (v.size() > 4) Fail("range", what + "." + key + " has " + std::to_string(v.size()) + " layers; at most 4");
    for (const auto& w : v) {
      if (!w.is_number_integer() || w.get<int64_t>() < 1 || w.get<int64_t>() > 512)
        Fail("range", what + "." + key + ": layer width " + Show(w) + " must be an integer in [1, 512]");
      out.push_back(w.get<int>());
    }
    return out;
  }
  static void CheckName(const std::string& name, const std::string& what) {
    if (!std::regex_match(name, NameRe()))
      Fail("syntax", what + " '" + name + "' is not a name (letters, digits, '_'; not starting with a digit)");
  }

  // --- expressions -----------------------------------------------------------------
  int Add(Node n) {
    n.slot = p_.scratch;
    p_.scratch += n.type.dim;
    n.cost = 1;
    n.height = 1;
    for (int k : n.kids) {
      n.future = n.future || p_.nodes[k].future;
      n.cost += p_.nodes[k].cost;
      n.height = std::max(n.height, 1 + p_.nodes[k].height);
    }
    if (n.op == Op::kFramePoint || n.op == Op::kFrameVec || n.op == Op::kFrameWorldPoint || n.op == Op::kFrameWorldVec) {
      n.cost += p_.frames[n.k].cost;
      n.height = std::max(n.height, 1 + p_.frames[n.k].height);
    }
    if (n.height > kMaxHeight)
      Fail("range", "expressions nest deeper than " + std::to_string(kMaxHeight) +
                        " levels once lets and frames are expanded");
    // Lets are expanded at every use and frames evaluated at every method call, so a small
    // program can describe an enormous computation; both are bounded.
    if (n.cost > kMaxCost)
      Fail("range", "an expression here costs more than " + std::to_string(static_cast<long>(kMaxCost)) +
                        " node evaluations (lets expand at every use; frames evaluate at every method call)");
    if (p_.nodes.size() >= kMaxNodes)
      Fail("range", "the program expands to more than " + std::to_string(kMaxNodes) + " expression nodes");
    p_.nodes.push_back(std::move(n));
    return static_cast<int>(p_.nodes.size()) - 1;
  }
  const Node& N(int id) const { return p_.nodes[id]; }
  static std::string At(const Expr& e) { return "at column " + std::to_string(e.pos + 1) + ": "; }

  int Compile(const std::string& text) {
    ExprPtr ast;
    try {
      ast = ParseExpr(text);
    } catch (const Error& e) {
      Fail("syntax", e.what());
    }
    return Build(*ast);
  }

  // A compiled expression at a site with causality and type demands.
  int Site(const std::string& path, const std::string& text, bool allow_future, const char* what) {
    int id = -1;
    Try(path, text, [&] {
      id = Compile(text);
      if (!allow_future && N(id).future)
        Fail("non-causal", std::string(what) +
                               " reads future(...); future values exist only in training data, so they "
                               "are allowed in auxiliary targets and masks only");
    });
    return id;
  }

  int Build(const Expr& e);
  int BuildCall(const Expr& e);
  int BuildMethod(const Expr& e);
  int BuildBinary(const Expr& e);
  int Frame(const std::string& name, const Expr& at);
  int CompileFrame(const std::string& name);

  Type Expect(int id, const Expr& e, Base base, int dim, const std::string& what) const {
    const Type& t = N(id).type;
    if (t.base != base || (dim > 0 && t.dim != dim)) {
      Type want{base, dim > 0 ? dim : 1, Geo::kPlain};
      Fail(t.base != base ? "type" : "dimension-mismatch",
           At(e) + what + " must be " + (dim > 0 ? TypeName(want) : std::string("a number or vector")) +
               ", got " + TypeName(t));
    }
    return t;
  }

  // --- analysis --------------------------------------------------------------------
  void Deps(int id, std::set<std::string>& fields, std::set<std::string>& frames, int& lookback,
            bool& latched) const;
  // `origin`: whether the use reads the frame's origin (points) or only its axes (vectors).
  void FrameDeps(int f, std::set<std::string>& fields, std::set<std::string>& frames, int& lookback,
                 bool& latched, bool origin = true) const;
  Motion Moves(int id, const std::set<int>& moved_offsets) const;
  Motion FrameOriginMoves(int f, const std::set<int>& moved, bool& orient_variant) const;

  // --- sections --------------------------------------------------------------------
  void Frames(const nlohmann::json& j);
  void Lets(const nlohmann::json& j);  // registers (parses) the lets
  void CheckLets();                    // type-checks them (after the frames exist)
  void Inputs(const nlohmann::json& j);
  void Gates(const nlohmann::json& j);
  void Encoders(const nlohmann::json& j);
  void Aux(const nlohmann::json& j);
  void Action(const nlohmann::json& j);
  void Augment(const nlohmann::json& j);

  Impl& p_;
  std::string name_;
  std::vector<Diagnostic> diags_;
  std::map<std::string, Let> lets_;
  std::map<std::string, nlohmann::json> frame_json_;
  std::map<std::string, int> frame_ids_;
  std::set<std::string> frames_busy_;
  int depth_ = 0;
};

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
      if (p_.obs.Has(e.name)) {
        const FieldSpec& f = p_.obs.Field(e.name);
        Node n;
        n.op = Op::kField;
        n.offset = p_.obs.OffsetOf(e.name);
        switch (f.kind) {
          case FieldKind::kPoint: n.type = {Base::kNum, 3, f.frame == "world" ? Geo::kPoint : Geo::kPlain}; break;
          case FieldKind::kVector: n.type = {Base::kNum, 3, f.frame == "world" ? Geo::kVector : Geo::kPlain}; break;
          case FieldKind::kQuat: n.type = {Base::kQuat, 4, Geo::kPlain}; break;
          case FieldKind::kYaw: n.type = {Base::kYaw, 2, Geo::kPlain}; break;
          case FieldKind::kScalar: n.type = {Base::kNum, f.dim, Geo::kPlain}; break;
        }
        return Add(std::move(n));
      }
      if (frame_json_.count(e.name) || e.name == "world")
        Fail("type", At(e) + "'" + e.name + "' is a frame, not a value; use " + e.name + ".point(p), " + e.name +
                         ".vec(v), " + e.name + ".world_point(p) or " + e.name + ".world_vec(v)");
      if (FunctionNames().count(e.name)) Fail("syntax", At(e) + "'" + e.name + "' is a function; call it");
      std::vector<std::string> names;
      for (const auto& f : p_.obs.fields()) names.push_back(f.name);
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
    case Op::kField: return moved.count(n.offset) ? M::kCovariant : M::kInvariant;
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

// ---------------------------------------------------------------------------------------
// Sections

void Compiler::Frames(const nlohmann::json& j) {
  if (!j.is_object()) {
    Report("/frames", "type", Show(j, 80), "\"frames\" must be an object {name: frame}");
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    Try("/frames/" + it.key(), it.key(), [&] {
      CheckName(it.key(), "frame name");
      if (it.key() == "world" || it.key() == "obs" || p_.obs.Has(it.key()) || FunctionNames().count(it.key()) ||
          lets_.count(it.key()))
        Fail("duplicate", "frame name '" + it.key() + "' is already a field, let, function or built-in name");
    });
    frame_json_[it.key()] = it.value();
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    Try("/frames/" + it.key(), Show(it.value(), 120), [&] {
      Expr at;
      at.kind = Expr::Kind::kName;
      at.pos = -1;
      try {
        Frame(it.key(), at);
      } catch (const Failure& f) {
        // Frame() prefixes "at column 0: in frame 'X': "; keep only the reason here.
        const std::string prefix = "at column 0: in frame '" + it.key() + "': ";
        Fail(f.rule, f.message.rfind(prefix, 0) == 0 ? f.message.substr(prefix.size()) : f.message);
      }
    });
  }
}

void Compiler::Lets(const nlohmann::json& j) {
  if (!j.is_object()) {
    Report("/let", "type", Show(j, 80), "\"let\" must be an object {name: expression}");
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    Let let;
    Try("/let/" + it.key(), Show(it.value(), 120), [&] {
      CheckName(it.key(), "let name");
      if (it.key() == "obs" || p_.obs.Has(it.key()) || FunctionNames().count(it.key()) || it.key() == "world")
        Fail("duplicate", "let name '" + it.key() + "' is already a field, function or built-in name");
      if (!it.value().is_string()) Fail("type", "a let's value must be an expression string");
      let.text = it.value().get<std::string>();
      try {
        let.ast = ParseExpr(let.text);
      } catch (const Error& e) {
        Fail("syntax", e.what());
      }
    });
    lets_[it.key()] = std::move(let);
  }
}

void Compiler::CheckLets() {
  // Type-check every let once, so an unused broken let is still reported.
  for (auto& entry : lets_) {  // (no structured binding: lambdas capture `let`)
    const std::string& name = entry.first;
    Let& let = entry.second;
    if (!let.ast) continue;
    const bool ok = Try("/let/" + name, let.text, [&] {
      let.busy = true;
      try {
        Build(*let.ast);
      } catch (...) {
        let.busy = false;
        throw;
      }
      let.busy = false;
    });
    let.failed = !ok;  // reported here once; later uses fail at once
  }
}

void Compiler::Inputs(const nlohmann::json& j) {
  if (!j.is_array() || j.empty()) {
    Report("/inputs", "type", Show(j, 80), "\"inputs\" must be a non-empty array of {name, expr}");
    return;
  }
  std::set<std::string> names;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string path = "/inputs/" + std::to_string(i);
    InputSpec in;
    int root = -1;
    if (!Try(path, Show(j[i], 120), [&] {
          Keys(j[i], "input", {"name", "expr", "note"}, {"name", "expr"});
          in.name = Str(j[i], "name", "input");
          CheckName(in.name, "input name");
          if (!names.insert(in.name).second) Fail("duplicate", "input name '" + in.name + "' is used twice");
          in.expr = Str(j[i], "expr", "input");
          if (j[i].contains("note")) in.note = Str(j[i], "note", "input");
        }))
      continue;
    root = Site(path + "/expr", in.expr, false, "an input");
    if (root < 0) continue;
    Node& n = p_.nodes[root];
    if (n.type.base == Base::kBool) {
      n.type.base = Base::kNum;  // a condition enters as 0 / 1
    }
    in.dim = n.type.dim;
    in.offset = p_.input_dim;
    p_.input_dim += in.dim;
    std::set<std::string> fields, frames;
    Deps(root, fields, frames, in.lookback, in.latched);
    in.fields.assign(fields.begin(), fields.end());
    in.frames.assign(frames.begin(), frames.end());
    ExprPtr ast = ParseExpr(in.expr);
    in.canonical = ToString(*ast);
    p_.inputs.push_back(in);
    p_.input_roots.push_back(root);
  }
  if (p_.input_dim > 4096)
    Report("/inputs", "range", std::to_string(p_.input_dim), "the input vector has more than 4096 values");
}

void Compiler::Gates(const nlohmann::json& j) {
  if (!j.is_array()) {
    Report("/gates", "type", Show(j, 80), "\"gates\" must be an array");
    return;
  }
  p_.gate_of_component.assign(p_.input_dim, -1);
  std::set<std::string> names;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string path = "/gates/" + std::to_string(i);
    GateSpec g;
    if (!Try(path, Show(j[i], 120), [&] {
          Keys(j[i], "gate", {"name", "when", "apply_to", "mode", "factor"}, {"name", "when", "apply_to", "mode"});
          g.name = Str(j[i], "name", "gate");
          CheckName(g.name, "gate name");
          if (!names.insert(g.name).second) Fail("duplicate", "gate name '" + g.name + "' is used twice");
          g.when = Str(j[i], "when", "gate");
          const std::string mode = Str(j[i], "mode", "gate");
          if (!Parse(mode, &g.mode)) Fail("type", "gate mode '" + mode + "' is unknown (" + Choices<GateMode>() + ")");
          if (g.mode == GateMode::kZero) {
            if (j[i].contains("factor")) Fail("unknown-key", "mode \"zero\" takes no factor (use mode \"scale\")");
            g.factor = 0;
          } else {
            if (!j[i].contains("factor")) Fail("missing-key", "mode \"scale\" needs a factor");
            g.factor = Num(j[i], "factor", "gate", 0, 1);
          }
          const auto& targets = j[i]["apply_to"];
          if (!targets.is_array() || targets.empty()) Fail("type", "apply_to must be a non-empty array of input names");
          for (const auto& t : targets) {
            if (!t.is_string()) Fail("type", "apply_to holds input names (strings)");
            g.apply_to.push_back(t.get<std::string>());
          }
        }))
      continue;
    const int root = Site(path + "/when", g.when, false, "a gate condition");
    if (root < 0) continue;
    if (!Try(path + "/when", g.when, [&] {
          const Type t = N(root).type;
          if (t.dim != 1 || (t.base != Base::kBool && t.base != Base::kNum))
            Fail("type", "a gate's \"when\" must be a condition or a number in [0, 1], got " + TypeName(t));
          g.smooth = t.base == Base::kNum;
        }))
      continue;
    const int k = static_cast<int>(p_.gates.size());
    for (size_t a = 0; a < g.apply_to.size(); ++a) {
      Try(path + "/apply_to/" + std::to_string(a), g.apply_to[a], [&] {
        auto it = std::find_if(p_.inputs.begin(), p_.inputs.end(),
                               [&](const InputSpec& in) { return in.name == g.apply_to[a]; });
        if (it == p_.inputs.end()) Fail("unknown-name", "gate applies to unknown input '" + g.apply_to[a] + "'");
        for (int c = 0; c < it->dim; ++c) {
          int& slot = p_.gate_of_component[it->offset + c];
          if (slot >= 0) Fail("duplicate", "input '" + it->name + "' is already gated by '" + p_.gates[slot].name + "'");
          slot = k;
        }
      });
    }
    p_.gates.push_back(g);
    p_.gate_roots.push_back(root);
  }
}

void Compiler::Encoders(const nlohmann::json& j) {
  if (!j.is_array()) {
    Report("/encoders", "type", Show(j, 80), "\"encoders\" must be an array");
    return;
  }
  std::set<std::string> names;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string path = "/encoders/" + std::to_string(i);
    Try(path, Show(j[i], 120), [&] {
      EncoderSpec enc;
      if (!j[i].is_object() || !j[i].contains("type")) Fail("missing-key", "an encoder needs \"type\": mlp or relation");
      const std::string type = Str(j[i], "type", "encoder");
      if (!Parse(type, &enc.type)) Fail("type", "encoder type '" + type + "' is unknown (" + Choices<EncoderType>() + ")");
      const bool mlp = enc.type == EncoderType::kMlp;
      if (mlp) Keys(j[i], "mlp encoder", {"name", "type", "inputs", "hidden", "out"}, {"name", "inputs", "out"});
      else Keys(j[i], "relation encoder", {"name", "type", "set", "hidden", "out", "pool"}, {"name", "set", "out", "pool"});
      enc.name = Str(j[i], "name", "encoder");
      CheckName(enc.name, "encoder name");
      if (!names.insert(enc.name).second) Fail("duplicate", "encoder name '" + enc.name + "' is used twice");
      enc.hidden = Widths(j[i], "hidden", "encoder");
      enc.out = static_cast<int>(Num(j[i], "out", "encoder", 1, 512));
      if (enc.out != Num(j[i], "out", "encoder", 1, 512)) Fail("type", "encoder.out must be an integer");
      const auto& list = j[i][mlp ? "inputs" : "set"];
      if (!list.is_array() || list.empty()) Fail("type", "the encoder's input list must be a non-empty array of input names");
      for (const auto& x : list) {
        if (!x.is_string()) Fail("type", "the encoder's input list holds input names (strings)");
        const std::string name = x.get<std::string>();
        auto it = std::find_if(p_.inputs.begin(), p_.inputs.end(), [&](const InputSpec& in) { return in.name == name; });
        if (it == p_.inputs.end()) Fail("unknown-name", "encoder reads unknown input '" + name + "'");
        if (std::find(enc.inputs.begin(), enc.inputs.end(), name) != enc.inputs.end())
          Fail("duplicate", "encoder lists input '" + name + "' twice");
        enc.inputs.push_back(name);
        enc.input_offsets.push_back(it->offset);
        if (mlp) {
          enc.in_dim += it->dim;
        } else {
          if (enc.in_dim != 0 && enc.in_dim != it->dim)
            Fail("dimension-mismatch", "a relation encoder's set members must share one dimension; '" + name + "' has " +
                                           std::to_string(it->dim) + ", the first member " + std::to_string(enc.in_dim));
          enc.in_dim = it->dim;
        }
      }
      if (!mlp) {
        const std::string pool = Str(j[i], "pool", "encoder");
        if (!Parse(pool, &enc.pool)) Fail("type", "pool '" + pool + "' is unknown (" + Choices<Pool>() + ")");
        if (enc.inputs.size() < 2) Fail("range", "a relation encoder needs a set of at least 2 inputs");
      }
      p_.encoders.push_back(enc);
    });
  }
}

void Compiler::Aux(const nlohmann::json& j) {
  if (!j.is_array()) {
    Report("/aux", "type", Show(j, 80), "\"aux\" must be an array");
    return;
  }
  std::set<std::string> names;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string path = "/aux/" + std::to_string(i);
    AuxSpec h;
    if (!Try(path, Show(j[i], 120), [&] {
          Keys(j[i], "auxiliary head", {"name", "from", "target", "mask", "loss", "weight", "hidden"},
               {"name", "from", "target", "loss", "weight"});
          h.name = Str(j[i], "name", "aux");
          CheckName(h.name, "aux name");
          if (!names.insert(h.name).second) Fail("duplicate", "aux name '" + h.name + "' is used twice");
          h.from = Str(j[i], "from", "aux");
          for (size_t e = 0; e < p_.encoders.size(); ++e)
            if (p_.encoders[e].name == h.from) h.from_index = static_cast<int>(e);
          if (h.from_index < 0)
            Fail("unknown-name", "aux head reads from '" + h.from + "', which is not an encoder (heads attach to a "
                                 "learned encoder so their gradient shapes it)");
          h.target = Str(j[i], "target", "aux");
          if (j[i].contains("mask")) h.mask = Str(j[i], "mask", "aux");
          const std::string loss = Str(j[i], "loss", "aux");
          if (!Parse(loss, &h.loss)) Fail("type", "loss '" + loss + "' is unknown (" + Choices<AuxLoss>() + ")");
          h.weight = Num(j[i], "weight", "aux", 1e-6, 100);
          h.hidden = Widths(j[i], "hidden", "aux");
        }))
      continue;
    const int target = Site(path + "/target", h.target, true, "an auxiliary target");
    if (target < 0) continue;
    int mask = -1;
    if (!h.mask.empty()) {
      mask = Site(path + "/mask", h.mask, true, "a mask");
      if (mask < 0) continue;
      if (!Try(path + "/mask", h.mask, [&] {
            if (N(mask).type.base != Base::kBool) Fail("type", "a mask must be a condition, got " + TypeName(N(mask).type));
          }))
        continue;
    }
    if (!Try(path + "/target", h.target, [&] {
          Type& t = p_.nodes[target].type;
          if (t.base == Base::kBool) t.base = Base::kNum;
          if (h.loss == AuxLoss::kBce && t.dim != 1) Fail("dimension-mismatch", "a bce target must be one number in [0, 1]");
        }))
      continue;
    h.dim = N(target).type.dim;
    p_.aux.push_back(h);
    p_.aux_target_roots.push_back(target);
    p_.aux_mask_roots.push_back(mask);
  }
}

void Compiler::Action(const nlohmann::json& j) {
  if (!j.is_object()) {
    Report("/action", "type", Show(j, 80), "\"action\" must be an object {action field: codec}");
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!p_.act.Has(it.key())) {
      std::vector<std::string> names;
      for (const auto& f : p_.act.fields()) names.push_back(f.name);
      Report("/action/" + it.key(), "unknown-field", it.key(),
             "unknown action field '" + it.key() + "' (action fields: " + Join(names, ", ") + ")");
    }
  }
  for (const auto& field : p_.act.fields()) {
    CodecSpec c;
    c.field = field.name;
    c.offset = p_.act.OffsetOf(field.name);
    c.dim = field.dim;
    c.kind = field.kind;
    CodecDef def;
    const std::string path = "/action/" + field.name;
    if (j.contains(field.name)) {
      const nlohmann::json& s = j[field.name];
      bool ok = Try(path, Show(s, 120), [&] {
        if (!s.is_object() || !s.contains("codec")) Fail("missing-key", "a codec needs \"codec\": native, frame, target or residual");
        const std::string codec = Str(s, "codec", "codec");
        if (!Parse(codec, &c.codec)) Fail("type", "codec '" + codec + "' is unknown (" + Choices<Codec>() + ")");
        const bool geometric = field.dim == 3 && (field.kind == FieldKind::kVector || field.kind == FieldKind::kPoint);
        const bool displacement = field.kind == FieldKind::kVector;
        switch (c.codec) {
          case Codec::kNative: Keys(s, "native codec", {"codec"}, {}); break;
          case Codec::kFrame: Keys(s, "frame codec", {"codec", "frame", "at"}, {"frame"}); break;
          case Codec::kTarget:
            if (displacement) Keys(s, "target codec", {"codec", "frame", "origin", "scale", "at"}, {"frame", "origin", "scale"});
            else Keys(s, "target codec", {"codec", "frame", "at"}, {"frame"});
            break;
          case Codec::kResidual:
            Keys(s, "residual codec", {"codec", "frame", "base", "gain", "fitted_gain", "at"}, {"base", "gain"});
            break;
        }
        if ((c.codec == Codec::kFrame || c.codec == Codec::kTarget || s.contains("frame")) && !geometric)
          Fail("not-invertible", "action field '" + field.name + "' (" + std::string(FieldKindName(field.kind)) + ", dim " +
                                     std::to_string(field.dim) + ") has no frame semantics; only 3-D points and "
                                     "vectors can be expressed in a frame");
        if (s.contains("at")) {
          const std::string at = Str(s, "at", "codec");
          if (!Parse(at, &c.at)) Fail("type", "\"at\" must be \"chunk\" or \"step\", got '" + at + "'");
        }
        if (s.contains("frame")) {
          c.frame = Str(s, "frame", "codec");
          Expr at;
          at.kind = Expr::Kind::kName;
          def.frame = Frame(c.frame, at);
        }
        if (c.codec == Codec::kTarget && displacement) {
          c.scale = Num(s, "scale", "codec", -1e3, 1e3);
          if (std::abs(c.scale) < 1e-9) Fail("not-invertible", "scale 0 maps every action to the same target");
        }
        if (c.codec == Codec::kResidual) {
          if (s["gain"].is_string()) {
            if (s["gain"] != "fit") Fail("type", "gain must be a number or \"fit\"");
            c.fit_gain = !s.contains("fitted_gain");
            if (!c.fit_gain) c.gain = Num(s, "fitted_gain", "codec", -1e6, 1e6);
          } else {
            if (s.contains("fitted_gain")) Fail("unknown-key", "fitted_gain belongs to gain \"fit\" only");
            c.gain = Num(s, "gain", "codec", -1e6, 1e6);
          }
        }
      });
      if (!ok) continue;
      if (c.codec == Codec::kTarget && field.kind == FieldKind::kVector) {
        c.origin = s["origin"].get<std::string>();
        def.origin = Site(path + "/origin", c.origin, false, "a codec's origin");
        if (def.origin < 0) continue;
        if (!Try(path + "/origin", c.origin, [&] {
              const Type t = N(def.origin).type;
              if (t.base != Base::kNum || t.dim != 3 || t.geo == Geo::kVector)
                Fail("type", "the target codec's origin must be a world point, got " + TypeName(t));
            }))
          continue;
      }
      if (c.codec == Codec::kResidual) {
        c.base = s["base"].get<std::string>();
        def.base = Site(path + "/base", c.base, false, "a residual's base");
        if (def.base < 0) continue;
        if (!Try(path + "/base", c.base, [&] {
              const Type t = N(def.base).type;
              if (t.base != Base::kNum || t.dim != field.dim)
                Fail("dimension-mismatch", "the residual's base must have the action field's dimension " +
                                               std::to_string(field.dim) + ", got " + TypeName(t));
            }))
          continue;
      }
    }
    using Map = CodecDef::Map;
    def.map = c.codec == Codec::kNative || c.dim != 3 ? Map::kIdentity
              : c.kind == FieldKind::kPoint          ? Map::kPoint
              : c.codec == Codec::kTarget            ? Map::kDisplacedTarget
                                                     : Map::kVector;
    p_.codecs.push_back(c);
    p_.codec_defs.push_back(def);
  }
}

void Compiler::Augment(const nlohmann::json& j) {
  if (!j.is_array()) {
    Report("/augment", "type", Show(j, 80), "\"augment\" must be an array");
    return;
  }
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string path = "/augment/" + std::to_string(i);
    Try(path, Show(j[i], 120), [&] {
      AugmentSpec a;
      Keys(j[i], "augmentation", {"type", "fields", "range"}, {"type", "range"});
      const std::string type = Str(j[i], "type", "augmentation");
      if (!Parse(type, &a.type))
        Fail("type", "augmentation type '" + type + "' is unknown (" + Choices<AugmentType>() + ")");
      const auto& r = j[i]["range"];
      if (!r.is_array() || r.size() != 3) Fail("type", "range must be [x, y, z] in metres");
      for (int k = 0; k < 3; ++k) {
        if (!r[k].is_number() || r[k].get<double>() < 0 || r[k].get<double>() > 0.5)
          Fail("range", "range[" + std::to_string(k) + "] = " + Show(r[k], 40) + " must be a number in [0, 0.5] m");
        a.range[k] = r[k].get<double>();
      }
      if (!j[i].contains("fields") || j[i]["fields"] == "world_points") {
        a.fields = WorldPointFields(p_.obs);
      } else {
        if (!j[i]["fields"].is_array()) Fail("type", "fields must be \"world_points\" or an array of point field names");
        for (const auto& f : j[i]["fields"]) {
          if (!f.is_string() || !p_.obs.Has(f.get<std::string>()))
            Fail("unknown-field", "augmentation moves unknown field " + Show(f, 80));
          const FieldSpec& fs = p_.obs.Field(f.get<std::string>());
          if (fs.kind != FieldKind::kPoint || fs.frame != "world")
            Fail("type", "augmentation moves '" + fs.name + "', which is not a world point");
          a.fields.push_back(fs.name);
        }
      }
      // Label preservation: the action coordinates (and auxiliary targets) must not change
      // when these points move together.  Action fields are translated with them when they
      // are world points themselves.
      std::set<int> moved;
      for (const auto& f : a.fields) moved.insert(p_.obs.OffsetOf(f));
      for (size_t c = 0; c < p_.codecs.size(); ++c) {
        const CodecSpec& cs = p_.codecs[c];
        const CodecDef& def = p_.codec_defs[c];
        bool orient_variant = false;
        const Motion o = cs.codec == Codec::kNative ? Motion::kInvariant : FrameOriginMoves(def.frame, moved, orient_variant);
        bool ok = !orient_variant;
        if (cs.kind == FieldKind::kPoint) {
          // z = R^T (a - o) with a moving: invariant only when the frame origin moves too.
          ok = ok && cs.codec != Codec::kNative && o == Motion::kCovariant;
          if (cs.codec == Codec::kResidual) ok = ok && Moves(def.base, moved) == Motion::kInvariant;
          if (ok) a.action_fields.push_back(cs.field);
        } else if (cs.codec == Codec::kTarget) {
          ok = ok && Moves(def.origin, moved) == o && o != Motion::kVariant;
        } else if (cs.codec == Codec::kResidual) {
          ok = ok && Moves(def.base, moved) == Motion::kInvariant;
        }
        if (!ok)
          Fail("not-invariant", "translating " + Join(a.fields, ", ") + " changes the coordinates of action field '" +
                                    cs.field + "' (codec " + Name(cs.codec) + (cs.frame.empty() ? "" : " in frame " + cs.frame) +
                                    "), so the demonstrated labels would be wrong for the translated inputs");
      }
      for (size_t h = 0; h < p_.aux.size(); ++h) {
        if (Moves(p_.aux_target_roots[h], moved) != Motion::kInvariant)
          Fail("not-invariant", "translating " + Join(a.fields, ", ") + " changes auxiliary target '" + p_.aux[h].name + "'");
      }
      p_.augment.push_back(a);
    });
  }
}

void Compiler::Run(const nlohmann::json& j) {
  if (!j.is_object()) {
    Report("", "type", Show(j, 80), "a prior program must be a JSON object");
    throw ProgramError(diags_);
  }
  std::string bad, rule;
  if (FindBadJson(j, "", 0, &bad, &rule)) {
    Report(bad, rule, "",
           rule == "encoding" ? "a key or string here is not valid UTF-8"
                              : "the program nests deeper than " + std::to_string(kMaxJsonDepth) + " levels here");
    throw ProgramError(diags_);
  }
  if (j.contains("id") && j["id"].is_string()) name_ = j["id"].get<std::string>();
  Try("", "", [&] {
    Keys(j, "a prior program",
         {"id", "task", "summary", "frames", "let", "inputs", "gates", "encoders", "aux", "action", "augment"},
         {"id", "task", "summary", "inputs"});
  });
  Try("/id", Show(j.value("id", nlohmann::json()), 120), [&] {
    if (!j.contains("id")) return;
    p_.id = Str(j, "id", "program");
    if (!std::regex_match(p_.id, std::regex("[A-Za-z0-9][A-Za-z0-9._-]{0,99}")))
      Fail("syntax", "id must be 1-100 characters of letters, digits, '.', '_' or '-'");
  });
  Try("/task", Show(j.value("task", nlohmann::json()), 120), [&] {
    if (!j.contains("task")) return;
    p_.task = Str(j, "task", "program");
    if (p_.task != p_.obs.name())
      Fail("unknown-name", "the program is for task '" + p_.task + "' but was compiled against '" + p_.obs.name() + "'");
  });
  Try("/summary", "", [&] {
    if (j.contains("summary")) p_.summary = Str(j, "summary", "program");
  });
  p_.frames.push_back(FrameDef{});  // frames[0]: world
  p_.frames[0].name = "world";
  // Lets and frames may refer to each other: register the lets' names first.
  if (j.contains("let")) Lets(j["let"]);
  if (j.contains("frames")) Frames(j["frames"]);
  CheckLets();
  if (j.contains("inputs")) Inputs(j["inputs"]);
  p_.gate_of_component.assign(p_.input_dim, -1);
  if (j.contains("gates")) Gates(j["gates"]);
  if (j.contains("encoders")) Encoders(j["encoders"]);
  if (j.contains("aux")) Aux(j["aux"]);
  Action(j.contains("action") ? j["action"] : nlohmann::json::object());
  if (j.contains("augment")) Augment(j["augment"]);

  // Lookback and fields read, over everything evaluated at run time.
  std::set<std::string> fields, frames;
  bool latched = false;
  int lb = 0;
  for (int r : p_.input_roots) Deps(r, fields, frames, lb, latched);
  for (int r : p_.gate_roots) Deps(r, fields, frames, lb, latched);
  for (size_t c = 0; c < p_.codecs.size(); ++c) {
    const CodecDef& d = p_.codec_defs[c];
    const CodecSpec& cs = p_.codecs[c];
    if (cs.codec != Codec::kNative)
      FrameDeps(d.frame, fields, frames, lb, latched, cs.kind == FieldKind::kPoint || cs.codec == Codec::kTarget);
    if (d.origin >= 0) Deps(d.origin, fields, frames, lb, latched);
    if (d.base >= 0) Deps(d.base, fields, frames, lb, latched);
  }
  p_.lookback = lb;
  p_.fields_read.assign(fields.begin(), fields.end());
  if (!diags_.empty()) throw ProgramError(diags_);
}

}  // namespace
}  // namespace detail

// ---------------------------------------------------------------------------------------
// Program

Program::Program() : impl_(std::make_unique<detail::Impl>()) {}
Program::Program(const Program& o) : impl_(std::make_unique<detail::Impl>(*o.impl_)) {}
Program& Program::operator=(const Program& o) {
  impl_ = std::make_unique<detail::Impl>(*o.impl_);
  return *this;
}
Program::Program(Program&&) noexcept = default;
Program& Program::operator=(Program&&) noexcept = default;
Program::~Program() = default;

Program Program::Compile(const nlohmann::json& program, const ObservationSchema& obs,
                         const ObservationSchema& actions, const std::string& source) {
  Program p;
  p.impl_->json = program;
  p.impl_->obs = obs;
  p.impl_->act = actions;
  detail::Compiler(*p.impl_, source.empty() ? "prior program" : source).Run(program);
  return p;
}

Program Program::Load(const std::filesystem::path& path, const ObservationSchema& obs,
                      const ObservationSchema& actions) {
  std::ifstream in(path, std::ios::binary);
  APPL_CHECK(in.good(), "cannot read prior program '", path.string(), "'");
  std::stringstream ss;
  ss << in.rdbuf();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::parse_error& e) {
    throw ProgramError({Diagnostic{path.string(), "", "byte " + std::to_string(e.byte), "syntax",
                                   std::string("not valid JSON: ") + e.what()}});
  }
  return Compile(j, obs, actions, path.filename().string());
}

const std::string& Program::id() const { return impl_->id; }
const std::string& Program::task() const { return impl_->task; }
const std::string& Program::summary() const { return impl_->summary; }
const nlohmann::json& Program::json() const { return impl_->json; }
std::string Program::Sha256() const { return Sha256Hex(impl_->json.dump()); }
const ObservationSchema& Program::obs_schema() const { return impl_->obs; }
const ObservationSchema& Program::action_schema() const { return impl_->act; }
const std::vector<InputSpec>& Program::inputs() const { return impl_->inputs; }
const std::vector<GateSpec>& Program::gates() const { return impl_->gates; }
const std::vector<EncoderSpec>& Program::encoders() const { return impl_->encoders; }
const std::vector<AuxSpec>& Program::aux() const { return impl_->aux; }
const std::vector<CodecSpec>& Program::codecs() const { return impl_->codecs; }
const std::vector<AugmentSpec>& Program::augment() const { return impl_->augment; }
int Program::input_dim() const { return impl_->input_dim; }
int Program::action_dim() const { return impl_->act.dim(); }
int Program::lookback() const { return impl_->lookback; }
std::vector<std::string> Program::fields_read() const { return impl_->fields_read; }

std::vector<int> Program::passthrough_inputs() const {
  std::vector<int> out;
  for (size_t i = 0; i < impl_->inputs.size(); ++i) {
    bool used = false;
    for (const auto& e : impl_->encoders)
      used = used || std::find(e.inputs.begin(), e.inputs.end(), impl_->inputs[i].name) != e.inputs.end();
    if (!used) out.push_back(static_cast<int>(i));
  }
  return out;
}

int Program::cond_dim() const {
  int d = 0;
  for (int i : passthrough_inputs()) d += impl_->inputs[i].dim;
  for (const auto& e : impl_->encoders) d += e.out;
  return d;
}

bool Program::decodes_per_step() const {
  for (const auto& c : impl_->codecs)
    if (c.at == CodecAt::kStep && c.codec != Codec::kNative) return true;
  return false;
}

bool Program::needs_fit() const {
  for (const auto& c : impl_->codecs)
    if (c.fit_gain) return true;
  return false;
}

namespace {
int64_t MlpParams(int in, const std::vector<int>& hidden, int out) {
  int64_t n = 0;
  int prev = in;
  for (int h : hidden) {
    n += static_cast<int64_t>(prev + 1) * h;
    prev = h;
  }
  return n + static_cast<int64_t>(prev + 1) * out;
}
}  // namespace

int64_t EncoderSpec::Params() const {
  int64_t n = MlpParams(in_dim, hidden, out);
  if (type == EncoderType::kRelation && pool == Pool::kAttention) n += 2 * static_cast<int64_t>(out + 1) * out + out;
  return n;
}

int64_t AuxSpec::Params(int from_dim) const { return MlpParams(from_dim, hidden, dim); }

}  // namespace appl::prior
