#include "appl/policy/normalizer.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {

TEST(NormalizerTest, LimitsMapsRangeToUnitIntervalAndCentresConstants) {
  // column 0 in [2, 6], column 1 constant 5
  const std::vector<float> data = {2, 5, 4, 5, 6, 5};
  const Normalizer n = Normalizer::Fit("limits", data, 2);
  std::vector<float> x = {2, 5, 6, 5, 4, 5};
  n.Normalize(x.data(), 3);
  EXPECT_FLOAT_EQ(x[0], -1);
  EXPECT_FLOAT_EQ(x[2], 1);
  EXPECT_FLOAT_EQ(x[4], 0);
  EXPECT_FLOAT_EQ(x[1], 0);  // constant dimension: scale 1, value at 0
  EXPECT_FLOAT_EQ(n.scale()[1], 1);
  n.Unnormalize(x.data(), 3);
  EXPECT_FLOAT_EQ(x[0], 2);
  EXPECT_FLOAT_EQ(x[3], 5);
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
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::Fit("minmax", {0}, 1), Error, "normalizer mode 'minmax'");
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::Fit("limits", {0, NAN}, 1), Error,
                             "sample 1, dimension 0 is not finite");
  APPL_EXPECT_THROWS_MESSAGE(Normalizer::FromJson({{"mode", "limits"}}, "normalizer.json: obs"),
                             Error, "normalizer.json: obs: expected an object with mode, scale and offset");
}

}  // namespace
}  // namespace appl::policy
