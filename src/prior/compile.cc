// The prior-program compiler: diagnostics, JSON structure checks, the program's sections
// (causality, invertibility, static translation-invariance for augmentations, the layout
// of inputs, gates, encoders, auxiliary heads and codecs) and Program.  Expressions and
// frames are compiled in compile_expr.cc.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>

#include "appl/core/hash.h"
#include "appl/core/strings.h"
#include "compiler.h"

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

[[noreturn]] void Fail(std::string rule, std::string message) {
  throw Failure{std::move(rule), std::move(message)};
}

std::string Show(const nlohmann::json& j, size_t max) {
  std::string text = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() <= max) return text;
  size_t n = max;
  while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;
  return text.substr(0, n);
}

namespace {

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

}  // namespace

// ---------------------------------------------------------------------------------------
// Sections

void Compiler::Args(const nlohmann::json& j) {
  if (!j.is_object()) {
    Report("/args", "type", Show(j, 80), "\"args\" must be an object {name: argument}");
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string path = "/args/" + it.key();
    Try(path, Show(it.value(), 160), [&] {
      const std::string& name = it.key();
      const nlohmann::json& a = it.value();
      CheckName(name, "argument name");
      if (name == "obs" || name == "world" || FunctionNames().count(name) || FieldOrArg(name))
        Fail("duplicate", "argument name '" + name + "' is already a field, argument, function or built-in name");
      if (!a.is_object() || !a.contains("type") || !a["type"].is_string())
        Fail("type", "an argument must be an object with \"type\": \"object\" or \"number\"");
      const std::string type = a["type"].get<std::string>();
      ArgSpec spec;
      spec.name = name;
      spec.offset = p_.arg_slots;
      std::vector<FieldSpec> fields;
      std::vector<std::vector<int>> sources;  // per field: see ArgFieldDef
      if (type == "object") {
        Keys(a, "an object argument", {"type", "one_of", "default", "train_from", "about"}, {"type", "one_of"});
        spec.type = ArgType::kObject;
        const nlohmann::json& values = a["one_of"];
        if (!values.is_array() || values.empty())
          Fail("type", "one_of must be a non-empty array of the objects the argument may name");
        for (const auto& v : values) {
          if (!v.is_string()) Fail("type", "one_of holds " + Show(v, 40) + "; every value must be an object's name");
          const std::string o = v.get<std::string>();
          if (std::find(spec.one_of.begin(), spec.one_of.end(), o) != spec.one_of.end())
            Fail("duplicate", "one_of names '" + o + "' twice");
          spec.one_of.push_back(o);
        }
        // The suffixes every value shares, with one kind and size each.
        std::vector<std::string> known;
        for (const auto& f : p_.obs.fields()) known.push_back(f.name);
        for (size_t k = 0; k < spec.one_of.size(); ++k) {
          const std::string prefix = spec.one_of[k] + "_";
          std::vector<std::string> suffixes;
          for (const auto& f : p_.obs.fields())
            if (f.name.rfind(prefix, 0) == 0) suffixes.push_back(f.name.substr(prefix.size()));
          if (suffixes.empty())
            Fail("unknown-field", "'" + spec.one_of[k] + "' names no object of task '" + p_.obs.name() +
                                      "': no observation field starts with '" + prefix + "' (fields: " + Join(known, ", ") + ")");
          if (k == 0) {
            spec.suffixes = suffixes;
            continue;
          }
          for (const auto& sfx : spec.suffixes) {
            const std::string mine = spec.one_of[k] + "_" + sfx, first = spec.one_of[0] + "_" + sfx;
            if (!p_.obs.Has(mine))
              Fail("type", "'" + spec.one_of[k] + "' has no field '" + mine + "' although '" + first +
                               "' exists; the objects of one argument must have the same fields");
            const FieldSpec &x = p_.obs.Field(mine), &y = p_.obs.Field(first);
            if (x.kind != y.kind || x.dim != y.dim || x.frame != y.frame)
              Fail("type", "'" + mine + "' and '" + first + "' differ in kind, size or frame; the objects of one "
                           "argument must have the same fields");
          }
          for (const auto& sfx : suffixes)
            if (std::find(spec.suffixes.begin(), spec.suffixes.end(), sfx) == spec.suffixes.end())
              Fail("type", "'" + spec.one_of[k] + "_" + sfx + "' has no counterpart '" + spec.one_of[0] + "_" + sfx +
                               "'; the objects of one argument must have the same fields");
        }
        spec.default_object = spec.one_of[0];
        if (a.contains("default")) {
          spec.default_object = Str(a, "default", "argument");
          if (std::find(spec.one_of.begin(), spec.one_of.end(), spec.default_object) == spec.one_of.end())
            Fail("range", "default '" + spec.default_object + "' is not one of " + Join(spec.one_of, ", "));
        }
        if (a.contains("train_from")) {
          spec.train_from = Str(a, "train_from", "argument");
          if (spec.train_from != "grasped")
            Fail("unknown-name", "train_from '" + spec.train_from + "' is not a segment role (roles: grasped)");
        }
        for (const auto& sfx : spec.suffixes) {
          FieldSpec f = p_.obs.Field(spec.one_of[0] + "_" + sfx);
          f.name = name + "_" + sfx;
          f.meaning = "argument " + name + ": the named object's " + sfx;
          fields.push_back(f);
          sources.emplace_back();
          for (const auto& v : spec.one_of) sources.back().push_back(p_.obs.OffsetOf(v + "_" + sfx));
        }
      } else if (type == "number") {
        Keys(a, "a number argument", {"type", "range", "default", "unit", "about"}, {"type", "range", "unit"});
        spec.type = ArgType::kNumber;
        const nlohmann::json& r = a["range"];
        if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number())
          Fail("type", "range must be [low, high], two numbers");
        spec.min = r[0].get<double>();
        spec.max = r[1].get<double>();
        if (!(std::isfinite(spec.min) && std::isfinite(spec.max) && spec.min < spec.max))
          Fail("range", "range [" + FormatDouble(spec.min) + ", " + FormatDouble(spec.max) + "] must have low < high");
        spec.unit = Str(a, "unit", "argument");
        spec.default_number = a.contains("default") ? Num(a, "default", "argument", spec.min, spec.max)
                                                    : 0.5 * (spec.min + spec.max);
        fields.push_back({name, 1, FieldKind::kScalar, "", spec.unit, "argument " + name});
      } else if (type == "instruction") {
        Keys(a, "an instruction argument", {"type", "one_of", "default", "train_from", "about"}, {"type", "one_of"});
        spec.type = ArgType::kInstruction;
        const nlohmann::json& values = a["one_of"];
        if (!values.is_array() || values.empty())
          Fail("type", "one_of must be a non-empty array of the instructions the policy is trained on");
        std::set<std::string> words;
        for (const auto& v : values) {
          if (!v.is_string()) Fail("type", "one_of holds " + Show(v, 40) + "; every value must be a text");
          const std::vector<std::string> w = InstructionWords(v.get<std::string>());
          if (w.empty()) Fail("syntax", "instruction " + Show(v, 60) + " has no word (letters or digits)");
          words.insert(w.begin(), w.end());
          spec.one_of.push_back(v.get<std::string>());
        }
        if (words.size() > kMaxInstructionWords)
          Fail("range", "the instructions have " + std::to_string(words.size()) + " distinct words; at most " +
                            std::to_string(kMaxInstructionWords));
        spec.vocabulary.assign(words.begin(), words.end());
        spec.default_object = a.contains("default") ? Str(a, "default", "argument") : spec.one_of[0];
        bool known = false;
        for (const auto& w : InstructionWords(spec.default_object)) known = known || words.count(w) > 0;
        if (!known)
          Fail("range", "default '" + spec.default_object + "' shares no word with the instructions (words: " +
                            Join(spec.vocabulary, ", ") + ")");
        if (a.contains("train_from")) {
          spec.train_from = Str(a, "train_from", "argument");
          if (spec.train_from != "instruction")
            Fail("unknown-name", "train_from '" + spec.train_from + "' is not a role of an instruction (roles: instruction)");
        }
        fields.push_back({name, static_cast<int>(spec.vocabulary.size()), FieldKind::kScalar, "", "1",
                          "argument " + name + ": the instruction's words over " + Join(spec.vocabulary, " ")});
      } else {
        Fail("type", "argument type '" + type + "' is unknown (object, number, instruction)");
      }
      if (a.contains("about")) spec.about = Str(a, "about", "argument");
      sources.resize(fields.size());
      for (size_t i = 0; i < fields.size(); ++i) {
        const FieldSpec& f = fields[i];
        if (FieldOrArg(f.name))
          Fail("duplicate", "argument field '" + f.name + "' is already an observation field or argument");
        p_.arg_fields.push_back(f);
        p_.arg_field_defs.push_back({p_.arg_slots, sources[i]});
        p_.arg_slots += f.dim;
        spec.dim += f.dim;
      }
      p_.args.push_back(spec);
    });
  }
}

void Compiler::Frames(const nlohmann::json& j) {
  if (!j.is_object()) {
    Report("/frames", "type", Show(j, 80), "\"frames\" must be an object {name: frame}");
    return;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    Try("/frames/" + it.key(), it.key(), [&] {
      CheckName(it.key(), "frame name");
      if (it.key() == "world" || it.key() == "obs" || FieldOrArg(it.key()) || FunctionNames().count(it.key()) ||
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
      if (it.key() == "obs" || FieldOrArg(it.key()) || FunctionNames().count(it.key()) || it.key() == "world")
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
         {"id", "task", "summary", "args", "frames", "let", "inputs", "gates", "encoders", "aux", "action", "augment"},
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
  if (j.contains("args")) Args(j["args"]);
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
  p.impl_->default_args = p.Bind(nlohmann::json::object());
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

std::vector<std::string> InstructionWords(const std::string& text) {
  std::vector<std::string> out;
  std::string w;
  for (char c : text + " ") {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isalnum(u) && u < 128) {
      w += static_cast<char>(std::tolower(u));
    } else if (!w.empty()) {
      out.push_back(w);
      w.clear();
    }
  }
  return out;
}

const std::vector<ArgSpec>& Program::args() const { return impl_->args; }
const std::vector<FieldSpec>& Program::arg_fields() const { return impl_->arg_fields; }

ArgBinding Program::Bind(const nlohmann::json& args) const {
  const detail::Impl& p = *impl_;
  APPL_CHECK(args.is_object() || args.is_null(), "the arguments of prior '", p.id, "' must be a JSON object, got ",
             args.type_name());
  std::vector<std::string> names;
  for (const auto& a : p.args) names.push_back(a.name);
  if (args.is_object()) {
    for (auto it = args.begin(); it != args.end(); ++it)
      APPL_CHECK(std::find(names.begin(), names.end(), it.key()) != names.end(), "argument '", it.key(),
                 "' is not declared by prior '", p.id, "' (",
                 names.empty() ? std::string("it takes no arguments") : "arguments: " + Join(names, ", "), ")");
  }
  ArgBinding b;
  b.source_.assign(p.arg_slots, -1);
  b.value_.assign(p.arg_slots, 0.0);
  for (const ArgSpec& a : p.args) {
    const bool given = args.is_object() && args.contains(a.name);
    if (a.type == ArgType::kObject) {
      std::string v = a.default_object;
      if (given) {
        const nlohmann::json& x = args.at(a.name);
        APPL_CHECK(x.is_string(), "argument '", a.name, "' = ", x.dump(), ": must be one of ", Join(a.one_of, ", "));
        v = x.get<std::string>();
        APPL_CHECK(std::find(a.one_of.begin(), a.one_of.end(), v) != a.one_of.end(), "argument '", a.name, "' = '", v,
                   "' is not one of ", Join(a.one_of, ", "));
      }
      int slot = a.offset;
      for (const auto& sfx : a.suffixes) {
        const std::string field = v + "_" + sfx;
        const int off = p.obs.OffsetOf(field), dim = p.obs.Field(field).dim;
        for (int i = 0; i < dim; ++i) b.source_[slot++] = off + i;
      }
      b.values_[a.name] = v;
    } else if (a.type == ArgType::kInstruction) {
      std::string text = a.default_object;
      if (given) {
        const nlohmann::json& x = args.at(a.name);
        APPL_CHECK(x.is_string(), "argument '", a.name, "' = ", x.dump(), ": must be a text (an instruction)");
        text = x.get<std::string>();
      }
      std::vector<double> counts(a.vocabulary.size(), 0.0);
      double norm = 0;
      for (const auto& w : InstructionWords(text)) {
        const auto it = std::lower_bound(a.vocabulary.begin(), a.vocabulary.end(), w);
        if (it != a.vocabulary.end() && *it == w) counts[it - a.vocabulary.begin()] += 1;
      }
      for (double c : counts) norm += c * c;
      APPL_CHECK(norm > 0, "argument '", a.name, "' = '", text, "' shares no word with the instructions the policy was trained on (words: ",
                 Join(a.vocabulary, ", "), ")");
      for (size_t i = 0; i < counts.size(); ++i) b.value_[a.offset + i] = counts[i] / std::sqrt(norm);
      b.values_[a.name] = text;
    } else {
      double x = a.default_number;
      if (given) {
        const nlohmann::json& j = args.at(a.name);
        APPL_CHECK(j.is_number() && std::isfinite(j.get<double>()), "argument '", a.name, "' = ", j.dump(),
                   ": must be a number in [", FormatDouble(a.min), ", ", FormatDouble(a.max), "] ", a.unit);
        x = j.get<double>();
        APPL_CHECK(x >= a.min && x <= a.max, "argument '", a.name, "' = ", FormatDouble(x), " is outside [",
                   FormatDouble(a.min), ", ", FormatDouble(a.max), "] ", a.unit);
      }
      b.value_[a.offset] = x;
      b.values_[a.name] = x;
    }
  }
  return b;
}

nlohmann::json Program::TrainingArgs(const nlohmann::json& roles) const {
  nlohmann::json out = nlohmann::json::object();
  for (const ArgSpec& a : impl_->args) {
    if (a.type == ArgType::kNumber || a.train_from.empty() || !roles.is_object() || !roles.contains(a.train_from))
      continue;
    const nlohmann::json& v = roles.at(a.train_from);
    if (!v.is_string()) continue;
    const std::string o = v.get<std::string>();
    if (a.type == ArgType::kInstruction) {
      out[a.name] = o;  // Bind checks that it shares words with the declared instructions
      continue;
    }
    APPL_CHECK(std::find(a.one_of.begin(), a.one_of.end(), o) != a.one_of.end(), "prior '", impl_->id,
               "': training binds argument '", a.name, "' to the segment's ", a.train_from, " object '", o,
               "', which is not one of ", Join(a.one_of, ", "));
    out[a.name] = o;
  }
  return out;
}

nlohmann::json Program::ArgsSchema() const {
  const detail::Impl& p = *impl_;
  nlohmann::json props = nlohmann::json::object();
  for (const ArgSpec& a : p.args) {
    if (a.type == ArgType::kObject) {
      props[a.name] = {{"type", "string"}, {"enum", a.one_of}, {"default", a.default_object},
                       {"description", (a.about.empty() ? "an object of the scene" : a.about) +
                                           (a.train_from.empty() ? std::string()
                                                                 : " (training bound it to the segment's " + a.train_from +
                                                                       " object)")}};
    } else if (a.type == ArgType::kInstruction) {
      props[a.name] = {{"type", "string"},
                       {"minLength", 1},
                       {"examples", a.one_of},
                       {"default", a.default_object},
                       {"description", (a.about.empty() ? std::string("what to do, in words") : a.about) +
                                           " (words outside " + Join(a.vocabulary, ", ") + " are ignored)"}};
    } else {
      props[a.name] = {{"type", "number"},
                       {"minimum", a.min},
                       {"maximum", a.max},
                       {"default", a.default_number},
                       {"description", (a.about.empty() ? std::string("a number") : a.about) + " [" + a.unit + "]"}};
    }
  }
  return {{"$schema", "http://json-schema.org/draft-07/schema#"},
          {"title", p.id + " call arguments"},
          {"description", p.args.empty() ? "this policy takes no call arguments"
                                         : "arguments left out take their defaults"},
          {"type", "object"},
          {"properties", props},
          {"additionalProperties", false}};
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
