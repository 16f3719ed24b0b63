// Typed tools: the only way a designer acts on a design session.  A tool has a name, a
// one-sentence description, a JSON Schema (draft 7) for its arguments and a handler.
// Toolbox::Call validates the arguments with valijson before the handler runs; every
// failure — an unknown tool, a schema violation, a refusal by a session rule, even an
// unexpected exception inside a handler — comes back as a ToolResult naming the field,
// the value and the rule.  Call never throws.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl::agent {

/// Why a call was refused: where (a JSON pointer into the arguments, or a session
/// item such as "candidate"), what (the offending value as text) and which rule.
struct ToolError {
  std::string field;    ///< e.g. "/design/parents", "/demo", "tool"
  std::string value;    ///< the offending value as text ("(missing)" for an absent key)
  std::string rule;     ///< rule id, e.g. "schema-type", "outside-d-n", "check-limit"
  std::string message;  ///< one sentence

  nlohmann::json ToJson() const;
  /// "<field>: <message> [rule <rule>; value <value>]"
  std::string ToString() const;
};

/// Thrown by handlers to refuse a call; Toolbox::Call turns it into a result.
class ToolRefusal : public std::exception {
 public:
  explicit ToolRefusal(ToolError error);
  ToolRefusal(std::string field, std::string value, std::string rule, std::string message);
  const ToolError& error() const { return error_; }
  const char* what() const noexcept override { return text_.c_str(); }

 private:
  ToolError error_;
  std::string text_;
};

/// The outcome of one call: a value, or an error.
struct ToolResult {
  bool ok = false;
  nlohmann::json value;  ///< when ok
  ToolError error;       ///< when not ok

  static ToolResult Ok(nlohmann::json value);
  static ToolResult Fail(ToolError error);
  /// {"ok": true, "value": ...} or {"ok": false, "error": {field, value, rule, message}}
  nlohmann::json ToJson() const;
};

using ToolHandler = std::function<nlohmann::json(const nlohmann::json& args)>;

struct ToolSpec {
  std::string name;
  std::string description;  ///< one sentence
  nlohmann::json schema;    ///< JSON Schema of the argument object
};

/// A set of tools with compiled argument schemas.
class Toolbox {
 public:
  Toolbox();
  ~Toolbox();
  Toolbox(const Toolbox&) = delete;
  Toolbox& operator=(const Toolbox&) = delete;

  /// Registers a tool.  Throws appl::InternalError for a duplicate name or a schema that
  /// valijson cannot parse (tool schemas are written by APPL, not by the designer).
  void Add(ToolSpec spec, ToolHandler handler);

  /// Validates `args` against the tool's schema, runs the handler and returns its value.
  /// Never throws: unknown tools ("unknown-tool"), schema violations ("schema-<keyword>"),
  /// refusals (the handler's rule) and unexpected exceptions ("error" for appl::Error,
  /// "internal" otherwise) are results.
  ToolResult Call(const std::string& tool, const nlohmann::json& args) const;

  /// Only the schema validation: the first (most specific) violation, if any.
  std::optional<ToolError> Validate(const std::string& tool, const nlohmann::json& args) const;

  bool Has(const std::string& tool) const;
  std::vector<std::string> Names() const;  ///< in registration order
  const ToolSpec& Spec(const std::string& tool) const;
  /// [{name, description, schema}, ...] in registration order (what a designer is shown).
  nlohmann::json Describe() const;

 private:
  struct Entry;
  std::vector<std::unique_ptr<Entry>> entries_;
  std::map<std::string, size_t> index_;
};

/// Validates `instance` against a JSON Schema (draft 7) with valijson and returns the
/// most specific violation (the deepest path; the first among equals), or nothing.
/// `pointer_prefix` is prepended to the reported field.  Throws appl::InternalError when
/// the schema itself does not parse.
std::optional<ToolError> ValidateAgainstSchema(const nlohmann::json& schema, const nlohmann::json& instance,
                                               const std::string& pointer_prefix = "");

}  // namespace appl::agent
