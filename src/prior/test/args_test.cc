// Call arguments of prior programs ("args"): object arguments follow the object a call
// names, number arguments are constants, declarations and calls are checked, and a
// program written in an argument's terms is callable on another object of the same kind.
#include <gtest/gtest.h>

#include <cmath>

#include "appl/prior/describe.h"
#include "appl/prior/program.h"
#include "appl/tasks/registry.h"
#include "appl/tasks/task.h"

namespace appl::prior {
namespace {

using nlohmann::json;

// drawer-exchange: red_pos/red_quat, blue_pos/blue_quat, pad_pos, tcp_pos, ...
const tasks::TaskSpec& Spec() { return tasks::FindTask("drawer-exchange").spec(); }
const ObservationSchema& Obs() { return Spec().schema; }
const ObservationSchema& Actions() { return *Spec().action_schema; }

json Block(json extra = json::object()) {
  json a = {{"type", "object"}, {"one_of", {"red", "blue"}}, {"train_from", "grasped"}, {"about", "the block to move"}};
  a.update(extra);
  return a;
}

json Program1(json args, json inputs) {
  return {{"id", "drawer-exchange.args-test"}, {"task", "drawer-exchange"}, {"summary", "test"},
          {"args", std::move(args)},           {"inputs", std::move(inputs)}};
}

Program Compile(const json& j) { return Program::Compile(j, Obs(), Actions()); }

// Expects f to throw appl::Error whose message holds every part.
template <typename F>
void ExpectError(F&& f, const std::vector<std::string>& parts) {
  try {
    f();
  } catch (const Error& e) {
    for (const auto& part : parts) EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    return;
  }
  ADD_FAILURE() << "did not throw; expected: " << parts.front();
}

std::vector<Diagnostic> Diags(const json& j) {
  try {
    Compile(j);
  } catch (const ProgramError& e) {
    return e.diagnostics();
  }
  ADD_FAILURE() << "compiled: " << j.dump();
  return {};
}

// One observation row with chosen values in a few fields (the rest zero).
std::vector<double> Row(const std::map<std::string, std::vector<double>>& values) {
  std::vector<double> row(static_cast<size_t>(Obs().dim()), 0.0);
  for (const auto& [field, v] : values)
    for (size_t i = 0; i < v.size(); ++i) row[static_cast<size_t>(Obs().OffsetOf(field)) + i] = v[i];
  return row;
}

std::vector<double> Inputs(const Program& p, const std::vector<double>& row, const ArgBinding* args,
                           const double* shift = nullptr) {
  const Timeline tl{row.data(), 1, Obs().dim(), shift, args};
  std::vector<double> phi(p.input_dim()), gate(p.input_dim());
  p.Inputs(tl, 0, phi.data(), gate.data());
  return phi;
}

const std::map<std::string, std::vector<double>> kScene = {
    {"tcp_pos", {0.40, 0.00, 0.30}},       {"red_pos", {0.50, 0.10, 0.02}},
    {"red_quat", {1, 0, 0, 0}},            {"blue_pos", {0.55, -0.20, 0.02}},
    {"blue_quat", {0.9239, 0, 0, 0.3827}}, {"pad_pos", {0.45, 0.25, 0.0}},
};

TEST(ArgsTest, AnObjectArgumentReadsTheObjectTheCallNames) {
  const Program p = Compile(Program1({{"object", Block()}}, {{{"name", "rel"}, {"expr", "object_pos - tcp_pos"}},
                                                            {{"name", "rot"}, {"expr", "object_quat"}}}));
  ASSERT_EQ(p.args().size(), 1u);
  EXPECT_EQ(p.args()[0].suffixes, (std::vector<std::string>{"pos", "quat"}));
  EXPECT_EQ(p.args()[0].dim, 7);
  EXPECT_EQ(p.inputs()[0].fields, (std::vector<std::string>{"object_pos", "tcp_pos"}));
  const std::vector<double> row = Row(kScene);
  const ArgBinding red = p.Bind({{"object", "red"}}), blue = p.Bind({{"object", "blue"}});
  EXPECT_EQ(red.values(), json({{"object", "red"}}));
  const std::vector<double> r = Inputs(p, row, &red), b = Inputs(p, row, &blue), d = Inputs(p, row, nullptr);
  EXPECT_NEAR(r[0], 0.10, 1e-12);
  EXPECT_NEAR(r[1], 0.10, 1e-12);
  EXPECT_NEAR(b[0], 0.15, 1e-12);
  EXPECT_NEAR(b[1], -0.20, 1e-12);
  EXPECT_NEAR(b[3 + 3], 0.3827, 1e-12);  // blue's quaternion z
  EXPECT_EQ(d, r);                       // no binding: the default, the first of one_of
  const ArgBinding def = p.Bind(json::object());
  EXPECT_EQ(def.values(), json({{"object", "red"}}));
}

TEST(ArgsTest, TheSameProgramOnTheOtherObjectSeesTheSameScene) {
  // The skill is demonstrated on red; called on blue where red was, its inputs are the ones
  // it was trained on.  That is what makes a skill callable on another object.
  const Program p = Compile(Program1({{"object", Block()}}, {{{"name", "rel"}, {"expr", "object_pos - tcp_pos"}},
                                                            {{"name", "to_pad"}, {"expr", "pad_pos - object_pos"}},
                                                            {{"name", "rot"}, {"expr", "object_quat"}}}));
  auto swapped = kScene;
  std::swap(swapped["red_pos"], swapped["blue_pos"]);
  std::swap(swapped["red_quat"], swapped["blue_quat"]);
  const ArgBinding red = p.Bind({{"object", "red"}}), blue = p.Bind({{"object", "blue"}});
  EXPECT_EQ(Inputs(p, Row(kScene), &red), Inputs(p, Row(swapped), &blue));
  EXPECT_NE(Inputs(p, Row(kScene), &red), Inputs(p, Row(swapped), &red));
}

TEST(ArgsTest, ANumberArgumentIsAConstantOfTheCall) {
  const Program p = Compile(Program1(
      {{"height", {{"type", "number"}, {"range", {0.0, 0.3}}, {"unit", "m"}, {"default", 0.1}, {"about", "lift"}}}},
      {{{"name", "h"}, {"expr", "height"}}, {{"name", "goal"}, {"expr", "tcp_pos[2] - height"}}}));
  const std::vector<double> row = Row(kScene);
  const ArgBinding b = p.Bind({{"height", 0.25}});
  EXPECT_DOUBLE_EQ(Inputs(p, row, &b)[0], 0.25);
  EXPECT_NEAR(Inputs(p, row, &b)[1], 0.05, 1e-12);
  EXPECT_DOUBLE_EQ(Inputs(p, row, nullptr)[0], 0.1);
  EXPECT_EQ(p.arg_fields().size(), 1u);
  EXPECT_EQ(p.arg_fields()[0].unit, "m");
}

TEST(ArgsTest, BadDeclarationsNameTheArgumentAndTheRule) {
  const json in = {{{"name", "rel"}, {"expr", "tcp_pos"}}};
  auto first = [&](const json& args) {
    const auto d = Diags(Program1(args, in));
    return d.empty() ? Diagnostic{} : d[0];
  };
  Diagnostic d = first({{"object", Block({{"one_of", {"red", "green"}}})}});
  EXPECT_EQ(d.path, "/args/object");
  EXPECT_EQ(d.rule, "unknown-field");
  EXPECT_NE(d.message.find("'green' names no object"), std::string::npos) << d.message;
  d = first({{"object", Block({{"one_of", {"red", "pad"}}})}});  // pad has no quaternion
  EXPECT_EQ(d.rule, "type");
  EXPECT_NE(d.message.find("pad_quat"), std::string::npos) << d.message;
  d = first({{"object", Block({{"default", "blue_block"}})}});
  EXPECT_EQ(d.rule, "range");
  d = first({{"object", Block({{"train_from", "held"}})}});
  EXPECT_EQ(d.rule, "unknown-name");
  d = first({{"object", Block({{"type", "string"}})}});
  EXPECT_EQ(d.rule, "type");
  EXPECT_NE(d.message.find("object, number"), std::string::npos) << d.message;
  d = first({{"red", Block()}});  // red_pos is already a field
  EXPECT_EQ(d.rule, "duplicate");
  d = first({{"tcp_pos", {{"type", "number"}, {"range", {0, 1}}, {"unit", "m"}}}});
  EXPECT_EQ(d.rule, "duplicate");
  d = first({{"h", {{"type", "number"}, {"range", {1, 0}}, {"unit", "m"}}}});
  EXPECT_EQ(d.rule, "range");
  d = first({{"h", {{"type", "number"}, {"range", {0, 1}}}}});
  EXPECT_EQ(d.rule, "missing-key");
  d = first({{"h", {{"type", "number"}, {"range", {0, 1}}, {"unit", "m"}, {"default", 2}}}});
  EXPECT_EQ(d.rule, "range");
  d = first({{"object", Block({{"colour", "red"}})}});
  EXPECT_EQ(d.rule, "unknown-key");
  // A let may not take an argument field's name.
  json p = Program1({{"object", Block()}}, in);
  p["let"] = {{"object_pos", "tcp_pos"}};
  EXPECT_EQ(Diags(p).at(0).rule, "duplicate");
  // Unknown names list the argument fields.
  const auto u = Diags(Program1({{"object", Block()}}, {{{"name", "x"}, {"expr", "objekt_pos"}}}));
  ASSERT_FALSE(u.empty());
  EXPECT_NE(u[0].message.find("object_pos (argument)"), std::string::npos) << u[0].message;
}

TEST(ArgsTest, BindRefusesWhatTheDeclarationsDoNotAllow) {
  const Program p = Compile(
      Program1({{"object", Block()}, {"height", {{"type", "number"}, {"range", {0.0, 0.3}}, {"unit", "m"}}}},
               {{{"name", "rel"}, {"expr", "object_pos - tcp_pos"}}, {{"name", "h"}, {"expr", "height"}}}));
  ExpectError([&] { p.Bind({{"object", "green"}}); }, {"argument 'object' = 'green' is not one of red, blue"});
  ExpectError([&] { p.Bind({{"object", 3}}); }, {"argument 'object' = 3", "must be one of red, blue"});
  ExpectError([&] { p.Bind({{"height", 0.5}}); }, {"argument 'height' = 0.5 is outside [0, 0.3] m"});
  ExpectError([&] { p.Bind({{"height", "high"}}); }, {"argument 'height'", "must be a number"});
  ExpectError([&] { p.Bind({{"colour", "red"}}); }, {"argument 'colour' is not declared", "arguments: height, object"});
  ExpectError([&] { p.Bind(json::array()); }, {"must be a JSON object"});
  const Program none = Compile(Program1(json::object(), {{{"name", "t"}, {"expr", "tcp_pos"}}}));
  ExpectError([&] { none.Bind({{"object", "red"}}); }, {"it takes no arguments"});
  // A binding made for one program cannot evaluate another.
  const ArgBinding b = p.Bind(json::object());
  const std::vector<double> row = Row(kScene);
  const Program other = Compile(Program1({{"object", Block()}}, {{{"name", "rel"}, {"expr", "object_pos"}}}));
  ExpectError([&] { Inputs(other, row, &b); }, {"the argument binding has 8 slots", "have 7"});
}

TEST(ArgsTest, SchemaAndTrainingBindingsComeFromTheDeclarations) {
  const Program p = Compile(
      Program1({{"object", Block()}, {"height", {{"type", "number"}, {"range", {0.0, 0.3}}, {"unit", "m"}}}},
               {{{"name", "rel"}, {"expr", "object_pos - tcp_pos"}}}));
  const json s = p.ArgsSchema();
  EXPECT_EQ(s.at("$schema"), "http://json-schema.org/draft-07/schema#");
  EXPECT_EQ(s.at("additionalProperties"), false);
  EXPECT_EQ(s.at("properties").at("object").at("enum"), json({"red", "blue"}));
  EXPECT_EQ(s.at("properties").at("object").at("default"), "red");
  EXPECT_DOUBLE_EQ(s.at("properties").at("height").at("maximum").get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(s.at("properties").at("height").at("default").get<double>(), 0.15);  // the middle
  EXPECT_FALSE(s.contains("required"));
  EXPECT_EQ(p.TrainingArgs({{"grasped", "blue"}}), json({{"object", "blue"}}));
  EXPECT_EQ(p.TrainingArgs(json::object()), json::object());
  ExpectError([&] { p.TrainingArgs({{"grasped", "drawer"}}); },
              {"training binds argument 'object' to the segment's grasped object 'drawer'", "not one of red, blue"});
  const Program none = Compile(Program1(json::object(), {{{"name", "t"}, {"expr", "tcp_pos"}}}));
  EXPECT_EQ(none.ArgsSchema().at("properties"), json::object());
  EXPECT_EQ(none.ArgsSchema().at("description"), "this policy takes no call arguments");
}

TEST(ArgsTest, ArgumentFieldsMoveWithTheirObjectUnderAugmentationAndInvariances) {
  // The augmentation moves red, blue and the TCP together: object_pos moves with whichever
  // block the episode names, so the relation is label-preserving.
  json j = Program1({{"object", Block()}}, {{{"name", "rel"}, {"expr", "object_pos - tcp_pos"}}});
  j["frames"] = {{"OBJ", {{"type", "point"}, {"origin", "object_pos"}}}};
  j["action"] = {{"tcp_pos", {{"codec", "frame"}, {"frame", "OBJ"}}}};
  j["augment"] = {{{"type", "translate"}, {"fields", {"red_pos", "blue_pos", "tcp_pos"}}, {"range", {0.02, 0.02, 0}}}};
  const Program p = Compile(j);
  const ArgBinding blue = p.Bind({{"object", "blue"}});
  std::vector<double> shift(static_cast<size_t>(Obs().dim()), 0.0);
  for (const char* f : {"red_pos", "blue_pos", "tcp_pos"}) shift[Obs().OffsetOf(f)] = 0.02;
  const std::vector<double> row = Row(kScene);
  const std::vector<double> plain = Inputs(p, row, &blue), moved = Inputs(p, row, &blue, shift.data());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(plain[i], moved[i], 1e-12);
  // Moving only red (and the TCP) moves object_pos for some calls and not for others.
  j["augment"][0]["fields"] = {"red_pos", "tcp_pos"};
  const auto d = Diags(j);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "not-invariant");

  // The measured invariances follow the binding of each trajectory.
  const Program q = Compile(Program1({{"object", Block()}}, {{{"name", "rel"}, {"expr", "object_pos - tcp_pos"}}}));
  auto moved_of = [&](const std::string& object) {
    Trajectory t;
    t.length = 3;
    for (int k = 0; k < 3; ++k) {
      auto scene = kScene;
      scene["red_pos"][0] += 0.01 * k;  // red and blue move in different ways
      scene["blue_pos"][1] += 0.02 * k;
      const std::vector<double> r = Row(scene);
      t.obs.insert(t.obs.end(), r.begin(), r.end());
    }
    t.actions.assign(static_cast<size_t>(3 * Actions().dim()), 0.0);
    t.args = q.Bind({{"object", object}});
    std::vector<std::string> out;
    for (const auto& inv : MeasureInvariances(q, {t}))
      if (inv.name == "move:red" && !inv.inputs_changed.empty()) out.push_back("red");
    return out;
  };
  EXPECT_EQ(moved_of("red"), std::vector<std::string>{"red"});
  EXPECT_EQ(moved_of("blue"), std::vector<std::string>{});
}

TEST(ArgsTest, AnInstructionIsABagOfItsKnownWords) {
  const json instr = {{"type", "instruction"},
                      {"one_of", {"drawer open", "red to pad", "blue to drawer"}},
                      {"train_from", "instruction"}};
  const Program p = Compile(Program1({{"say", instr}}, {{{"name", "say"}, {"expr", "say"}}}));
  ASSERT_EQ(p.args()[0].vocabulary, (std::vector<std::string>{"blue", "drawer", "open", "pad", "red", "to"}));
  EXPECT_EQ(p.input_dim(), 6);
  const std::vector<double> row = Row(kScene);
  const ArgBinding b = p.Bind({{"say", "Put the BLUE block into the drawer!"}});  // 'the', 'block', 'into' unknown
  const std::vector<double> v = Inputs(p, row, &b);
  const double h = 1 / std::sqrt(2.0);
  EXPECT_EQ(v, (std::vector<double>{h, h, 0, 0, 0, 0}));
  EXPECT_EQ(Inputs(p, row, nullptr)[1], h);  // the default: the first instruction, "drawer open"
  ExpectError([&] { p.Bind({{"say", "close the lid"}}); }, {"'close the lid' shares no word", "blue, drawer, open"});
  ExpectError([&] { p.Bind({{"say", 7}}); }, {"must be a text"});
  EXPECT_EQ(p.TrainingArgs({{"instruction", "red to pad"}}), json({{"say", "red to pad"}}));
  const json schema = p.ArgsSchema().at("properties").at("say");
  EXPECT_EQ(schema.at("type"), "string");
  EXPECT_EQ(schema.at("examples").size(), 3u);
  json bad = instr;
  bad["one_of"] = {"drawer open", "!!"};
  EXPECT_EQ(Diags(Program1({{"say", bad}}, {{{"name", "t"}, {"expr", "tcp_pos"}}})).at(0).rule, "syntax");
  bad = instr;
  bad["default"] = "close the lid";
  EXPECT_EQ(Diags(Program1({{"say", bad}}, {{{"name", "t"}, {"expr", "tcp_pos"}}})).at(0).rule, "range");
  bad = instr;
  bad["train_from"] = "grasped";
  EXPECT_EQ(Diags(Program1({{"say", bad}}, {{{"name", "t"}, {"expr", "tcp_pos"}}})).at(0).rule, "unknown-name");
}

}  // namespace
}  // namespace appl::prior
