// The training evaluator: a tiny recipe trains on D_2 of three recorded drawer-open
// demonstrations and rolls out on one dev layout per cell; results are cached by key.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include <unistd.h>

#include "appl/agent/session.h"
#include "appl/agent/training_evaluator.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/data/demos.h"
#include "appl/policy/package.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/layout.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/agent_fixtures.h"

namespace appl::agent {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kPriors = fs::path(APPL_SOURCE_DIR) / "priors";
const char* kTask = "drawer-open";

// Three expert demonstrations, recorded once per process.
const fs::path& Demos() { return appl::testing::ExpertDemos(kTask, 3); }

using appl::testing::TinyRecipe;

ModelRequest Request(const std::string& id, const std::string& file) {
  const std::string bytes = ReadFile(kPriors / kTask / file);
  return {id, kTask, 2, json::parse(bytes), Sha256Hex(bytes)};
}

size_t Entries(const fs::path& dir) {
  size_t n = 0;
  std::error_code ec;
  if (!fs::exists(dir, ec)) return 0;
  // Entries are directories; the <key>.lock files beside them are not entries.
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_directory() ? 1 : 0;
  return n;
}

class TrainingEvaluatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() /
            (std::string("appl_agent_evaluator_") + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  TrainingEvaluatorOptions Options() const {
    TrainingEvaluatorOptions o;
    o.demos = Demos();
    o.cache_dir = root_ / "cache";
    o.recipe = TinyRecipe();
    o.threads = 1;
    o.rollout_seed = 3;
    o.dev_layouts_per_cell = 1;
    o.latency_calls = 3;
    return o;
  }

  fs::path root_;
};

TEST_F(TrainingEvaluatorTest, TrainsEvaluatesOnDevAndCaches) {
  TrainingEvaluator eval(Options());
  const ModelRequest b0 = Request("B0", "B0.json");
  const DevResult r = eval.EvaluateDev(b0);
  EXPECT_EQ(eval.trainings(), 1);
  EXPECT_EQ(eval.evaluations(), 1);
  ASSERT_EQ(r.cells.size(), tasks::kAllCells.size()) << "one entry per dev cell";
  for (tasks::Cell cell : tasks::kAllCells) {
    const auto it = r.cells.find(std::string(tasks::CellName(cell)));
    ASSERT_NE(it, r.cells.end()) << tasks::CellName(cell);
    EXPECT_EQ(it->second.episodes, 1) << "one layout per cell";
    EXPECT_GE(it->second.successes, 0);
    EXPECT_LE(it->second.successes, it->second.episodes);
  }
  EXPECT_GT(r.latency_ms, 0);
  const fs::path entry = eval.CacheEntry(b0);
  EXPECT_EQ(entry.parent_path(), root_ / "cache");
  EXPECT_EQ(r.parameters, policy::ReadManifest(entry / "package").parameters);
  EXPECT_TRUE(fs::exists(entry / "result.json"));
  EXPECT_TRUE(fs::exists(entry / "request.json"));

  // The same request again: the stored result, no training, no rollouts, no new entry.
  const size_t entries = Entries(root_ / "cache");
  const auto t0 = std::chrono::steady_clock::now();
  TrainingEvaluator again(Options());
  const DevResult r2 = again.EvaluateDev(b0);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(again.trainings(), 0);
  EXPECT_EQ(again.evaluations(), 0);
  EXPECT_EQ(Entries(root_ / "cache"), entries);
  EXPECT_LT(seconds, 1.0);
  EXPECT_EQ(DevResultToJson(r2), DevResultToJson(r));
  EXPECT_EQ(r2.latency_ms, r.latency_ms);

  // A package without a result (an evaluation cut short) is evaluated, not retrained.
  fs::remove(entry / "result.json");
  TrainingEvaluator third(Options());
  const DevResult r3 = third.EvaluateDev(b0);
  EXPECT_EQ(third.trainings(), 0);
  EXPECT_EQ(third.evaluations(), 1);
  EXPECT_EQ(DevResultToJson(r3).at("cells"), DevResultToJson(r).at("cells")) << "rollouts are seeded";
}

TEST_F(TrainingEvaluatorTest, KeyCoversProgramDataRecipeAndSeed) {
  const ModelRequest b0 = Request("B0", "B0.json");
  const policy::Recipe recipe = TinyRecipe();
  const std::string data = "d";
  const std::string k = TrainingCacheKey(kTask, b0.program_sha256, b0.program, data, 2, recipe, 3, 1);
  EXPECT_EQ(k.size(), 64u);
  EXPECT_EQ(k, TrainingCacheKey(kTask, b0.program_sha256, b0.program, data, 2, recipe, 3, 1));
  EXPECT_NE(k, TrainingCacheKey(kTask, std::string(64, '0'), b0.program, data, 2, recipe, 3, 1));
  json other = b0.program;
  other["id"] = "drawer-open.other";
  EXPECT_NE(k, TrainingCacheKey(kTask, b0.program_sha256, other, data, 2, recipe, 3, 1));
  EXPECT_NE(k, TrainingCacheKey(kTask, b0.program_sha256, b0.program, "e", 2, recipe, 3, 1));
  EXPECT_NE(k, TrainingCacheKey(kTask, b0.program_sha256, b0.program, data, 3, recipe, 3, 1));
  policy::Recipe longer = recipe;
  longer.updates = 11;
  EXPECT_NE(k, TrainingCacheKey(kTask, b0.program_sha256, b0.program, data, 2, longer, 3, 1));
  EXPECT_NE(k, TrainingCacheKey(kTask, b0.program_sha256, b0.program, data, 2, recipe, 4, 1));
  EXPECT_NE(k, TrainingCacheKey(kTask, b0.program_sha256, b0.program, data, 2, recipe, 3, 0));

  // Through the evaluator: another program hash is another cache entry; so is another N.
  TrainingEvaluator eval(Options());
  ModelRequest renamed = b0;
  renamed.program_sha256 = std::string(64, 'a');
  EXPECT_NE(eval.CacheEntry(b0), eval.CacheEntry(renamed));
  ModelRequest n3 = b0;
  n3.n = 3;
  EXPECT_NE(eval.CacheEntry(b0), eval.CacheEntry(n3));
  EXPECT_EQ(Entries(root_ / "cache"), 0u) << "computing a key trains nothing";
}

TEST_F(TrainingEvaluatorTest, RefusesBadRequests) {
  TrainingEvaluator eval(Options());
  ModelRequest r = Request("B0", "B0.json");
  for (const auto& name : tasks::TaskNames(tasks::Suite::kSingleSkill))
    if (name != kTask) r.task = name;
  ASSERT_NE(r.task, kTask);
  EXPECT_THROW(eval.EvaluateDev(r), Error) << "the demo file holds drawer-open";
  r = Request("B0", "B0.json");
  r.n = 4;
  EXPECT_THROW(eval.EvaluateDev(r), Error) << "the file holds three demonstrations";
  r = Request("B0", "B0.json");
  r.program_sha256.clear();
  EXPECT_THROW(eval.EvaluateDev(r), Error);
  TrainingEvaluatorOptions o = Options();
  o.dev_layouts_per_cell = -1;
  EXPECT_THROW(TrainingEvaluator{o}, Error);
  EXPECT_EQ(eval.trainings(), 0);
}

// The evaluator behind a real design session: get_dev_feedback trains B0, B1 and A1 and
// reports every dev cell; a second session over the same cache trains nothing.
TEST_F(TrainingEvaluatorTest, DrivesADesignSessionsFeedback) {
  std::vector<std::string> fields;
  for (const auto& f : tasks::FindSingleSkillTask(kTask).info().schema.fields()) fields.push_back(f.name);
  const json design = {{"title", "relations"},
                       {"coverage_gap", "world coordinates of the hand do not transfer"},
                       {"reusable_regularity", "the approach is regular relative to the handle"},
                       {"dependencies_preserved", {"hand to handle"}},
                       {"evidence_refs", {"bundle:statistics"}},
                       {"expected_failure_signature", "misses the handle"},
                       {"required_runtime_fields", fields},
                       {"training_only_targets", json::array()},
                       {"parents", json::array()},
                       {"change_summary", "initial proposal"}};
  json a1 = json::parse(ReadFile(kPriors / kTask / "B1.json"));
  a1["id"] = std::string(kTask) + ".A1";

  auto run_session = [&](const std::string& sub, TrainingEvaluator& eval) {
    SessionOptions o;
    o.task = kTask;
    o.n = 2;
    o.demos = Demos();
    o.priors = kPriors;
    o.out_dir = root_ / sub;
    o.evaluator = &eval;
    o.designer = "test";
    DesignSession s(o);
    auto ok = [&](const std::string& tool, const json& args) {
      const ToolResult r = s.Call(tool, args);
      EXPECT_TRUE(r.ok) << tool << ": " << r.error.ToString();
      return r.value;
    };
    ok("read_bundle", json::object());
    ok("write_candidate", {{"candidate", "A1"}, {"prior", a1}, {"design", design}});
    ok("check_candidate", {{"candidate", "A1"}});
    ok("submit", {{"candidate", "A1"}});
    ok("submit_invalid", {{"candidate", "A2"}, {"reason", "time"}});
    ok("submit_invalid", {{"candidate", "A3"}, {"reason", "time"}});
    return ok("get_dev_feedback", json::object());
  };

  TrainingEvaluator eval(Options());
  const json fb = run_session("s1", eval);
  ASSERT_EQ(fb.at("models").size(), 5u) << fb.dump().substr(0, 400);
  EXPECT_EQ(eval.trainings(), 3) << "B0, B1 and A1; the invalid A2 and A3 are never trained";
  for (int k = 0; k < 3; ++k) {
    const json& m = fb.at("models")[k];
    EXPECT_EQ(m.at("valid"), true);
    EXPECT_EQ(m.at("cells").size(), tasks::kAllCells.size());
    EXPECT_GT(m.at("latency_ms").get<double>(), 0);
    EXPECT_GT(m.at("parameters").get<int64_t>(), 0);
  }
  EXPECT_EQ(Entries(root_ / "cache"), 3u);

  TrainingEvaluator cached(Options());
  const json fb2 = run_session("s2", cached);
  EXPECT_EQ(cached.trainings(), 0);
  EXPECT_EQ(cached.evaluations(), 0);
  EXPECT_EQ(fb2.at("models"), fb.at("models")) << "the same programs, data and recipe: the cached results";
}

}  // namespace
}  // namespace appl::agent
