// The Exp. 1 runner end to end with a tiny recipe: the demonstrations are recorded by the
// run, one condition is designed, trained, dev- and test-evaluated; a rerun finds it done,
// a lost condition.json is rebuilt from the caches without training, a run with another
// configuration in the same directory is refused; bad options are refused.
#include "appl/eval/exp1.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/eval/exp1_report.h"
#include "appl/test_config.h"
#include "appl/testing/agent_fixtures.h"

namespace appl::eval {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

Exp1ReportOptions Resamples(int n) {
  Exp1ReportOptions o;
  o.resamples = n;
  return o;
}

using appl::testing::TinyRecipe;

class Exp1Test : public ::testing::Test {
 protected:
  void SetUp() override {
    out_ = fs::temp_directory_path() / ("appl_exp1_" + std::to_string(::getpid()));
    fs::remove_all(out_);
    SetLogLevel(LogLevel::kWarn);
  }
  void TearDown() override { fs::remove_all(out_); }
  Exp1Options Options() const {
    Exp1Options o;
    o.tasks = {"drawer-open"};
    o.ns = {2};
    o.recipe = TinyRecipe();
    o.out = out_;
    o.record_demos = 2;
    o.priors = fs::path(APPL_SOURCE_DIR) / "priors";
    o.threads = 1;
    o.dev_layouts_per_cell = 1;
    o.test_layouts_per_cell = 1;
    o.progress = false;
    return o;
  }
  fs::path out_;
};

TEST_F(Exp1Test, RunsResumesAndReports) {
  const Exp1Summary s = RunExp1(Options());
  ASSERT_TRUE(s.failures.empty()) << s.failures.front();
  ASSERT_EQ(s.conditions.size(), 1u);
  EXPECT_FALSE(s.conditions[0].cached);
  EXPECT_TRUE(fs::is_regular_file(out_ / "demos" / "drawer-open.h5")) << "recorded: --demos had none";
  const json c = json::parse(ReadFile(ConditionDir(out_, "drawer-open", 2) / "condition.json"));
  EXPECT_EQ(c.at("task"), "drawer-open");
  EXPECT_EQ(c.at("systems").at("q1"), "A1");
  int trained = 0;
  for (const char* id : {"B0", "B1", "A1", "A2", "A3", "A4"}) {
    const json& m = c.at("models").at(id);
    if (!m.at("valid").get<bool>()) continue;
    ++trained;
    EXPECT_EQ(m.at("test").at("episodes").size(), 8u) << id << ": one test state per cell";
    EXPECT_EQ(m.at("dev").size(), 8u) << id << ": every dev cell";
    EXPECT_TRUE(fs::exists(out_ / m.at("package").get<std::string>() / "manifest.json")) << id;
  }
  EXPECT_GE(trained, 5) << "B0, B1 and at least three candidates are trained";
  EXPECT_EQ(c.at("work").at("trainings").get<int>(), trained);
  EXPECT_EQ(c.at("work").at("test_evaluations").get<int>(), trained);
  const json& q4 = c.at("systems").at("q4");
  ASSERT_TRUE(q4.is_string()) << "the embedded designer's candidates compile, so q4 exists";

  // A rerun: done, nothing trained or evaluated.
  const Exp1Summary again = RunExp1(Options());
  ASSERT_EQ(again.conditions.size(), 1u);
  EXPECT_TRUE(again.conditions[0].cached);

  // condition.json lost: the session runs again, every model comes from the cache.
  fs::remove(ConditionDir(out_, "drawer-open", 2) / "condition.json");
  const Exp1Summary rebuilt = RunExp1(Options());
  ASSERT_EQ(rebuilt.conditions.size(), 1u);
  const json& r = rebuilt.conditions[0].record;
  EXPECT_EQ(r.at("work").at("trainings").get<int>(), 0);
  EXPECT_EQ(r.at("work").at("test_evaluations").get<int>(), 0);
  EXPECT_EQ(r.at("systems"), c.at("systems"));
  for (const char* id : {"B0", "B1", "A1", "A2", "A3", "A4"})
    EXPECT_EQ(r.at("models").at(id).value("test", json(nullptr)), c.at("models").at(id).value("test", json(nullptr)))
        << id;

  const Exp1Report report = WriteExp1Report(out_, Resamples(200));
  EXPECT_TRUE(fs::is_regular_file(out_ / "tables" / "main.md"));
  EXPECT_EQ(report.results.at("conditions").size(), 1u);

  // Another seed in the same directory is a different experiment.
  Exp1Options other = Options();
  other.seed = 9;
  try {
    RunExp1(other);
    FAIL() << "a run with another seed must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("seed"), std::string::npos) << e.what();
  }
}

TEST_F(Exp1Test, RefusesBadOptions) {
  EXPECT_THROW(ParseExp1Ns("2,3"), Error);
  EXPECT_THROW(ParseExp1Ns("2,2"), Error);
  EXPECT_THROW(ParseExp1Ns(""), Error);
  EXPECT_EQ(ParseExp1Ns("5,2"), (std::vector<int>{2, 5}));
  EXPECT_THROW(ParseExp1Tasks("drawer-open,nope"), Error);
  EXPECT_THROW(ParseExp1Tasks("drawer-open,drawer-open"), Error);
  EXPECT_THROW(ParseExp1Tasks("drawer-exchange"), Error) << "long-horizon tasks are not Exp. 1 tasks";
  EXPECT_THROW(FindExp1Preset("fast"), Error);
  Exp1Options o = Options();
  o.priors = out_ / "no-priors";
  EXPECT_THROW(RunExp1(o), Error);
  o = Options();
  o.jobs = 0;
  EXPECT_THROW(RunExp1(o), Error);
  EXPECT_FALSE(fs::exists(out_ / "config.json")) << "bad options write nothing";
}

}  // namespace
}  // namespace appl::eval
