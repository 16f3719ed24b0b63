// Test helper: expects `statement` to throw `exc_type` whose what() contains `substring`
// (Drake's DRAKE_EXPECT_THROWS_MESSAGE, without regular expressions).
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "appl/core/error.h"

#define APPL_EXPECT_THROWS_MESSAGE(statement, exc_type, substring)                    \
  do {                                                                                \
    bool appl_thrown_ = false;                                                        \
    try {                                                                             \
      statement;                                                                      \
    } catch (const exc_type& e) {                                                     \
      appl_thrown_ = true;                                                            \
      EXPECT_NE(std::string(e.what()).find(substring), std::string::npos)             \
          << "message was: " << e.what() << "\nexpected it to contain: " << substring; \
    }                                                                                 \
    EXPECT_TRUE(appl_thrown_) << #statement " did not throw " #exc_type;               \
  } while (0)
