// Errors.  Two kinds, kept apart on purpose:
//   * appl::Error — bad user input (a file, a flag, a layout, later a prior program or an
//     agent's tool call).  Thrown by APPL_CHECK with a message that names the field, the
//     offending value and the violated constraint.  The CLI prints it as one line.
//   * appl::InternalError — a broken invariant inside APPL (a bug), thrown by APPL_DEMAND,
//     which is always on (also in Release builds).
// Expected outcomes (an episode that fails, a replay that deviates) are data, not errors.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace appl {

/// Bad user input; the message is meant for the user and is complete on its own.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A violated internal invariant (a bug in APPL, not in the input).
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace internal {

template <typename... Args>
std::string Concat(Args&&... args) {
  std::ostringstream os;
  os.precision(10);
  if constexpr (sizeof...(Args) > 0) (os << ... << std::forward<Args>(args));
  return os.str();
}

[[noreturn]] void ThrowDemand(const char* condition, const char* file, int line,
                              const std::string& detail);

}  // namespace internal
}  // namespace appl

/// Validates user input: throws appl::Error(message) when `cond` is false.  The message
/// arguments are streamed together, e.g.
///   APPL_CHECK(n > 0, "--n: expected a positive integer, got ", n);
#define APPL_CHECK(cond, ...)                                     \
  do {                                                            \
    if (!(cond)) {                                                \
      throw ::appl::Error(::appl::internal::Concat(__VA_ARGS__)); \
    }                                                             \
  } while (0)

/// Always-on invariant check: throws appl::InternalError naming the condition and place.
#define APPL_DEMAND(cond, ...)                                                \
  do {                                                                        \
    if (!(cond)) {                                                            \
      ::appl::internal::ThrowDemand(#cond, __FILE__, __LINE__,                \
                                    ::appl::internal::Concat(__VA_ARGS__));    \
    }                                                                         \
  } while (0)
