// Condition records: a version-1 record is read by re-deriving q3 and q4 under the current
// selection rule from the inputs it recorded (the committed quick run's drawer-open N=2 q4
// moves from A4 to A1), a current record reads back to the same JSON, bad records are
// refused naming the field.
#include "appl/eval/exp1_condition.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/test_config.h"
#include "appl/testing/expect_throws.h"

namespace appl::eval {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

json Candidate(const std::string& id, double c, double e, double latency, int64_t parameters) {
  return {{"id", id}, {"valid", true}, {"eligible", true}, {"score", 0.5 * (c + e)}, {"dev_c", c}, {"dev_e", e},
          {"latency_ms", latency}, {"parameters", parameters}};
}

// A version-1 record as the runner wrote it before the latency tolerance (rule 1: the
// exact comparison chose A4, 6.84 ms against A1's 8.41 ms).
json VersionOneRecord() {
  const json q3_rule = {{"selected", "A1"},
                        {"decided_by", "score"},
                        {"candidates",
                         {Candidate("A1", 1.0, 1.0, 8.409661, 1139236), Candidate("A2", 1.0, 0.25, 6.76938, 1139236),
                          Candidate("A3", 1.0, 0.65, 8.392047, 1156197)}}};
  json q4_rule = q3_rule;
  q4_rule["selected"] = "A4";
  q4_rule["decided_by"] = "latency";
  q4_rule["candidates"].push_back(Candidate("A4", 1.0, 1.0, 6.844481, 1149988));
  json eps = json::array();
  for (const char* cell : {"LL", "HH", "LH", "HL", "ELL", "ELH", "EHL", "EHH"})
    eps.push_back({{"index", 0}, {"cell", cell}, {"seed", 7}, {"success", true}, {"success_step", 3}, {"steps", 4},
                   {"warnings", 0}});
  json models = json::object();
  for (const char* id : {"B0", "B1", "A1", "A2", "A3", "A4"})
    models[id] = {{"id", id}, {"family", id[0] == 'B' ? json("baseline") : json(nullptr)}, {"title", ""},
                  {"valid", true}, {"test", {{"key", "k"}, {"cells", json::object()}, {"episodes", eps}}}};
  return {{"format", "appl-exp1-condition"},
          {"version", 1},
          {"task", "drawer-open"},
          {"n", 2},
          {"systems", {{"B0", "B0"}, {"B1", "B1"}, {"q1", "A1"}, {"q3", "A1"}, {"q4", "A4"}}},
          {"selections",
           {{"q3", {{"candidate", "A1"}, {"rationale", "the frozen rule's choice (decided by score)"}, {"rule", q3_rule}}},
            {"q4",
             {{"candidate", "A4"}, {"rationale", "the frozen rule's choice (decided by latency)"}, {"rule", q4_rule}}}}},
          {"models", models},
          {"work", {{"seconds", 60.0}, {"trainings", 6}}}};
}

TEST(Exp1ConditionTest, VersionOneSelectionsAreRederivedUnderTheCurrentRule) {
  const Exp1ConditionRecord c = Exp1ConditionRecord::FromJson(VersionOneRecord());
  EXPECT_EQ(c.systems.at("q3"), "A1");
  EXPECT_EQ(c.systems.at("q4"), "A1") << "A1 and A4 tie on score and, within the tolerance, on latency";
  const agent::SelectionRecord& q4 = c.selections.at("q4");
  EXPECT_EQ(q4.candidate, "A1");
  EXPECT_EQ(q4.rule.version, agent::kSelectionRuleVersion);
  EXPECT_EQ(q4.rule.decided_by, "parameters");
  ASSERT_TRUE(q4.previous.has_value());
  EXPECT_EQ(q4.previous->rule_version, 1);
  EXPECT_EQ(q4.previous->candidate, "A4");
  EXPECT_EQ(q4.previous->decided_by, "latency");
  EXPECT_EQ(q4.previous->rationale, "the frozen rule's choice (decided by latency)");
  EXPECT_NE(q4.rationale.find("re-derived"), std::string::npos) << q4.rationale;
  EXPECT_EQ(c.selections.at("q3").rule.decided_by, "score");
  EXPECT_FALSE(c.machine.has_value()) << "version 1 recorded no machine";
  // Written back, it is a version-2 record that reads back unchanged.
  const json v2 = c.ToJson();
  EXPECT_EQ(v2.at("version"), kConditionVersion);
  EXPECT_EQ(v2.at("systems").at("q4"), "A1");
  EXPECT_EQ(Exp1ConditionRecord::FromJson(v2).ToJson(), v2);
}

// The committed quick run (docs/results/exp1-quick) reads in full, and every condition is
// written back as it was read.
TEST(Exp1ConditionTest, TheCommittedRunReadsAndWritesBackUnchanged) {
  const json results = json::parse(ReadFile(fs::path(APPL_SOURCE_DIR) / "docs/results/exp1-quick/results.json"));
  ASSERT_EQ(results.at("conditions").size(), 6u);
  for (const json& j : results.at("conditions")) {
    const Exp1ConditionRecord c = Exp1ConditionRecord::FromJson(j);
    const json back = c.ToJson();
    EXPECT_EQ(Exp1ConditionRecord::FromJson(back).ToJson(), back) << c.task << " N=" << c.n;
    if (j.value("version", 1) == kConditionVersion) EXPECT_EQ(back, j) << c.task << " N=" << c.n;
    // q4 = q3 in every condition of this run once the latency tolerance applies.
    EXPECT_EQ(c.systems.at("q4"), c.systems.at("q3")) << c.task << " N=" << c.n;
    for (const auto& [id, m] : c.models)
      if (m.valid) EXPECT_EQ(m.test.episodes.size(), 100u) << c.task << " N=" << c.n << " " << id;
  }
}

TEST(Exp1ConditionTest, BadRecordsAreRefusedNamingTheField) {
  json j = VersionOneRecord();
  j.erase("systems");
  APPL_EXPECT_THROWS_MESSAGE(Exp1ConditionRecord::FromJson(j), Error, "condition drawer-open N=2/systems: missing");
  j = VersionOneRecord();
  j["version"] = 3;
  APPL_EXPECT_THROWS_MESSAGE(Exp1ConditionRecord::FromJson(j), Error, "version: 3");
  j = VersionOneRecord();
  j["models"]["A2"]["test"]["episodes"][1].erase("success");
  APPL_EXPECT_THROWS_MESSAGE(Exp1ConditionRecord::FromJson(j), Error, "models/A2/test/episodes/1/success: missing");
  j = VersionOneRecord();
  j["selections"]["q4"]["rule"]["candidates"][0].erase("parameters");
  APPL_EXPECT_THROWS_MESSAGE(Exp1ConditionRecord::FromJson(j), Error, "candidates/0/parameters: missing");
  j = VersionOneRecord();
  j["format"] = "appl-exp1-test";
  APPL_EXPECT_THROWS_MESSAGE(Exp1ConditionRecord::FromJson(j), Error, "format");
}

}  // namespace
}  // namespace appl::eval
