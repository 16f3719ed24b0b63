// The prior-program compiler's shared declarations: compile.cc holds the diagnostics, the
// program's sections and Program; compile_expr.cc the expressions, frames and their
// analysis (dependencies, translation behaviour).  Not installed.
#pragma once

#include <map>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/prior/expr.h"
#include "internal.h"

namespace appl::prior::detail {

// One failure inside an expression or a section: turned into a Diagnostic by the caller.
struct Failure {
  std::string rule, message;
};

[[noreturn]] void Fail(std::string rule, std::string message);

// A JSON value as diagnostic text: never throws (bytes that are not UTF-8 are shown as
// U+FFFD) and is cut to at most `max` bytes on a character boundary.
std::string Show(const nlohmann::json& j, size_t max = std::string::npos);
/// A value type in words, e.g. "vector of 3 (world point)".
std::string TypeName(const Type& t);
/// The built-in function names.
const std::set<std::string>& FunctionNames();
/// The pattern of input, gate, frame and let names.
const std::regex& NameRe();

constexpr double kMaxCost = 2e5;
constexpr size_t kMaxDiagnostics = 50;
constexpr int kMaxHeight = 400;
constexpr size_t kMaxNodes = 500000;
constexpr size_t kMaxInstructionWords = 128;  ///< vocabulary of an instruction argument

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

  /// The argument field called `name`, or -1.
  int ArgField(const std::string& name) const {
    for (size_t i = 0; i < p_.arg_fields.size(); ++i)
      if (p_.arg_fields[i].name == name) return static_cast<int>(i);
    return -1;
  }
  /// The argument field whose first row offset is `offset` (≥ the task's row), or -1.
  int ArgFieldAt(int offset) const {
    for (size_t i = 0; i < p_.arg_field_defs.size(); ++i)
      if (p_.obs.dim() + p_.arg_field_defs[i].slot == offset) return static_cast<int>(i);
    return -1;
  }
  /// Whether `name` is taken by a field (the task's or an argument's) or an argument.
  bool FieldOrArg(const std::string& name) const {
    if (p_.obs.Has(name) || ArgField(name) >= 0) return true;
    for (const auto& a : p_.args)
      if (a.name == name) return true;
    return false;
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
  void Args(const nlohmann::json& j);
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

}  // namespace appl::prior::detail
