// The segmentation checker: a valid submission passes; each rule, broken on its own in a
// crafted submission, fails with a message naming the field, the value and the rule.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/library/segmentation.h"
#include "appl/tasks/registry.h"

namespace appl::library {
namespace {

using nlohmann::json;

const tasks::TaskSpec& Spec() { return tasks::FindTask("drawer-exchange").spec(); }

SubmissionContext Context() {
  SubmissionContext c;
  c.spec = &Spec();
  c.demos_sha256 = std::string(64, 'a');
  c.demo_steps = {100, 120};
  return c;
}

// Three skills over two demos of 100 and 120 steps, overlapping at both handoffs.
json Valid() {
  Segmentation s;
  s.task = "drawer-exchange";
  s.backend = "test";
  s.demos_sha256 = std::string(64, 'a');
  s.control_hz = 20;
  for (const char* name : {"drawer_open", "red_to_pad", "blue_to_drawer"}) {
    SkillEntry e;
    e.name = name;
    e.description = "does something";
    e.handoff = "hands over";
    e.entry.holds = {"drawer_closed"};
    e.exit.holds = {"drawer_open"};
    e.exit.metrics["drawer_disp"] = {0.28, 0.29};
    e.criterion = {"drawer_open"};
    s.skills.push_back(e);
  }
  s.demos.push_back({0, "demo/00", 100, {{0, 30, 0, 38}, {30, 60, 22, 70}, {60, 100, 52, 100}}});
  s.demos.push_back({1, "demo/01", 120, {{0, 40, 0, 50}, {40, 80, 30, 90}, {80, 120, 70, 120}}});
  return s.ToJson();
}

// The violations of `doc` as "field = value: rule" lines.
std::string Violations(const json& doc) {
  std::string out;
  for (const auto& v : CheckSegmentation(doc, Context())) out += v.ToString() + "\n";
  return out;
}

// Exactly one violation, containing every piece of `expected`.
void ExpectOne(const json& doc, const std::vector<std::string>& expected) {
  const auto v = CheckSegmentation(doc, Context());
  ASSERT_EQ(v.size(), 1u) << Violations(doc);
  for (const auto& e : expected) EXPECT_NE(v[0].ToString().find(e), std::string::npos) << v[0].ToString() << "\nlacks: " << e;
}

TEST(SegmentationCheckTest, AValidSubmissionPasses) {
  EXPECT_EQ(Violations(Valid()), "");
  EXPECT_NO_THROW(RequireValidSegmentation(Valid(), Context(), "s.json"));
}

TEST(SegmentationCheckTest, FormatVersionTaskAndHashAreChecked) {
  json d = Valid();
  d["version"] = 2;
  ExpectOne(d, {"version = 2", "must be 1"});
  d = Valid();
  d["task"] = "buffer-exchange";
  ExpectOne(d, {"task = \"buffer-exchange\"", "must name the demonstrations' task \"drawer-exchange\""});
  d = Valid();
  d["demos_sha256"] = "beef";
  ExpectOne(d, {"demos_sha256 = \"beef\"", "SHA-256 of the demonstration file's bytes"});
  d = Valid();
  d.erase("format");
  ExpectOne(d, {"format = null", "is required (a string)"});
}

TEST(SegmentationCheckTest, NamesMustBeLowerSnakeCaseAndUnique) {
  json d = Valid();
  d["skills"][1]["name"] = "RedToPad";
  d["demos"][0]["ranges"][1]["skill"] = "RedToPad";
  d["demos"][1]["ranges"][1]["skill"] = "RedToPad";
  ExpectOne(d, {"skills[1].name = \"RedToPad\"", "lower_snake_case"});
  d = Valid();
  d["skills"][2]["name"] = "drawer_open";
  for (int i : {0, 1}) d["demos"][i]["ranges"][2]["skill"] = "drawer_open";
  ExpectOne(d, {"skills[2].name = \"drawer_open\"", "must be unique"});
}

TEST(SegmentationCheckTest, SkillTextsAndCuesAreChecked) {
  json d = Valid();
  d["skills"][0]["handoff"] = "";
  ExpectOne(d, {"skills[0].handoff = \"\"", "must not be empty"});
  d = Valid();
  d["skills"][0]["exit"]["holds"] = {"drawer_opened"};
  ExpectOne(d, {"skills[0].exit.holds[0] = \"drawer_opened\"", "must name a predicate of the task"});
  d = Valid();
  d["skills"][1]["exit"]["metrics"]["drawer_disp"] = {0.3, 0.2};
  ExpectOne(d, {"skills[1].exit.metrics.drawer_disp = [0.3,0.2]", "min <= max"});
  d = Valid();
  d["skills"][2].erase("criterion");
  ExpectOne(d, {"skills[2].criterion = null", "is required (an array)"});
}

TEST(SegmentationCheckTest, EveryTrajectoryMustBeCovered) {
  json d = Valid();
  d["demos"].erase(1);
  ExpectOne(d, {"demos = 1", "one entry per demonstration of the file (2): every trajectory covered"});
  d = Valid();
  d["demos"][1]["index"] = 0;
  ExpectOne(d, {"demos[1].index = 0", "must be 1"});
  d = Valid();
  d["demos"][0]["steps"] = 99;
  ExpectOne(d, {"demos[0].steps = 99", "must be the demonstration's length 100"});
  d = Valid();
  d["demos"][0]["ranges"][0]["core"] = {1, 30};
  d["demos"][0]["ranges"][0]["range"] = {1, 38};
  ExpectOne(d, {"demos[0].ranges[0].core = [1,30]", "must start at step 0: every step covered"});
  d = Valid();
  d["demos"][1]["ranges"][2]["core"] = {80, 119};
  d["demos"][1]["ranges"][2]["range"] = {70, 119};
  ExpectOne(d, {"demos[1].ranges[2].core = [80,119]", "must end at the demonstration's last step 120"});
}

TEST(SegmentationCheckTest, EveryDemoMustHaveEverySkillInOrder) {
  json d = Valid();
  d["demos"][0]["ranges"].erase(2);
  ExpectOne(d, {"demos[0].ranges = 2", "one range per skill (3): every demo has every skill"});
  d = Valid();
  d["demos"][1]["ranges"][0]["skill"] = "red_to_pad";
  ExpectOne(d, {"demos[1].ranges[0].skill = \"red_to_pad\"", "must be \"drawer_open\""});
}

TEST(SegmentationCheckTest, RangesMustBeInBoundsOrderedAndContainTheirCores) {
  json d = Valid();
  d["demos"][0]["ranges"][2]["range"] = {52, 101};
  ExpectOne(d, {"demos[0].ranges[2].range = [52,101]", "must lie within [0, 100]"});
  d = Valid();
  d["demos"][0]["ranges"][1]["range"] = {35, 70};
  // 35 > the core's start 30: the range lacks part of its core (and so the overlap).
  const std::string v = Violations(d);
  EXPECT_NE(v.find("demos[0].ranges[1].range = [35,70]: must contain the core [30,60]"), std::string::npos) << v;
  d = Valid();
  d["demos"][0]["ranges"][1]["core"] = {30, 30};
  EXPECT_NE(Violations(d).find("demos[0].ranges[1].core = [30,30]: must be non-empty"), std::string::npos);
  d = Valid();
  d["demos"][0]["ranges"][1]["core"] = {31, 60};
  ExpectOne(d, {"demos[0].ranges[1].core = [31,60]", "must start where demos[0].ranges[0].core ends (30)"});
  d = Valid();
  d["demos"][0]["ranges"][1]["range"] = {22.5, 70};
  ExpectOne(d, {"demos[0].ranges[1].range = [22.5,70]", "two integers"});
}

TEST(SegmentationCheckTest, OverlapMustBePresentAtEveryHandoff) {
  json d = Valid();
  d["demos"][1]["ranges"][0]["range"] = {0, 40};
  ExpectOne(d, {"demos[1].ranges[0].range = [0,40]",
                "must extend past the core's end at the handoff at step 40 from 'drawer_open' to 'red_to_pad' (overlap)"});
  d = Valid();
  d["demos"][0]["ranges"][2]["range"] = {60, 100};
  ExpectOne(d, {"demos[0].ranges[2].range = [60,100]",
                "must start before the core's start at the handoff at step 60 from 'red_to_pad' to 'blue_to_drawer'"});
}

TEST(SegmentationCheckTest, AnOverlapMayNotSwallowANeighbour) {
  json d = Valid();
  d["demos"][0]["ranges"][0]["range"] = {0, 60};
  ExpectOne(d, {"demos[0].ranges[0].range = [0,60]", "must end before the successor's core ends (60)",
                "may not swallow a whole neighbour"});
  d = Valid();
  d["demos"][0]["ranges"][2]["range"] = {30, 100};
  ExpectOne(d, {"demos[0].ranges[2].range = [30,100]", "must start after the predecessor's core starts (30)"});
}

TEST(SegmentationCheckTest, RequireValidListsEveryViolation) {
  json d = Valid();
  d["version"] = 7;
  d["skills"][0]["name"] = "Bad Name";
  try {
    RequireValidSegmentation(d, Context(), "out/segmentation.json");
    FAIL() << "expected appl::Error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("out/segmentation.json: the segmentation breaks"), std::string::npos) << m;
    EXPECT_NE(m.find("version = 7"), std::string::npos) << m;
    EXPECT_NE(m.find("skills[0].name = \"Bad Name\""), std::string::npos) << m;
  }
}

TEST(SegmentationCheckTest, SummaryCountsCoresSupervisedAndSharedSteps) {
  const json s = SummarizeSegmentation(Valid());
  // drawer_open: cores 30 and 40, ranges 38 and 50, shared 8 and 10.
  EXPECT_EQ(s["skills"][0]["core_steps"]["total"], 70);
  EXPECT_EQ(s["skills"][0]["supervised_steps"]["total"], 88);
  EXPECT_EQ(s["skills"][0]["shared_steps"]["total"], 18);
  EXPECT_DOUBLE_EQ(s["skills"][0]["core_steps"]["mean_s"].get<double>(), 1.75);
  // red_to_pad: shared (30-22)+(70-60) = 18 and (40-30)+(90-80) = 20.
  EXPECT_EQ(s["skills"][1]["shared_steps"]["total"], 38);
  // Handoff drawer_open -> red_to_pad: [22, 38) and [30, 50).
  EXPECT_EQ(s["handoffs"][0]["shared_steps"]["min"], 16);
  EXPECT_EQ(s["handoffs"][0]["shared_steps"]["max"], 20);
  EXPECT_EQ(s["handoffs"][0]["shared"], json::parse("[[22, 38], [30, 50]]"));
  EXPECT_NE(SummaryTable(Valid()).find("red_to_pad"), std::string::npos);
}

TEST(SegmentationCheckTest, WriteRefusesAnInvalidSubmissionAndLeavesNoFile) {
  const auto dir = std::filesystem::temp_directory_path() / ("appl_seg_write_" + std::to_string(::getpid()));
  json d = Valid();
  d["demos"][0]["ranges"][0]["range"] = {0, 30};
  EXPECT_THROW(WriteSegmentation(dir / "segmentation.json", d, Context()), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "segmentation.json"));
  WriteSegmentation(dir / "segmentation.json", Valid(), Context());
  const json back = json::parse(ReadFile(dir / "segmentation.json"));
  EXPECT_EQ(back["summary"], SummarizeSegmentation(Valid()));
  EXPECT_EQ(Violations(back), "");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace appl::library
