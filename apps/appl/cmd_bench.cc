// appl bench dp — diffusion-policy engine speed, with the arithmetic behind it.
#include <cstdio>

#include "appl/core/error.h"
#include "appl/policy/bench.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  const std::string what = args.Get("WHAT");
  APPL_CHECK(what == "dp", "appl bench: unknown benchmark '", what,
             "' (known: dp; the simulator benchmarks are build/bench/bench_tasks)");
  policy::DpBenchOptions o;
  o.recipe = policy::Recipe::Preset(args.Get("recipe"));
  o.threads = static_cast<int>(args.GetInt("threads"));
  o.update_batch = static_cast<int>(args.GetInt("batch"));
  o.updates = static_cast<int>(args.GetInt("updates"));
  o.chunks = static_cast<int>(args.GetInt("chunks"));
  o.large_batch = static_cast<int>(args.GetInt("chunk-batch"));
  o.repeats = static_cast<int>(args.GetInt("repeats"));
  o.profile_top = static_cast<int>(args.GetInt("profile"));
  APPL_CHECK(o.threads >= 1 && o.update_batch >= 1 && o.updates >= 1 && o.chunks >= 1 && o.repeats >= 1 &&
                 o.large_batch >= 1,
             "appl bench dp: --threads, --batch, --updates, --chunks, --repeats and --chunk-batch must be positive");
  APPL_CHECK(o.profile_top >= 0, "appl bench dp: --profile ", o.profile_top, " must be >= 0");
  const policy::DpBenchResult r = policy::RunDpBenchmark(o);
  const double gf_update = r.update_gflop / (r.update_ms * 1e-3);
  const double gf_b1 = r.chunk_gflop_batch1 / (r.chunk_ms_batch1 * 1e-3);
  const double gf_bl = r.chunk_gflop_large / (r.chunk_ms_large * 1e-3);
  std::printf("network: %lld parameters, %.2f M MACs = %.1f MFLOP per sample per denoiser pass (horizon %d)\n",
              static_cast<long long>(r.parameters), r.macs_per_sample / 1e6, 2 * r.macs_per_sample / 1e6,
              o.recipe.horizon);
  std::printf("threads: %d\n", r.threads);
  std::printf("training update, batch %d:   %8.1f ms   %6.2f GFLOP (3 x forward x batch)   %6.1f GFLOP/s\n",
              o.update_batch, r.update_ms, r.update_gflop, gf_update);
  std::printf("chunk %s-%d, batch 1:      %8.1f ms   %6.3f GFLOP (steps x forward)         %6.1f GFLOP/s\n",
              policy::Name(o.recipe.sampler), o.recipe.sampling_steps, r.chunk_ms_batch1, r.chunk_gflop_batch1, gf_b1);
  std::printf("chunk %s-%d, batch %d:    %8.1f ms   %6.2f GFLOP                          %6.1f GFLOP/s\n",
              policy::Name(o.recipe.sampler), o.recipe.sampling_steps, o.large_batch, r.chunk_ms_large,
              r.chunk_gflop_large, gf_bl);
  std::printf("machine: float32 1024^3 matmul %.1f GFLOP/s (attainable); theoretical peak %.1f GFLOP/s = %s\n",
              r.sgemm_gflops, r.peak_gflops, r.peak_note.c_str());
  std::printf("fraction of the matmul rate: update %.0f%%, chunk batch 1 %.0f%%, chunk batch %d %.0f%%\n",
              100 * gf_update / r.sgemm_gflops, 100 * gf_b1 / r.sgemm_gflops, o.large_batch,
              100 * gf_bl / r.sgemm_gflops);
  auto print_profile = [](const char* phase, double wall_ms, const std::vector<policy::OpTime>& ops) {
    if (ops.empty()) return;
    std::printf("\nprofile of %s (%.1f ms each under the profiler), top operators by self time:\n", phase, wall_ms);
    std::printf("  %9s %6s %8s  %s\n", "self ms", "share", "calls", "operator");
    for (const auto& op : ops)
      std::printf("  %9.2f %5.1f%% %8.1f  %s\n", op.self_ms, 100 * op.self_ms / wall_ms, op.calls, op.name.c_str());
  };
  print_profile("a training update", r.update_profiled_ms, r.update_profile);
  print_profile("a chunk at batch 1", r.chunk_profiled_ms_batch1, r.chunk_profile_batch1);
  const std::string large = "a chunk at batch " + std::to_string(o.large_batch);
  print_profile(large.c_str(), r.chunk_profiled_ms_large, r.chunk_profile_large);
  return 0;
}

}  // namespace

Command MakeBenchCommand() {
  Command c;
  c.name = "bench";
  c.summary = "benchmark the diffusion-policy engine (appl bench dp)";
  c.description =
      "Times a training update of the check-figure network (action 4, condition 90) and an "
      "action chunk at batch 1 and 100 (--chunk-batch), counts their FLOPs from the layer shapes (2 x MACs of "
      "the convolutions and linears; an update is about 3 forward passes), and prints the "
      "achieved rate next to this machine's float32 matmul rate and theoretical peak.";
  c.positionals = {{"WHAT", "dp: the diffusion policy"}};
  c.examples = {"appl bench dp --threads 2", "appl bench dp --profile 15 --repeats 1"};
  c.flags = {{"threads", "N", "intra-op threads", "2", false},
             {"recipe", "NAME", "recipe whose network and sampler to time", "exp1", false},
             {"batch", "B", "training batch size", "128", false},
             {"updates", "N", "timed training updates per round", "10", false},
             {"chunks", "N", "timed chunks per batch size and round", "10", false},
             {"chunk-batch", "B", "the larger chunk batch (the other is 1)", "100", false},
             {"repeats", "R", "timed rounds; each figure is the median round", "5", false},
             {"profile", "N", "also profile each phase and print its N costliest operators by self time (0: off)", "0", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
