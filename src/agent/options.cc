// Option errors in library and command-line terms (see options.h).
#include "appl/agent/options.h"

namespace appl::agent {

OptionError::OptionError(std::string owner, std::string field, std::string value, std::string constraint)
    : Error(owner + "." + field + " = " + value + ": " + constraint),
      owner_(std::move(owner)),
      field_(std::move(field)),
      value_(std::move(value)),
      constraint_(std::move(constraint)) {}

void RequireOption(bool ok, const std::string& owner, const std::string& field, const std::string& value,
                   const std::string& constraint) {
  if (!ok) throw OptionError(owner, field, value, constraint);
}

void ValidateAsFlags(const std::function<void()>& validate, const std::map<std::string, std::string>& flags) {
  try {
    validate();
  } catch (const OptionError& e) {
    const auto it = flags.find(e.field());
    if (it == flags.end()) throw;
    throw Error(it->second + " " + e.value() + ": " + e.constraint());
  }
}

}  // namespace appl::agent
