// The embedded prior designer on planner demonstrations of two tasks, segmented by the
// embedded segmenter: what it reads from a skill's segments (its object and destination)
// and the three programs it writes, each compiled and through the interface check.
#include <gtest/gtest.h>

#include <set>

#include "appl/core/error.h"
#include "appl/library/prior_design.h"
#include "appl/library/segmenter.h"
#include "appl/library/skill_data.h"
#include "appl/prior/program.h"
#include "recorded.h"

namespace appl::library {
namespace {

using nlohmann::json;

struct Skill {
  json entry;
  policy::TrainingSet set;
};

std::vector<Skill> Skills(const std::string& task) {
  const auto& demos = testing::RecordedDemos(task, 3);
  const json seg = SegmentDemoFile(demos.string(), task).ToJson();
  const data::DemoReader reader(demos);
  std::vector<Skill> out;
  for (const auto& s : seg.at("skills")) out.push_back({s, SkillTrainingSet(reader, seg, s.at("name"), {1, -1})});
  return out;
}

policy::Recipe Small() {
  policy::Recipe r = policy::Recipe::Preset("exp2-quick");
  r.network.down_dims = {16, 32};
  r.network.step_embed_dim = 16;
  return r;
}

TEST(PriorDesignTest, ReadsEachSkillsObjectAndDestinationFromItsSegments) {
  const auto skills = Skills("drawer-exchange");
  ASSERT_EQ(skills.size(), 3u);
  // drawer_open pulls the handle (nothing rests anywhere); the blocks end on their goals.
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"handle_pos", ""}, {"red_pos", "pad_pos"}, {"blue_pos", "drawer_tray_pos"}};
  for (size_t k = 0; k < skills.size(); ++k) {
    const SkillAnatomy a = ReadAnatomy(skills[k].entry, skills[k].set);
    EXPECT_EQ(a.tcp, "tcp_pos");
    EXPECT_EQ(a.object, expected[k].first) << skills[k].entry.at("name");
    EXPECT_EQ(a.destination, expected[k].second) << skills[k].entry.at("name");
    if (!a.destination.empty()) {
      EXPECT_LT(a.destination_distance, 0.03);
    }
  }
  // Without a grasped name the object is the world point that moves most.
  json anonymous = skills[1].entry;
  anonymous["grasped"] = "";
  EXPECT_EQ(ReadAnatomy(anonymous, skills[1].set).object, "red_pos");
}

TEST(PriorDesignTest, WritesThreeFamiliesThatCompileAndPassTheInterfaceCheck) {
  for (const std::string task : {"drawer-exchange", "buffer-exchange"}) {
    for (const auto& s : Skills(task)) {
      const std::string name = s.entry.at("name");
      const auto priors = DesignSkillPriors(task, s.entry, s.set, Small());
      ASSERT_EQ(priors.size(), 3u) << name;
      std::set<std::string> families;
      for (size_t i = 0; i < priors.size(); ++i) {
        const auto& d = priors[i];
        EXPECT_EQ(d.id, "A" + std::to_string(i + 1));
        families.insert(d.family);
        EXPECT_FALSE(d.rationale.empty());
        const std::string id = d.program.at("id");
        EXPECT_EQ(id.rfind(task + "." + name + "." + d.id + "-", 0), 0u) << id;
        const prior::Program p = prior::Program::Compile(d.program, s.set.schema, s.set.action_schema, id);
        EXPECT_EQ(p.id(), id);
        // every family places the TCP target in a frame (never world coordinates)
        EXPECT_EQ(d.program.at("action").at("tcp_pos").at("codec"), "frame") << id;
      }
      EXPECT_EQ(families.size(), 3u) << name;
      // A2 translates the scene, and the compiler found the TCP target moving with it.
      const prior::Program a2 = prior::Program::Compile(priors[1].program, s.set.schema, s.set.action_schema, "a2");
      ASSERT_EQ(a2.augment().size(), 1u);
      EXPECT_EQ(a2.augment()[0].action_fields, std::vector<std::string>{"tcp_pos"});
    }
  }
}

TEST(PriorDesignTest, ObjectCentredFamiliesTakeTheGraspedBlockAsAnArgument) {
  // drawer-exchange: red_to_pad grasps red, blue_to_drawer blue; both blocks have a pose,
  // so A2 and A3 read the block through the argument `object` (trained on the grasped one)
  // and A1 keeps the demonstrated block.  drawer_open grasps the handle, a point: no argument.
  for (const auto& s : Skills("drawer-exchange")) {
    const std::string name = s.entry.at("name");
    const auto priors = DesignSkillPriors("drawer-exchange", s.entry, s.set, Small());
    EXPECT_FALSE(priors[0].program.contains("args")) << name;
    for (size_t i = 1; i < priors.size(); ++i) {
      const json& p = priors[i].program;
      if (name == "drawer_open") {
        EXPECT_FALSE(p.contains("args")) << p.at("id");
        continue;
      }
      const std::string grasped = s.entry.at("grasped");
      const std::string other = grasped == "red" ? "blue" : "red";
      ASSERT_TRUE(p.contains("args")) << p.at("id");
      EXPECT_EQ(p.at("args").at("object").at("one_of"), json({grasped, other})) << p.at("id");
      EXPECT_EQ(p.at("args").at("object").at("default"), grasped);
      const prior::Program prog = prior::Program::Compile(p, s.set.schema, s.set.action_schema, "a");
      for (const auto& f : prog.fields_read()) EXPECT_EQ(f.rfind(grasped + "_", 0), std::string::npos) << f;
      EXPECT_EQ(prog.TrainingArgs(s.set.episodes[0].roles), json({{"object", grasped}}));
      EXPECT_EQ(prog.ArgsSchema().at("properties").at("object").at("enum"), json({grasped, other}));
    }
  }
}

TEST(PriorDesignTest, RefusesASkillWithoutAnObject) {
  auto skills = Skills("drawer-exchange");
  json entry = skills[0].entry;
  entry["grasped"] = "";
  policy::TrainingSet still = skills[0].set;
  for (auto& e : still.episodes)  // every row the first one: nothing moves
    for (int t = 1; t < e.length; ++t)
      std::copy(e.obs.begin(), e.obs.begin() + still.obs_dim, e.obs.begin() + static_cast<size_t>(t) * still.obs_dim);
  EXPECT_THROW(
      {
        try {
          ReadAnatomy(entry, still);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("no world point moves in skill 'drawer_open'"), std::string::npos)
              << e.what();
          throw;
        }
      },
      Error);
}

}  // namespace
}  // namespace appl::library
