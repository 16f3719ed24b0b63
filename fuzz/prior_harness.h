// The fuzz harness of the prior-program language, shared by the libFuzzer target
// (fuzz_prior.cc, built by scripts/fuzz.sh) and the corpus replay test (prior_test).
//
// An input starting with '{' (after whitespace) is a whole program; anything else is one
// expression, compiled as the single input of a minimal program.  Bad input must end in
// appl::Error (a diagnostic); anything else escaping — another exception type, a broken
// invariant, a crash or a sanitizer report — is a bug.  Programs that compile are also
// evaluated, encoded/decoded, and given a support region on a small synthetic timeline.
#pragma once

#include <cstddef>
#include <cstdint>

namespace appl::fuzz {

void RunPriorInput(const uint8_t* data, size_t size);

}  // namespace appl::fuzz
