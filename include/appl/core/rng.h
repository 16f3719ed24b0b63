// Deterministic random numbers.  The standard library's distributions differ between
// implementations, so APPL draws its own: xoshiro256** seeded through SplitMix64, and
// uniform doubles from the top 53 bits.  The same seed gives the same stream on every
// platform and build.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

namespace appl {

/// SplitMix64 finalizer: a bijective 64-bit mix.
uint64_t Mix64(uint64_t x);

/// Derives a seed from a tag and up to three integers (e.g. task name, split, cell, index).
/// Different arguments give statistically independent seeds.
uint64_t DeriveSeed(std::string_view tag, uint64_t a = 0, uint64_t b = 0, uint64_t c = 0);

/// xoshiro256** generator.
class Rng {
 public:
  explicit Rng(uint64_t seed);

  /// Next raw 64-bit value.
  uint64_t NextU64();
  /// Uniform double in [0, 1).
  double Uniform();
  /// Uniform double in [lo, hi).
  double Uniform(double lo, double hi);
  /// Uniform integer in [0, n); n > 0.
  uint64_t UniformInt(uint64_t n);
  /// Standard normal draw (Marsaglia's polar method; the spare value is kept, and is part
  /// of the state).
  double Normal();

  /// The complete generator state, for checkpoints: 4 words of xoshiro state, then the
  /// spare normal's bits and a flag word.
  std::array<uint64_t, 6> State() const;
  void SetState(const std::array<uint64_t, 6>& state);

 private:
  uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace appl
