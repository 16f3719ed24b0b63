#include "appl/core/error.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl {
namespace {

TEST(ErrorTest, CheckThrowsUserErrorWithStreamedMessage) {
  const int n = -3;
  APPL_EXPECT_THROWS_MESSAGE(APPL_CHECK(n > 0, "--n: expected a positive integer, got ", n),
                             Error, "--n: expected a positive integer, got -3");
}

TEST(ErrorTest, CheckPassesSilently) { EXPECT_NO_THROW(APPL_CHECK(1 + 1 == 2, "never")); }

TEST(ErrorTest, DemandThrowsInternalErrorNamingCondition) {
  const int x = 1;
  APPL_EXPECT_THROWS_MESSAGE(APPL_DEMAND(x == 2, "x was ", x), InternalError,
                             "APPL_DEMAND(x == 2) failed");
  APPL_EXPECT_THROWS_MESSAGE(APPL_DEMAND(x == 2), InternalError, "error_test.cc");
}

}  // namespace
}  // namespace appl
