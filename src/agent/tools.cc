#include "appl/agent/tools.h"

#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "appl/core/error.h"

namespace appl::agent {

nlohmann::json ToolError::ToJson() const {
  return {{"field", field}, {"value", value}, {"rule", rule}, {"message", message}};
}

std::string ToolError::ToString() const {
  return field + ": " + message + " [rule " + rule + "; value " + value + "]";
}

ToolRefusal::ToolRefusal(ToolError error) : error_(std::move(error)), text_(error_.ToString()) {}
ToolRefusal::ToolRefusal(std::string field, std::string value, std::string rule, std::string message)
    : ToolRefusal(ToolError{std::move(field), std::move(value), std::move(rule), std::move(message)}) {}

ToolResult ToolResult::Ok(nlohmann::json value) {
  ToolResult r;
  r.ok = true;
  r.value = std::move(value);
  return r;
}

ToolResult ToolResult::Fail(ToolError error) {
  ToolResult r;
  r.ok = false;
  r.error = std::move(error);
  return r;
}

nlohmann::json ToolResult::ToJson() const {
  if (ok) return {{"ok", true}, {"value", value}};
  return {{"ok", false}, {"error", error.ToJson()}};
}

namespace {

std::string EscapePointerToken(const std::string& token) {
  std::string out;
  for (char c : token) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string Shorten(std::string s, size_t max = 200) {
  if (s.size() > max) s = s.substr(0, max) + "...";
  return s;
}

// The valijson keyword behind a description (valijson reports sentences, not keywords).
std::string RuleOf(const std::string& d) {
  struct Pattern {
    const char* needle;
    const char* rule;
  };
  static const Pattern kPatterns[] = {
      {"'type' constraint", "schema-type"},
      {"Missing required property", "schema-required"},
      {"additionalProperties", "schema-additional-property"},
      {"enum values", "schema-enum"},
      {"'const' constraint", "schema-const"},
      {"'pattern' constraint", "schema-pattern"},
      {"Expected number less than", "schema-maximum"},
      {"Expected number greater than", "schema-minimum"},
      {"String should be no more than", "schema-max-length"},
      {"String should be no fewer than", "schema-min-length"},
      {"Array should contain no more than", "schema-max-items"},
      {"Array should contain no fewer than", "schema-min-items"},
      {"Object should have no more than", "schema-max-properties"},
      {"Object should have no fewer than", "schema-min-properties"},
      {"are not unique", "schema-unique-items"},
      {"multiple of", "schema-multiple-of"},
      {"oneOf", "schema-one-of"},
      {"anyOf", "schema-any-of"},
  };
  for (const auto& p : kPatterns)
    if (d.find(p.needle) != std::string::npos) return p.rule;
  return "schema";
}

// Text after the last "': '" ... "'" pair, e.g. the property name in valijson's messages.
std::string QuotedName(const std::string& d) {
  const size_t end = d.rfind('\'');
  if (end == std::string::npos || end == 0) return "";
  const size_t begin = d.rfind('\'', end - 1);
  if (begin == std::string::npos) return "";
  return d.substr(begin + 1, end - begin - 1);
}

}  // namespace

std::optional<ToolError> ValidateAgainstSchema(const nlohmann::json& schema_json, const nlohmann::json& instance,
                                               const std::string& pointer_prefix) {
  valijson::Schema schema;
  valijson::SchemaParser parser;
  valijson::adapters::NlohmannJsonAdapter schema_adapter(schema_json);
  try {
    parser.populateSchema(schema_adapter, schema);
  } catch (const std::exception& e) {
    APPL_DEMAND(false, "tool schema does not parse: ", e.what());
  }
  valijson::Validator validator(valijson::Validator::kStrongTypes);
  valijson::ValidationResults results;
  valijson::adapters::NlohmannJsonAdapter target(instance);
  if (validator.validate(schema, target, &results)) return std::nullopt;

  // The most specific error: the longest context (valijson reports a child's error
  // before its parent's summary); among equals a type error (a value of the wrong type
  // also fails its enum or range), else the first.
  const valijson::ValidationResults::Error* best = nullptr;
  for (const auto& e : results) {
    if (best == nullptr || e.context.size() > best->context.size() ||
        (e.context.size() == best->context.size() && RuleOf(e.description) == "schema-type" &&
         RuleOf(best->description) != "schema-type"))
      best = &e;
  }
  APPL_DEMAND(best != nullptr, "valijson rejected without an error");

  // Context: "<root>", then "[key]" or "[index]" per level; resolve against the instance.
  std::string pointer;
  const nlohmann::json* node = &instance;
  for (size_t i = 1; i < best->context.size(); ++i) {
    std::string token = best->context[i];
    if (token.size() >= 2 && token.front() == '[' && token.back() == ']') token = token.substr(1, token.size() - 2);
    pointer += "/" + EscapePointerToken(token);
    if (node == nullptr) continue;
    if (node->is_object() && node->contains(token)) {
      node = &(*node)[token];
    } else if (node->is_array()) {
      char* endp = nullptr;
      const unsigned long k = std::strtoul(token.c_str(), &endp, 10);
      node = (endp && *endp == '\0' && k < node->size()) ? &(*node)[k] : nullptr;
    } else {
      node = nullptr;
    }
  }
  ToolError err;
  err.rule = RuleOf(best->description);
  err.message = best->description;
  if (err.rule == "schema-required" || err.rule == "schema-additional-property") {
    const std::string name = QuotedName(best->description);
    pointer += "/" + EscapePointerToken(name);
    if (err.rule == "schema-required") {
      err.value = "(missing)";
    } else {
      err.value = (node && node->is_object() && node->contains(name)) ? Shorten((*node)[name].dump()) : "";
      err.message = "unknown key '" + name + "' (the schema allows no other keys)";
    }
  } else {
    err.value = node ? Shorten(node->dump()) : "";
  }
  err.field = pointer_prefix + (pointer.empty() ? "/" : pointer);
  return err;
}

struct Toolbox::Entry {
  ToolSpec spec;
  ToolHandler handler;
};

Toolbox::Toolbox() = default;
Toolbox::~Toolbox() = default;

void Toolbox::Add(ToolSpec spec, ToolHandler handler) {
  APPL_DEMAND(!index_.count(spec.name), "duplicate tool ", spec.name);
  // Parse once now so that a broken schema is a build-time bug, not a designer's error.
  (void)ValidateAgainstSchema(spec.schema, nlohmann::json::object());
  index_[spec.name] = entries_.size();
  entries_.push_back(std::make_unique<Entry>(Entry{std::move(spec), std::move(handler)}));
}

bool Toolbox::Has(const std::string& tool) const { return index_.count(tool) > 0; }

std::vector<std::string> Toolbox::Names() const {
  std::vector<std::string> out;
  for (const auto& e : entries_) out.push_back(e->spec.name);
  return out;
}

const ToolSpec& Toolbox::Spec(const std::string& tool) const {
  auto it = index_.find(tool);
  APPL_DEMAND(it != index_.end(), "unknown tool ", tool);
  return entries_[it->second]->spec;
}

nlohmann::json Toolbox::Describe() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& e : entries_)
    out.push_back({{"name", e->spec.name}, {"description", e->spec.description}, {"schema", e->spec.schema}});
  return out;
}

std::optional<ToolError> Toolbox::Validate(const std::string& tool, const nlohmann::json& args) const {
  auto it = index_.find(tool);
  if (it == index_.end()) {
    std::string known;
    for (const auto& e : entries_) known += (known.empty() ? "" : ", ") + e->spec.name;
    return ToolError{"tool", tool, "unknown-tool", "no tool of that name; the tools are " + known};
  }
  return ValidateAgainstSchema(entries_[it->second]->spec.schema, args);
}

ToolResult Toolbox::Call(const std::string& tool, const nlohmann::json& args) const {
  try {
    if (auto err = Validate(tool, args)) return ToolResult::Fail(*err);
    return ToolResult::Ok(entries_[index_.at(tool)]->handler(args));
  } catch (const ToolRefusal& r) {
    return ToolResult::Fail(r.error());
  } catch (const Error& e) {
    return ToolResult::Fail(ToolError{"tool", tool, "error", e.what()});
  } catch (const std::exception& e) {
    return ToolResult::Fail(ToolError{"tool", tool, "internal", std::string("unexpected failure: ") + e.what()});
  }
}

}  // namespace appl::agent
