#include "appl/core/error.h"

namespace appl::internal {

void ThrowDemand(const char* condition, const char* file, int line,
                 const std::string& detail) {
  std::string msg = Concat("internal error: APPL_DEMAND(", condition, ") failed at ", file,
                           ":", line);
  if (!detail.empty()) msg += ": " + detail;
  throw InternalError(msg);
}

}  // namespace appl::internal
