#include "appl/core/strings.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl {
namespace {

TEST(StringsTest, FormatDoubleRoundTripsExactly) {
  for (double x : {0.1, -0.035, 1.0 / 3.0, 1e-12, 123456.789, 0.0, -0.0}) {
    const std::string s = FormatDouble(x);
    EXPECT_EQ(ParseDouble(s, "x"), x) << s;
  }
  EXPECT_EQ(FormatDouble(0.25), "0.25");
  EXPECT_EQ(FormatDouble(-0.0), "0");
}

TEST(StringsTest, ParseErrorsNameTheInput) {
  APPL_EXPECT_THROWS_MESSAGE(ParseDouble("1.5x", "--factor"), Error,
                             "--factor: expected a number, got '1.5x'");
  APPL_EXPECT_THROWS_MESSAGE(ParseInt("", "--n"), Error, "--n: expected an integer, got ''");
  EXPECT_EQ(ParseInt("-42", "n"), -42);
}

TEST(StringsTest, SplitAndJoin) {
  const auto parts = Split("a,,b", ',');
  ASSERT_EQ(parts.size(), 3u);
  EXPECT_EQ(parts[1], "");
  EXPECT_EQ(Join(parts, "|"), "a||b");
}

}  // namespace
}  // namespace appl
