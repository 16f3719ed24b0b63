#include "appl/policy/normalizer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {

TEST(NormalizerTest, LimitsMapsRangeToUnitIntervalAndCentresConstants) {
  // column 0 in [2, 6], column 1 constant 5
  const std::vector<float> data = {2, 5, 4, 5, 6, 5};
  const Normalizer n = Normalizer::Fit("limits", data, 2, 0.5);
  std::vector<float> x = {2, 5, 6, 5, 4, 5};
  n.Normalize(x.data(), 3);
  EXPECT_FLOAT_EQ(x[0], -1);
  EXPECT_FLOAT_EQ(x[2], 1);
  EXPECT_FLOAT_EQ(x[4], 0);
  EXPECT_FLOAT_EQ(x[1], 0);  // constant dimension: at 0, scaled as if its range were the floor
  EXPECT_FLOAT_EQ(n.scale()[1], 4);
  n.Unnormalize(x.data(), 3);
  EXPECT_FLOAT_EQ(x[0], 2);
  EXPECT_FLOAT_EQ(x[3], 5);
}

// A dimension that jitters by 1e-3 in the data (an object's quaternion component in
// contact) must not be amplified into the thousands: a test-time tilt of 0.05 stays
// within 2 * 0.05 / min_range of the data's centre, not 2 * 0.05 / 1e-3 = 100.
TEST(NormalizerTest, FloorBoundsTheGainOfNearConstantDimensions) {
  std::vector<float> data;
  for (int r = 0; r < 50; ++r) data.insert(data.end(), {0.001f * (r % 2), -1.0f + 0.04f * r});
  for (const char* mode : {"limits", "symmetric", "gaussian"}) {
    SCOPED_TRACE(mode);
    const Normalizer floored = Normalizer::Fit(mode, data, 2, 0.01);
    std::vector<float> x = {0.05f, 0.0f};
    floored.Normalize(x.data(), 1);
    EXPECT_LE(std::abs(x[0]), 2 * 0.05 / 0.01 + 1e-4);
    EXPECT_LE(floored.scale()[0], 2 / 0.01 + 1e-3);
    // the floor does not touch a dimension whose spread exceeds it
    EXPECT_FLOAT_EQ(floored.scale()[1], Normalizer::Fit(mode, data, 2).scale()[1]);
    // without a floor the same tilt is thrown far outside the training interval
    std::vector<float> y = {0.05f, 0.0f};
    Normalizer::Fit(mode, data, 2).Normalize(y.data(), 1);
    EXPECT_GT(std::abs(y[0]), 40);
  }
  EXPECT_DOUBLE_EQ(Normalizer::Fit("limits", data, 2, 0.01).min_range(), 0.01);
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::Fit("limits", data, 2, 0), Error,
                             "normalizer min_range = 0: must be finite and >= 0.0001");
}

TEST(NormalizerTest, SymmetricKeepsZeroAtZeroInsideTheClipInterval) {
  // column 0: a motion that is never negative and often 0; column 1 in [-2, 1];
  // column 2 in [1, 3] (0 outside its range: mapped as limits)
  const std::vector<float> data = {0, -2, 1, 0, 1, 3, 0.5f, 0, 2, 1, 0.5f, 2};
  const Normalizer sym = Normalizer::Fit("symmetric", data, 3);
  std::vector<float> zero = {0, 0, 1};
  sym.Normalize(zero.data(), 1);
  EXPECT_FLOAT_EQ(zero[0], 0);  // limits would put it at -1, the clip boundary
  EXPECT_FLOAT_EQ(zero[1], 0);
  EXPECT_FLOAT_EQ(zero[2], -1);
  std::vector<float> ends = {1, -2, 3};
  sym.Normalize(ends.data(), 1);
  EXPECT_FLOAT_EQ(ends[0], 1);
  EXPECT_FLOAT_EQ(ends[1], -1);
  EXPECT_FLOAT_EQ(ends[2], 1);
  std::vector<float> lim = {0, 0, 1};
  Normalizer::Fit("limits", data, 3).Normalize(lim.data(), 1);
  EXPECT_FLOAT_EQ(lim[0], -1);
  // every normalized sample lies in [-1, 1]
  std::vector<float> all = data;
  sym.Normalize(all.data(), 4);
  for (float v : all) EXPECT_LE(std::abs(v), 1 + 1e-6);
}

TEST(NormalizerTest, NormalizeUnnormalizeRoundTrip) {
  std::vector<float> data;
  for (int r = 0; r < 40; ++r)
    data.insert(data.end(), {0.3f * r - 4, 1e-3f * (r % 3), 7.0f, r % 5 == 0 ? 0.0f : 0.02f * r});
  for (const char* mode : {"limits", "symmetric", "gaussian"}) {
    SCOPED_TRACE(mode);
    const Normalizer n = Normalizer::Fit(mode, data, 4, 0.01);
    std::vector<float> x = data;
    n.Normalize(x.data(), 40);
    n.Unnormalize(x.data(), 40);
    for (size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(x[i], data[i], 1e-5 * (1 + std::abs(data[i])));
  }
}

TEST(NormalizerTest, GaussianStandardizes) {
  const std::vector<float> data = {1, 3, 1, 3};
  const Normalizer n = Normalizer::Fit("gaussian", data, 1);
  std::vector<float> x = {1, 3};
  n.Normalize(x.data(), 2);
  EXPECT_NEAR(x[0], -1, 1e-6);
  EXPECT_NEAR(x[1], 1, 1e-6);
}

TEST(NormalizerTest, JsonRoundTripAndErrors) {
  const Normalizer n = Normalizer::Fit("limits", {0, 1, 2, 3}, 2);
  const Normalizer back = Normalizer::FromJson(n.ToJson(), "t");
  EXPECT_EQ(back.scale(), n.scale());
  EXPECT_EQ(back.offset(), n.offset());
  EXPECT_EQ(back.mode(), "limits");
  EXPECT_DOUBLE_EQ(back.min_range(), Normalizer::kRangeEps);
  nlohmann::json old = n.ToJson();  // files written before the floor was recorded
  old.erase("min_range");
  EXPECT_EQ(Normalizer::FromJson(old, "t").scale(), n.scale());
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::Fit("minmax", {0}, 1), Error, "normalizer mode 'minmax'");
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::Fit("limits", {0, NAN}, 1), Error,
                             "sample 1, dimension 0 is not finite");
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::FromJson({{"mode", "limits"}}, "normalizer.json: obs"),
                             Error, "normalizer.json: obs: expected an object with mode, scale and offset");
}

}  // namespace
}  // namespace appl::policy
