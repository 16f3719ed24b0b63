#include "appl/prior/expr.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl::prior {
namespace {

std::string Canon(const std::string& s) { return ToString(*ParseExpr(s)); }

TEST(ExprTest, PrecedenceAndAssociativity) {
  EXPECT_EQ(Canon("a + b * c"), "(a + (b * c))");
  EXPECT_EQ(Canon("a - b - c"), "((a - b) - c)");
  EXPECT_EQ(Canon("a / b * c"), "((a / b) * c)");
  EXPECT_EQ(Canon("-a * b"), "(-a * b)");
  EXPECT_EQ(Canon("a < b && c >= d || !e"), "(((a < b) && (c >= d)) || !e)");
  EXPECT_EQ(Canon("(a + b) * c"), "((a + b) * c)");
}

TEST(ExprTest, CallsMethodsMembersIndicesVectors) {
  EXPECT_EQ(Canon("C.vec(hand_pos - handle_pos)"), "C.vec((hand_pos - handle_pos))");
  EXPECT_EQ(Canon("latch(ring_pos.z, \"call\")"), "latch(ring_pos.z, \"call\")");
  EXPECT_EQ(Canon("obs[3] + [1, 2.5e-1, x.y]"), "(obs[3] + [1, 0.25, x.y])");
  EXPECT_EQ(Canon("f()"), "f()");
  EXPECT_EQ(Canon("$target.pos"), "$target.pos");
}

TEST(ExprTest, CanonicalTextParsesToItself) {
  for (const char* s : {"4 * P_xy(e)", "select(a > 0, C.point(p), [0, 0, 0])", "-(-x)", "!(a == b)"}) {
    const std::string c = Canon(s);
    EXPECT_EQ(Canon(c), c) << s;
  }
}

TEST(ExprTest, ErrorsNameTheColumn) {
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("a +"), Error, "at column 4: expected a number, name, '(' or '['");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("f(a, b"), Error, "at column 7: expected ',' or ')'");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("a # b"), Error, "at column 3: unexpected character '#'");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("a b"), Error, "at column 3: expected end of expression, got 'b'");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("x[1.5]"), Error, "index must be a non-negative integer");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("\"abc"), Error, "unterminated string");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr("[]"), Error, "empty vector literal");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr(""), Error, "at column 1");
}

TEST(ExprTest, DeepOrLongInputIsRefusedNotACrash) {
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr(std::string(500, '(') + "a" + std::string(500, ')')), Error,
                             "nested deeper than");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr(std::string(300, '-') + "a"), Error, "nested deeper than");
  APPL_EXPECT_THROWS_MESSAGE(ParseExpr(std::string(5000, 'a')), Error, "the limit is 4096");
}

}  // namespace
}  // namespace appl::prior
