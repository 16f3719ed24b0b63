#include "appl/core/rng.h"

#include <gtest/gtest.h>

#include <set>

namespace appl {
namespace {

TEST(RngTest, SameSeedSameStream) {
  Rng a(42), b(42);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(a.NextU64(), b.NextU64());
}

TEST(RngTest, KnownFirstValuesArePinned) {
  // Pinned so that a change of generator (which would silently change every layout and
  // seed in the project) fails loudly.
  Rng r(0);
  EXPECT_EQ(r.NextU64(), 11091344671253066420ULL);
  EXPECT_EQ(DeriveSeed("pick-place-wall", 1, 2, 3), DeriveSeed("pick-place-wall", 1, 2, 3));
}

TEST(RngTest, UniformStaysInRangeWithCorrectMean) {
  Rng r(7);
  double sum = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = r.Uniform(-2.0, 3.0);
    ASSERT_GE(u, -2.0);
    ASSERT_LT(u, 3.0);
    sum += u;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.02);
}

TEST(RngTest, UniformIntCoversAllValues) {
  Rng r(3);
  std::set<uint64_t> seen;
  for (int i = 0; i < 1000; ++i) {
    const uint64_t v = r.UniformInt(7);
    ASSERT_LT(v, 7u);
    seen.insert(v);
  }
  EXPECT_EQ(seen.size(), 7u);
}

TEST(RngTest, NormalHasUnitMomentsAndStateRestores) {
  Rng r(11);
  double sum = 0, sq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.Normal();
    sum += x;
    sq += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sq / n, 1.0, 0.01);
  r.Normal();  // leaves a spare normal pending
  const auto state = r.State();
  Rng copy(999);
  copy.SetState(state);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(r.Normal(), copy.Normal());
  EXPECT_EQ(r.NextU64(), copy.NextU64());
}

TEST(RngTest, DerivedSeedsDiffer) {
  std::set<uint64_t> seeds;
  for (uint64_t a = 0; a < 50; ++a)
    for (uint64_t b = 0; b < 50; ++b) seeds.insert(DeriveSeed("t", a, b));
  seeds.insert(DeriveSeed("u", 0, 0));
  EXPECT_EQ(seeds.size(), 2501u);
}

}  // namespace
}  // namespace appl
