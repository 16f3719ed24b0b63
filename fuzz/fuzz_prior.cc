// libFuzzer entry point for the prior-program parser, compiler and evaluator
// (scripts/fuzz.sh builds and runs it with AddressSanitizer and UBSan).
#include <cstddef>
#include <cstdint>

#include "prior_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  appl::fuzz::RunPriorInput(data, size);
  return 0;
}
