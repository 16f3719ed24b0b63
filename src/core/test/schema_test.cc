#include "appl/core/schema.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl {
namespace {

ObservationSchema Small() {
  return ObservationSchema(
      "small", {{"hand_pos", 3, FieldKind::kPoint, "world", "m", "tool centre point"},
                {"gripper", 1, FieldKind::kScalar, "", "1", "aperture"},
                {"puck_quat", 4, FieldKind::kQuat, "world", "1", "orientation"}});
}

TEST(SchemaTest, OffsetsAndDims) {
  const auto s = Small();
  EXPECT_EQ(s.dim(), 8);
  EXPECT_EQ(s.OffsetOf("hand_pos"), 0);
  EXPECT_EQ(s.OffsetOf("gripper"), 3);
  EXPECT_EQ(s.OffsetOf("puck_quat"), 4);
  EXPECT_EQ(s.Field("puck_quat").dim, 4);
}

TEST(SchemaTest, UnknownFieldListsKnownOnes) {
  APPL_EXPECT_THROWS_MESSAGE(Small().OffsetOf("handle_pos"), Error,
                             "no field 'handle_pos' (known: hand_pos, gripper, puck_quat)");
}

TEST(SchemaTest, JsonRoundTrip) {
  const auto s = Small();
  const auto back = ObservationSchema::FromJson(s.ToJson());
  EXPECT_EQ(back, s);
  EXPECT_EQ(back.OffsetOf("puck_quat"), 4);
}

TEST(SchemaTest, RejectsDuplicateAndWrongKindDims) {
  APPL_EXPECT_THROWS_MESSAGE(
      ObservationSchema("bad", {{"a", 1, FieldKind::kScalar, "", "", ""},
                                {"a", 1, FieldKind::kScalar, "", "", ""}}),
      Error, "field 'a' appears twice");
  APPL_EXPECT_THROWS_MESSAGE(
      ObservationSchema("bad", {{"p", 2, FieldKind::kPoint, "world", "m", ""}}), Error,
      "kind point requires dim 3");
}

TEST(SchemaTest, FromJsonChecksStatedDim) {
  auto j = Small().ToJson();
  j["dim"] = 9;
  APPL_EXPECT_THROWS_MESSAGE(ObservationSchema::FromJson(j), Error,
                             "stated dim 9 does not match the sum of field dims 8");
}

}  // namespace
}  // namespace appl
