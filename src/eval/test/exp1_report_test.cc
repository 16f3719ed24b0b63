// The Exp. 1 report over a synthetic run directory: the main table's numbers against
// hand computation, null selections scored 0, the full-grid requirement, the files.
#include "appl/eval/exp1_report.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/eval/exp1.h"

namespace appl::eval {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

Exp1ReportOptions Resamples(int n) {
  Exp1ReportOptions o;
  o.resamples = n;
  return o;
}

// One test state per cell (8 states): success pattern given as 8 bits in cell order
// LL HH LH HL ELL ELH EHL EHH.
json Model(const std::string& id, const std::vector<int>& bits) {
  static const char* cells[] = {"LL", "HH", "LH", "HL", "ELL", "ELH", "EHL", "EHH"};
  json eps = json::array();
  for (int i = 0; i < 8; ++i)
    eps.push_back({{"index", 0}, {"cell", cells[i]}, {"success", bits[i] != 0}, {"steps", 10}, {"success_step", -1}});
  return {{"id", id}, {"valid", true}, {"family", id[0] == 'B' ? "baseline" : "fam-" + id}, {"test", {{"episodes", eps}}}};
}

json Condition(const std::string& task, int n, json q3, json q4) {
  json models = {{"B0", Model("B0", {1, 0, 0, 0, 0, 0, 0, 0})},  // IID .5, C 0, E 0
                 {"B1", Model("B1", {1, 1, 1, 0, 0, 0, 0, 0})},  // IID 1, C .5, E 0
                 {"A1", Model("A1", {1, 1, 1, 1, 1, 0, 0, 0})},  // IID 1, C 1, E .25
                 {"A2", {{"id", "A2"}, {"valid", false}}},
                 {"A3", Model("A3", {1, 1, 1, 1, 1, 1, 1, 1})},
                 {"A4", Model("A4", {1, 1, 1, 1, 1, 1, 0, 0})}};
  return {{"format", "appl-exp1-condition"},
          {"task", task},
          {"n", n},
          {"systems", {{"B0", "B0"}, {"B1", "B1"}, {"q1", "A1"}, {"q3", q3}, {"q4", q4}}},
          {"models", models},
          {"work", {{"seconds", 60.0}, {"trainings", 5}}}};
}

class Exp1ReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    out_ = fs::temp_directory_path() / ("appl_exp1_report_" + std::to_string(::getpid()));
    fs::remove_all(out_);
    const json config = {{"format", "appl-exp1-config"}, {"preset", "quick"}, {"recipe", {{"name", "quick"}}},
                         {"seed", 0},  {"agent", "embedded"}, {"tasks", {"drawer-open", "door-open"}},
                         {"ns", {2, 5}}};
    WriteFileAtomic(out_ / "config.json", config.dump());
  }
  void TearDown() override { fs::remove_all(out_); }
  void Put(const json& c) {
    WriteFileAtomic(ConditionDir(out_, c.at("task"), c.at("n")) / "condition.json", c.dump());
  }
  fs::path out_;
};

TEST_F(Exp1ReportTest, MainTableMatchesHandComputation) {
  Put(Condition("drawer-open", 2, "A3", "A3"));
  Put(Condition("drawer-open", 5, "A1", "A4"));
  Put(Condition("door-open", 2, nullptr, "A4"));  // q3 null: no eligible candidate -> scored 0
  Put(Condition("door-open", 5, "A3", "A3"));
  const Exp1Report r = WriteExp1Report(out_, {2000, 0, 0.95, "appl exp1 --test"});
  const json& main = r.results.at("summary").at("main");
  // B0: IID 0.5, OOD 0 on every condition.
  EXPECT_DOUBLE_EQ(main.at("B0").at("2").at("iid").get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(main.at("B0").at("2").at("ood").get<double>(), 0.0);
  // B1: OOD = (0.5 + 0) / 2.
  EXPECT_DOUBLE_EQ(main.at("B1").at("5").at("ood").get<double>(), 0.25);
  // q1 = A1: OOD (1 + 0.25) / 2.
  EXPECT_DOUBLE_EQ(main.at("q1").at("2").at("ood").get<double>(), 0.625);
  // q3 at N=2: drawer A3 (OOD 1), door null (0) -> macro 0.5; N=5: A1 0.625 and A3 1.
  EXPECT_DOUBLE_EQ(main.at("q3").at("2").at("ood").get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(main.at("q3").at("5").at("ood").get<double>(), 0.8125);
  EXPECT_DOUBLE_EQ(main.at("q3").at("mean_ood").get<double>(), 0.5 * (0.5 + 0.8125));
  EXPECT_DOUBLE_EQ(main.at("q3").at("2").at("iid").get<double>(), 0.5);
  // q4: A4 OOD = (1 + 0.5) / 2 = 0.75.
  EXPECT_DOUBLE_EQ(main.at("q4").at("2").at("ood").get<double>(), 0.5 * (1.0 + 0.75));
  const json& absent = r.results.at("summary").at("absent");
  ASSERT_EQ(absent.size(), 1u);
  EXPECT_EQ(absent[0].at("system"), "q3");
  EXPECT_EQ(absent[0].at("task"), "door-open");
  // Paired differences of identical systems are exactly zero; q4 - B0 is positive.
  const json& d = r.results.at("summary").at("differences");
  EXPECT_GT(d.at("q4 - B0").at("2").at("lo").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(d.at("q4 - q3").at("5").at("estimate").get<double>(), 0.5 * (0.75 + 1.0) - 0.8125);

  for (const char* f : {"results.json", "tables/main.md", "tables/main.csv", "tables/per_task.md",
                        "tables/per_task.csv", "tables/intervals.md", "tables/intervals.csv", "ood_vs_n.svg",
                        "report.md"})
    EXPECT_TRUE(fs::is_regular_file(out_ / f)) << f;
  EXPECT_EQ(r.files.size(), 9u);
  // Markdown: the best mean OOD is bold; the CSV has one row per system.
  EXPECT_NE(r.main_markdown.find("| APPL, best of three (q3) |"), std::string::npos);
  const std::string csv = ReadFile(out_ / "tables/main.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 6);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "system,iid_n2,ood_n2,iid_n5,ood_n5,mean_ood");
  const std::string svg = ReadFile(out_ / "ood_vs_n.svg");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  // 3 panels (2 tasks + macro) x 5 systems, one polyline each.
  size_t paths = 0;
  for (size_t p = svg.find("<path"); p != std::string::npos; p = svg.find("<path", p + 1)) ++paths;
  EXPECT_EQ(paths, 15u);
  const std::string page = ReadFile(out_ / "report.md");
  EXPECT_NE(page.find("appl exp1 --test"), std::string::npos);
  EXPECT_NE(page.find("door-open N=2: q3"), std::string::npos) << "the null selection is listed";
}

TEST_F(Exp1ReportTest, RefusesAnIncompleteGridAndAMissingConfig) {
  Put(Condition("drawer-open", 2, "A3", "A3"));
  Put(Condition("door-open", 5, "A3", "A3"));
  try {
    WriteExp1Report(out_, Resamples(100));
    FAIL() << "an incomplete grid must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("drawer-open N=5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("door-open N=2"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(out_ / "results.json"));
  EXPECT_THROW(WriteExp1Report(out_ / "nothing-here", Resamples(100)), Error);
}

TEST_F(Exp1ReportTest, ModelsTestedOnDifferentStatesAreRefused) {
  json c = Condition("drawer-open", 2, "A3", "A3");
  c["models"]["B1"]["test"]["episodes"][0]["index"] = 7;
  Put(c);
  EXPECT_THROW(WriteExp1Report(out_, Resamples(100)), Error);
}

}  // namespace
}  // namespace appl::eval
