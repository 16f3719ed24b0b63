// A training recipe for tests of plumbing, caching and determinism (policy-only, so any
// test that links appl_policy may use it).
#pragma once

#include "appl/policy/recipe.h"

namespace appl::testing {

/// `quick` shrunk to a 16-32 U-Net, 10 updates of batch 8 and DDIM 4: trains in about a
/// second, learns nothing.
inline policy::Recipe TinyRecipe() {
  policy::Recipe r = policy::Recipe::Preset("quick");
  r.network.down_dims = {16, 32};
  r.network.step_embed_dim = 16;
  r.updates = 10;
  r.batch_size = 8;
  r.checkpoint_every = 10;
  r.log_every = 5;
  r.sampling_steps = 4;
  return r;
}

}  // namespace appl::testing
