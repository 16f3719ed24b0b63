#include "appl/policy/bench.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <thread>

#include <torch/csrc/autograd/profiler_legacy.h>

#include "appl/core/rng.h"
#include "appl/policy/network.h"
#include "appl/policy/optimizer.h"
#include "appl/policy/scheduler.h"
#include "appl/policy/trainer.h"

namespace appl::policy {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Median over `repeats` rounds of the mean time of `n` calls of `f`, in ms.
template <typename F>
double MedianMs(int repeats, int n, F&& f) {
  std::vector<double> rounds;
  for (int r = 0; r < std::max(1, repeats); ++r) {
    const auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) f();
    rounds.push_back(Ms(t0, Clock::now()) / n);
  }
  std::sort(rounds.begin(), rounds.end());
  return rounds[rounds.size() / 2];
}

// Theoretical float32 peak: cores × clock × FLOPs per cycle, from /proc/cpuinfo flags
// (AVX-512: 2 FMA units × 16 lanes × 2; AVX2: 2 × 8 × 2).  An estimate, stated as such.
double TheoreticalPeak(int threads, std::string* note) {
  std::ifstream f("/proc/cpuinfo");
  std::string line, flags;
  double mhz = 0;
  while (std::getline(f, line)) {
    if (mhz == 0 && line.rfind("cpu MHz", 0) == 0) mhz = std::stod(line.substr(line.find(':') + 1));
    if (flags.empty() && line.rfind("flags", 0) == 0) flags = line;
  }
  if (mhz == 0 || flags.empty()) {
    *note = "unknown (no cpu MHz / flags in /proc/cpuinfo)";
    return 0;
  }
  const bool avx512 = flags.find(" avx512f") != std::string::npos;
  const bool avx2 = flags.find(" avx2") != std::string::npos && flags.find(" fma") != std::string::npos;
  const int per_cycle = avx512 ? 64 : avx2 ? 32 : 8;
  *note = std::to_string(threads) + " core(s) x " + std::to_string(static_cast<int>(mhz)) + " MHz x " +
          std::to_string(per_cycle) + " FLOP/cycle (" + (avx512 ? "AVX-512" : avx2 ? "AVX2+FMA" : "SSE") +
          ", two FMA units assumed)";
  return threads * mhz * 1e-3 * per_cycle;
}

// Runs `f` n times under LibTorch's profiler; returns the `top` operators by self time per
// call of `f` and the wall time per call (which includes the profiler's own overhead).
template <typename F>
std::vector<OpTime> Profile(int n, int top, double* wall_ms, F&& f) {
  namespace prof = torch::autograd::profiler;
  prof::enableProfilerLegacy(torch::profiler::impl::ProfilerConfig(torch::profiler::impl::ProfilerState::CPU));
  const auto t0 = Clock::now();
  for (int i = 0; i < n; ++i) f();
  *wall_ms = Ms(t0, Clock::now()) / n;
  const prof::thread_event_lists lists = prof::disableProfilerLegacy();
  std::map<std::string, OpTime> by_name;
  for (const auto& events : lists) {
    struct Open {
      const prof::LegacyEvent* start;
      double children_us;
    };
    std::vector<Open> stack;
    for (const auto& e : events) {
      if (e.kind() == prof::EventKind::PushRange) {
        stack.push_back({&e, 0.0});
      } else if (e.kind() == prof::EventKind::PopRange && !stack.empty()) {
        const Open open = stack.back();
        stack.pop_back();
        const double us = open.start->cpuElapsedUs(e);
        if (!stack.empty()) stack.back().children_us += us;
        OpTime& op = by_name[open.start->name()];
        op.name = open.start->name();
        op.self_ms += (us - open.children_us) * 1e-3 / n;
        op.calls += 1.0 / n;
      }
    }
  }
  std::vector<OpTime> ops;
  for (auto& [name, op] : by_name) ops.push_back(op);
  std::sort(ops.begin(), ops.end(), [](const OpTime& a, const OpTime& b) { return a.self_ms > b.self_ms; });
  if (static_cast<int>(ops.size()) > top) ops.resize(top);
  return ops;
}

}  // namespace

DpBenchResult RunDpBenchmark(const DpBenchOptions& o) {
  DpBenchResult r;
  r.threads = ConfigureTorch(o.threads);
  const Recipe& rec = o.recipe;
  const int to = rec.n_obs_steps, h = rec.horizon;
  torch::manual_seed(0);
  // The plain policy's network: its condition is the flattened history (To x D).
  ConditionalUnet1D unet(o.action_dim, to * o.obs_dim, rec.network);
  r.parameters = unet->ParameterCount();
  r.macs_per_sample = static_cast<double>(unet->MacsPerSample(h));
  const double fwd_flop = 2.0 * r.macs_per_sample;

  // Training updates on random data.
  {
    NoiseSchedule schedule(rec.train_diffusion_steps, rec.beta_schedule);
    FlatAdamW opt(unet->parameters(), {rec.beta1, rec.beta2, rec.adam_eps, rec.weight_decay});
    torch::Tensor ema = opt.params().clone();
    const int b = o.update_batch;
    auto cond = torch::randn({b, to * o.obs_dim});
    auto traj = torch::randn({b, h, o.action_dim}).clamp(-1, 1);
    Rng rng(1);
    auto update = [&] {
      auto t = torch::randint(0, rec.train_diffusion_steps, {b}, torch::kInt64);
      auto eps = NormalTensor({b, h, o.action_dim}, rng);
      opt.ZeroGrad();
      auto pred = unet->forward(schedule.AddNoise(traj, eps, t), t, cond);
      auto loss = (pred - eps).pow(2).mean();
      loss.backward();
      opt.ClipGradNorm(rec.grad_clip);
      opt.Step(rec.lr, &ema, rec.ema_decay);
    };
    for (int i = 0; i < 3; ++i) update();
    r.update_ms = MedianMs(o.repeats, o.updates, update);
    r.update_gflop = 3.0 * fwd_flop * b / 1e9;
    if (o.profile_top > 0) r.update_profile = Profile(o.updates, o.profile_top, &r.update_profiled_ms, update);
  }

  // Action chunks: the sampling path of Policy::PredictChunk, without normalization.
  unet->eval();
  NoiseSchedule schedule(rec.train_diffusion_steps, rec.beta_schedule);
  Sampler sampler(schedule, rec.sampler, rec.sampling_steps, rec.clip_sample);
  auto chunk = [&](const std::vector<Rng*>& rngs) {
    torch::InferenceMode guard;
    const int b = static_cast<int>(rngs.size());
    auto cond = torch::randn({b, to * o.obs_dim});
    const PreparedCondition prepared = unet->PrepareCondition(cond);
    auto x = NormalTensor({b, h, o.action_dim}, rngs);
    for (int64_t t : sampler.timesteps()) x = sampler.Step(unet->Denoise(x, t, prepared), t, x, rngs);
    return x;
  };
  for (int pass = 0; pass < 2; ++pass) {
    const int b = pass == 0 ? 1 : o.large_batch;
    std::vector<Rng> gens;
    for (int i = 0; i < b; ++i) gens.emplace_back(DeriveSeed("bench", i));
    std::vector<Rng*> rngs;
    for (auto& g : gens) rngs.push_back(&g);
    for (int i = 0; i < 2; ++i) chunk(rngs);
    const double ms = MedianMs(o.repeats, o.chunks, [&] { chunk(rngs); });
    const double gflop = fwd_flop * b * rec.sampling_steps / 1e9;
    if (o.profile_top > 0) {
      double wall = 0;
      auto ops = Profile(o.chunks, o.profile_top, &wall, [&] { chunk(rngs); });
      (pass == 0 ? r.chunk_profile_batch1 : r.chunk_profile_large) = std::move(ops);
      (pass == 0 ? r.chunk_profiled_ms_batch1 : r.chunk_profiled_ms_large) = wall;
    }
    if (pass == 0) {
      r.chunk_ms_batch1 = ms;
      r.chunk_gflop_batch1 = gflop;
    } else {
      r.chunk_ms_large = ms;
      r.chunk_gflop_large = gflop;
    }
  }

  // Attainable peak: a large float32 matmul.
  {
    auto a = torch::randn({1024, 1024}), b = torch::randn({1024, 1024});
    for (int i = 0; i < 3; ++i) torch::mm(a, b);
    const double ms = MedianMs(o.repeats, 10, [&] { torch::mm(a, b); });
    r.sgemm_gflops = 2.0 * 1024 * 1024 * 1024 / (ms * 1e6);
  }
  r.peak_gflops = TheoreticalPeak(r.threads, &r.peak_note);
  return r;
}

}  // namespace appl::policy
