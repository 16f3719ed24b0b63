// The choices a program makes by name (gate mode, encoder type and pool, auxiliary loss,
// codec and its "at", augmentation type) compile to enums that write back the spelling
// they were read from; a misspelt one is refused with a diagnostic naming its path, the
// offending value, the rule and the spellings that exist.
#include <gtest/gtest.h>

#include "appl/prior/program.h"
#include "appl/tasks/registry.h"

namespace appl::prior {
namespace {

using nlohmann::json;

// drawer-open with two 3-D inputs, one encoder over them and a frame at the handle; each
// case below changes one part.
json Valid() {
  return {{"id", "drawer-open.choices"},
          {"task", "drawer-open"},
          {"summary", "every named choice"},
          {"frames", {{"H", {{"type", "point"}, {"origin", "handle_pos"}}}}},
          {"inputs", {{{"name", "a"}, {"expr", "hand_pos - handle_pos"}}, {{"name", "b"}, {"expr", "goal_pos - handle_pos"}}}},
          {"gates", {{{"name", "g"}, {"when", "gripper_aperture > 0.5"}, {"apply_to", {"b"}}, {"mode", "zero"}}}},
          {"encoders", {{{"name", "e"}, {"type", "relation"}, {"set", {"a", "b"}}, {"out", 8}, {"pool", "max"}}}},
          {"aux", {{{"name", "h"}, {"from", "e"}, {"target", "hand_pos - handle_pos"}, {"loss", "mse"}, {"weight", 0.1}}}},
          {"action", {{"move", {{"codec", "frame"}, {"frame", "H"}, {"at", "step"}}}}},
          {"augment", {{{"type", "translate"}, {"range", {0.01, 0.01, 0.0}}}}}};
}

Program Compile(const json& j) {
  return Program::Compile(j, tasks::FindSingleSkillTask("drawer-open").info().schema, tasks::SingleSkillActionSchema());
}

struct Misspelling {
  std::string pointer;  ///< JSON pointer of the misspelt value
  std::string value;
  std::string path;     ///< expected diagnostic path
  std::string message;  ///< expected diagnostic message
};

TEST(ChoicesTest, EverySpellingCompilesToItsEnum) {
  const Program p = Compile(Valid());
  EXPECT_EQ(p.gates()[0].mode, GateMode::kZero);
  EXPECT_EQ(p.encoders()[0].type, EncoderType::kRelation);
  EXPECT_EQ(p.encoders()[0].pool, Pool::kMax);
  EXPECT_EQ(p.aux()[0].loss, AuxLoss::kMse);
  EXPECT_EQ(p.codecs()[0].codec, Codec::kFrame);
  EXPECT_EQ(p.codecs()[0].at, CodecAt::kStep);
  EXPECT_EQ(p.codecs()[1].codec, Codec::kNative) << "grip, not named: native";
  EXPECT_EQ(p.codecs()[1].at, CodecAt::kChunk);
  EXPECT_EQ(p.augment()[0].type, AugmentType::kTranslate);

  // The other spellings, one program each.
  json j = Valid();
  j["gates"][0]["mode"] = "scale";
  j["gates"][0]["factor"] = 0.5;
  j["encoders"][0]["pool"] = "mean";
  j["aux"][0]["loss"] = "l1";
  j["action"]["move"] = {{"codec", "target"}, {"frame", "H"}, {"origin", "hand_pos"}, {"scale", 0.01}, {"at", "chunk"}};
  Program q = Compile(j);
  EXPECT_EQ(q.gates()[0].mode, GateMode::kScale);
  EXPECT_EQ(q.encoders()[0].pool, Pool::kMean);
  EXPECT_EQ(q.aux()[0].loss, AuxLoss::kL1);
  EXPECT_EQ(q.codecs()[0].codec, Codec::kTarget);
  EXPECT_EQ(q.codecs()[0].at, CodecAt::kChunk);

  j["encoders"][0] = {{"name", "e"}, {"type", "mlp"}, {"inputs", {"a", "b"}}, {"out", 8}};
  j["aux"][0]["loss"] = "bce";
  j["aux"][0]["target"] = "step(gripper_aperture - 0.5)";
  j["action"]["move"] = {{"codec", "residual"}, {"base", "handle_pos - hand_pos"}, {"gain", 1}};
  j.erase("augment");
  q = Compile(j);
  EXPECT_EQ(q.encoders()[0].type, EncoderType::kMlp);
  EXPECT_EQ(q.encoders()[0].pool, Pool::kNone);
  EXPECT_EQ(q.aux()[0].loss, AuxLoss::kBce);
  EXPECT_EQ(q.codecs()[0].codec, Codec::kResidual);

  j["encoders"][0] = {{"name", "e"}, {"type", "relation"}, {"set", {"a", "b"}}, {"out", 8}, {"pool", "attention"}};
  EXPECT_EQ(Compile(j).encoders()[0].pool, Pool::kAttention);
}

TEST(ChoicesTest, EnumsWriteTheProgramsSpelling) {
  EXPECT_EQ(json(GateMode::kZero), "zero");
  EXPECT_EQ(json(GateMode::kScale), "scale");
  EXPECT_EQ(json(EncoderType::kMlp), "mlp");
  EXPECT_EQ(json(EncoderType::kRelation), "relation");
  EXPECT_EQ(json(Pool::kNone), "") << "an mlp encoder has no pool";
  EXPECT_EQ(json(Pool::kMax), "max");
  EXPECT_EQ(json(Pool::kMean), "mean");
  EXPECT_EQ(json(Pool::kAttention), "attention");
  EXPECT_EQ(json(AuxLoss::kMse), "mse");
  EXPECT_EQ(json(AuxLoss::kL1), "l1");
  EXPECT_EQ(json(AuxLoss::kBce), "bce");
  EXPECT_EQ(json(Codec::kNative), "native");
  EXPECT_EQ(json(Codec::kFrame), "frame");
  EXPECT_EQ(json(Codec::kTarget), "target");
  EXPECT_EQ(json(Codec::kResidual), "residual");
  EXPECT_EQ(json(CodecAt::kChunk), "chunk");
  EXPECT_EQ(json(CodecAt::kStep), "step");
  EXPECT_EQ(json(AugmentType::kTranslate), "translate");
  EXPECT_STREQ(Name(Codec::kResidual), "residual");
  // In a spec's JSON (DESCRIBE.json) the enum is the string, not a number.
  const json spec = {{"codec", Codec::kTarget}, {"at", CodecAt::kStep}};
  EXPECT_EQ(spec.dump(), R"({"at":"step","codec":"target"})");
}

TEST(ChoicesTest, MisspellingsAreRefusedWithPathValueRuleAndTheKnownSpellings) {
  const std::vector<Misspelling> cases = {
      {"/gates/0/mode", "half", "/gates/0", "gate mode 'half' is unknown (zero, scale)"},
      {"/encoders/0/type", "cnn", "/encoders/0", "encoder type 'cnn' is unknown (mlp, relation)"},
      {"/encoders/0/pool", "sum", "/encoders/0", "pool 'sum' is unknown (max, mean, attention)"},
      {"/aux/0/loss", "huber", "/aux/0", "loss 'huber' is unknown (mse, l1, bce)"},
      {"/action/move/codec", "polar", "/action/move", "codec 'polar' is unknown (native, frame, target, residual)"},
      {"/action/move/at", "call", "/action/move", "\"at\" must be \"chunk\" or \"step\", got 'call'"},
      {"/augment/0/type", "rotate", "/augment/0", "augmentation type 'rotate' is unknown (translate)"},
  };
  for (const auto& c : cases) {
    json j = Valid();
    j[json::json_pointer(c.pointer)] = c.value;
    std::vector<Diagnostic> d;
    try {
      Compile(j);
    } catch (const ProgramError& e) {
      d = e.diagnostics();
    }
    // The first diagnostic is the misspelling's (a refused encoder also leaves the aux
    // head without its encoder: a second one).
    ASSERT_FALSE(d.empty()) << c.pointer << " compiled";
    EXPECT_EQ(d[0].program, "drawer-open.choices") << c.pointer;
    EXPECT_EQ(d[0].path, c.path) << c.pointer;
    EXPECT_EQ(d[0].rule, "type") << c.pointer;
    // The value is the enclosing object's JSON, cut to 120 bytes.
    EXPECT_EQ(d[0].value, j[json::json_pointer(c.path)].dump().substr(0, 120)) << c.pointer;
    EXPECT_EQ(d[0].message, c.message) << c.pointer;
  }
}

}  // namespace
}  // namespace appl::prior
