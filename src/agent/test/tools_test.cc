// Typed tools: valijson validation of arguments and the never-throwing Call.
#include <gtest/gtest.h>

#include "appl/agent/tools.h"
#include "appl/core/error.h"

namespace appl::agent {
namespace {
using nlohmann::json;

json Schema() {
  return json::parse(R"({
    "type": "object",
    "properties": {
      "name": {"type": "string", "minLength": 1},
      "count": {"type": "integer", "minimum": 1, "maximum": 10},
      "tags": {"type": "array", "items": {"type": "string", "enum": ["a", "b"]}},
      "inner": {"type": "object", "properties": {"x": {"type": "number"}}, "required": ["x"],
                "additionalProperties": false}
    },
    "required": ["name"],
    "additionalProperties": false
  })");
}

TEST(ValidateTest, AcceptsAValidInstance) {
  EXPECT_FALSE(ValidateAgainstSchema(Schema(), {{"name", "n"}, {"count", 3}, {"tags", {"a"}}, {"inner", {{"x", 1.5}}}}));
}

TEST(ValidateTest, TypeViolationNamesTheFieldAndValue) {
  const auto e = ValidateAgainstSchema(Schema(), {{"name", "n"}, {"count", "three"}});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/count");
  EXPECT_EQ(e->value, "\"three\"");
  EXPECT_EQ(e->rule, "schema-type");
}

TEST(ValidateTest, MissingKeyNamesTheKey) {
  const auto e = ValidateAgainstSchema(Schema(), {{"count", 2}, {"inner", {{"x", 1}}}});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/name");
  EXPECT_EQ(e->value, "(missing)");
  EXPECT_EQ(e->rule, "schema-required");
}

TEST(ValidateTest, NestedViolationsNameTheDeepestPath) {
  auto e = ValidateAgainstSchema(Schema(), {{"name", "n"}, {"tags", {"a", "zz"}}});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/tags/1");
  EXPECT_EQ(e->value, "\"zz\"");
  EXPECT_EQ(e->rule, "schema-enum");
  e = ValidateAgainstSchema(Schema(), {{"name", "n"}, {"inner", json::object()}});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/inner/x");
  EXPECT_EQ(e->rule, "schema-required");
  e = ValidateAgainstSchema(Schema(), {{"name", "n"}, {"count", 11}});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/count");
  EXPECT_EQ(e->value, "11");
  EXPECT_EQ(e->rule, "schema-maximum");
}

TEST(ValidateTest, UnknownKeyIsNamed) {
  const auto e = ValidateAgainstSchema(Schema(), {{"name", "n"}, {"colour", "red"}});
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/colour");
  EXPECT_EQ(e->value, "\"red\"");
  EXPECT_EQ(e->rule, "schema-additional-property");
}

TEST(ValidateTest, ArgumentsThatAreNotAnObject) {
  const auto e = ValidateAgainstSchema(Schema(), json::array({1, 2}));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->field, "/");
  EXPECT_EQ(e->rule, "schema-type");
}

TEST(ToolboxTest, CallsNeverThrow) {
  Toolbox box;
  int runs = 0;
  box.Add({"echo", "Returns its arguments.", Schema()}, [&](const json& a) {
    ++runs;
    return a;
  });
  box.Add({"refuse", "Always refuses.", {{"type", "object"}}},
          [](const json&) -> json { throw ToolRefusal("/x", "1", "some-rule", "refused on purpose"); });
  box.Add({"user-error", "Throws appl::Error.", {{"type", "object"}}},
          [](const json&) -> json { throw Error("bad input"); });
  box.Add({"bug", "Throws a standard exception.", {{"type", "object"}}},
          [](const json&) -> json { throw std::out_of_range("oops"); });

  ToolResult r = box.Call("echo", {{"name", "x"}});
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.value, (json{{"name", "x"}}));
  EXPECT_EQ(runs, 1);

  r = box.Call("echo", {{"name", 5}});
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.field, "/name");
  EXPECT_EQ(runs, 1) << "the handler must not run on invalid arguments";

  r = box.Call("nope", json::object());
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.rule, "unknown-tool");
  EXPECT_EQ(r.error.field, "tool");
  EXPECT_EQ(r.error.value, "nope");
  EXPECT_NE(r.error.message.find("echo"), std::string::npos) << "lists the known tools";

  r = box.Call("refuse", json::object());
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.ToJson(), (json{{"field", "/x"}, {"value", "1"}, {"rule", "some-rule"}, {"message", "refused on purpose"}}));
  EXPECT_EQ(r.ToJson().at("ok"), false);

  r = box.Call("user-error", json::object());
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.rule, "error");
  r = box.Call("bug", json::object());
  ASSERT_FALSE(r.ok);
  EXPECT_EQ(r.error.rule, "internal");

  EXPECT_EQ(box.Names(), (std::vector<std::string>{"echo", "refuse", "user-error", "bug"}));
  EXPECT_EQ(box.Describe()[0].at("description"), "Returns its arguments.");
}

TEST(ToolboxTest, DuplicateOrBrokenSchemasAreBugs) {
  Toolbox box;
  box.Add({"a", "A.", {{"type", "object"}}}, [](const json& a) { return a; });
  EXPECT_THROW(box.Add({"a", "Again.", {{"type", "object"}}}, [](const json& a) { return a; }), InternalError);
  EXPECT_THROW(box.Add({"b", "Broken.", {{"type", 7}}}, [](const json& a) { return a; }), InternalError);
}

}  // namespace
}  // namespace appl::agent
