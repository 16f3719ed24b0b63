// Validating options structs once, for the library and the command line alike.
//
// An options struct's Validate() throws OptionError, which names the struct, the field,
// the offending value and the constraint: "session.n = 3: expected 2, 5, 10 or 20 (...)".
// A command that filled the struct from its flags calls Validate() through
// ValidateAsFlags, which rewrites the same error in the user's terms,
// "--n 3: expected 2, 5, 10 or 20 (...)", so there is one check and no copy of it.
#pragma once

#include <functional>
#include <map>
#include <string>

#include "appl/core/error.h"

namespace appl::agent {

class OptionError : public Error {
 public:
  /// `value` is shown as given (quote paths: "'runs/x.h5'").
  OptionError(std::string owner, std::string field, std::string value, std::string constraint);
  const std::string& owner() const { return owner_; }
  const std::string& field() const { return field_; }
  const std::string& value() const { return value_; }
  const std::string& constraint() const { return constraint_; }

 private:
  std::string owner_, field_, value_, constraint_;
};

/// Throws OptionError(owner, field, value, constraint) unless `ok`.
void RequireOption(bool ok, const std::string& owner, const std::string& field, const std::string& value,
                   const std::string& constraint);

/// Runs `validate`; an OptionError whose field `flags` maps to a flag comes back as
/// appl::Error "<flag> <value>: <constraint>" (other errors pass through unchanged).
void ValidateAsFlags(const std::function<void()>& validate, const std::map<std::string, std::string>& flags);

}  // namespace appl::agent
