// Measurements of the diffusion-policy engine on this machine (appl bench dp): training
// update time, action-chunk latency, FLOPs counted from the layer shapes, and the
// achieved rate next to the machine's peak.
#pragma once

#include <string>
#include <vector>

#include "appl/policy/recipe.h"

namespace appl::policy {

struct DpBenchOptions {
  Recipe recipe = Recipe::Preset("exp1");
  int obs_dim = 45;          ///< with To = 2: a global condition of 90 (the check figure)
  int action_dim = 4;
  int threads = 2;
  int update_batch = 128;
  int updates = 10;          ///< timed updates (after 3 warm-up updates)
  int chunks = 10;           ///< timed chunks per batch size (after 2 warm-up chunks)
  int large_batch = 100;
  int repeats = 5;           ///< timed rounds; each figure is the median round (the host is shared)
  int profile_top = 0;       ///< > 0: also profile each phase and keep its top operators by self time
};

/// One operator's share of a profiled phase (LibTorch's profiler; self time excludes the
/// operators it calls).
struct OpTime {
  std::string name;
  double self_ms = 0;   ///< per update or per chunk
  double calls = 0;     ///< per update or per chunk
};

struct DpBenchResult {
  int threads = 0;
  int64_t parameters = 0;
  double macs_per_sample = 0;      ///< one denoiser forward, one sample
  double update_ms = 0;            ///< one training update (forward, backward, AdamW, EMA)
  double update_gflop = 0;         ///< ≈ 3 × forward FLOPs × batch
  double chunk_ms_batch1 = 0;      ///< one action chunk (all sampler steps), batch 1
  double chunk_ms_large = 0;       ///< the same at large_batch
  double chunk_gflop_batch1 = 0;
  double chunk_gflop_large = 0;
  double sgemm_gflops = 0;         ///< measured 1024³ float32 matmul rate (attainable peak)
  double peak_gflops = 0;          ///< theoretical peak from /proc/cpuinfo (0 if unknown)
  std::string peak_note;           ///< how peak_gflops was derived
  std::vector<OpTime> update_profile;       ///< top operators of an update (profile_top > 0)
  std::vector<OpTime> chunk_profile_batch1; ///< top operators of a batch-1 chunk
  std::vector<OpTime> chunk_profile_large;  ///< top operators of a large-batch chunk
  double update_profiled_ms = 0;            ///< wall time per update under the profiler
  double chunk_profiled_ms_batch1 = 0;
  double chunk_profiled_ms_large = 0;
};

DpBenchResult RunDpBenchmark(const DpBenchOptions& options);

}  // namespace appl::policy
