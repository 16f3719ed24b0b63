// The prior programs shipped in priors/: B0 and B1 for every single-skill task pass the
// interface check on expert demonstrations, and every example program compiles, passes
// the check, trains (a few updates of a small network) and acts through its decoder.
#include <gtest/gtest.h>

#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/core/rng.h"
#include "appl/data/demos.h"
#include "appl/policy/policy.h"
#include "appl/policy/prior_check.h"
#include "appl/policy/rollout.h"
#include "appl/policy/trainer.h"
#include "appl/prior/describe.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/tasks/panda/task.h"
#include "appl/test_config.h"
#include "appl/testing/tiny_recipe.h"

namespace appl {
namespace {
namespace fs = std::filesystem;

const fs::path kPriors = fs::path(APPL_SOURCE_DIR) / "priors";

// Three expert demonstrations of a task, written once per test run.
const fs::path& Demos(const std::string& task_name) {
  static std::map<std::string, fs::path> files;
  auto it = files.find(task_name);
  if (it != files.end()) return it->second;
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(task_name);
  std::vector<tasks::EpisodeRecord> eps;
  for (int i = 0; i < 3; ++i) {
    tasks::SingleSkillEnv env(task, task.Layouts("demo")[i]);
    auto expert = task.MakeExpert();
    eps.push_back(tasks::RunEpisode(env, *expert, tasks::DemoRecording()));
  }
  const fs::path path = fs::temp_directory_path() / ("appl_prior_programs_" + task_name + ".h5");
  data::WriteDemos(path, task, eps, "prior_programs_test");
  return files[task_name] = path;
}

prior::Program Load(const fs::path& file, const policy::TrainingSet& set) {
  return prior::Program::Compile(nlohmann::json::parse(ReadFile(file)), set.schema, set.action_schema,
                                 file.filename().string());
}

void ExpectPasses(const policy::InterfaceReport& r) {
  EXPECT_TRUE(r.ok()) << r.ToTable();
  EXPECT_LT(r.roundtrip_error, 1e-5);
}

class BaselineTest : public ::testing::TestWithParam<std::string> {};

TEST_P(BaselineTest, B0AndB1PassTheInterfaceCheck) {
  const std::string task = GetParam();
  const policy::TrainingSet set = policy::LoadTrainingSet(Demos(task), 3);
  const policy::Recipe recipe = policy::Recipe::Preset("quick");
  const prior::Program b0 = Load(kPriors / task / "B0.json", set);
  // The shipped B0 is exactly the default program appl train uses without --prior.
  EXPECT_EQ(b0.json(), prior::StateHistoryProgram(task, recipe.n_obs_steps));
  ExpectPasses(policy::CheckInterface(b0, set, recipe));
  const prior::Program b1 = Load(kPriors / task / "B1.json", set);
  ASSERT_EQ(b1.encoders().size(), 1u);
  EXPECT_EQ(b1.encoders()[0].inputs.size(), 3u) << "three relation vectors";
  EXPECT_EQ(b1.cond_dim(), b0.cond_dim() + b1.encoders()[0].out);
  const policy::InterfaceReport r = policy::CheckInterface(b1, set, recipe);
  ExpectPasses(r);
  bool saw_encoder = false;
  for (const auto& item : r.items) saw_encoder = saw_encoder || item.name == "gradient:encoder:relations";
  EXPECT_TRUE(saw_encoder);
  // B1's relation vectors are translation-invariant, the raw state is not.
  const auto inv = prior::MeasureInvariances(b1, policy::ToTrajectories(set, b1));
  ASSERT_EQ(inv[0].name, "translate-scene");
  EXPECT_EQ(inv[0].inputs_changed, (std::vector<std::string>{"obs_1_back", "obs_now"}));
  EXPECT_TRUE(inv[0].actions_invariant());
}

INSTANTIATE_TEST_SUITE_P(Tasks, BaselineTest, ::testing::ValuesIn(tasks::TaskNames(tasks::Suite::kSingleSkill)),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

std::vector<std::string> ExampleFiles() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(kPriors / "examples"))
    if (e.path().extension() == ".json") out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

class ExampleTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ExampleTest, CompilesChecksTrainsAndActs) {
  const fs::path file = kPriors / "examples" / GetParam();
  const std::string task_name = GetParam().substr(0, GetParam().find('.'));
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask(task_name);
  const policy::TrainingSet set = policy::LoadTrainingSet(Demos(task_name), 3);
  const policy::Recipe recipe = testing::TinyRecipe();
  const prior::Program program = Load(file, set);
  ExpectPasses(policy::CheckInterface(program, set, recipe));

  policy::TrainOptions opt;
  opt.out_dir = fs::temp_directory_path() / ("appl_prior_example_" + program.id());
  fs::remove_all(opt.out_dir);
  opt.threads = 1;
  opt.progress = false;
  ASSERT_TRUE(policy::Train(set, program, recipe, opt).complete);
  const policy::Policy policy = policy::Policy::Load(opt.out_dir);
  EXPECT_EQ(policy.manifest().prior_id, program.id());
  EXPECT_FALSE(policy.program().needs_fit()) << "fitted gains are stored in prior.json";
  const std::string md = ReadFile(opt.out_dir / "PRIOR.md");
  EXPECT_NE(md.find("# Prior `" + program.id() + "`"), std::string::npos);
  // Acting: a short episode through the program's decoder.
  policy::RolloutOptions ro;
  ro.seed = 1;
  const auto outcome = policy::RolloutLayouts(policy, task, {task.Layouts("dev")[0]}, ro);
  ASSERT_EQ(outcome.size(), 1u);
  EXPECT_GT(outcome[0].steps, 0);
  EXPECT_EQ(outcome[0].warnings, 0);
}

INSTANTIATE_TEST_SUITE_P(Examples, ExampleTest, ::testing::ValuesIn(ExampleFiles()), [](const auto& info) {
  std::string n = info.param.substr(0, info.param.size() - 5);
  for (char& c : n)
    if (c == '-' || c == '.') c = '_';
  return n;
});

// A world-point action (the Panda's TCP target) moves with a translated scene: the
// augmentation translates its labels with the observations, so a target codec in a frame
// that moves with the scene gives the same z (the compiler's invariance analysis and
// what training does agree).
TEST(AugmentationTest, PointActionsTranslateWithTheScene) {
  const auto& task = tasks::panda::FindLongHorizonTask("drawer-exchange");
  policy::TrainingSet set;
  set.task = task.info().name;
  set.schema = task.info().schema;
  set.action_schema = tasks::panda::PandaActionSchema();
  set.obs_dim = set.schema.dim();
  set.action_dim = set.action_schema.dim();
  set.source = "synthetic";
  Rng rng(7);
  for (int e = 0; e < 3; ++e) {
    policy::Episode ep;
    ep.length = 30;
    for (int i = 0; i < ep.length * set.obs_dim; ++i) ep.obs.push_back(static_cast<float>(rng.Uniform(-0.5, 0.5)));
    for (int i = 0; i < ep.length * set.action_dim; ++i) ep.actions.push_back(static_cast<float>(rng.Uniform(-0.5, 0.5)));
    set.episodes.push_back(std::move(ep));
    set.demo_indices.push_back(e);
  }
  policy::HashTrainingSet(set);
  const nlohmann::json j = {
      {"id", "drawer-exchange.augment"},
      {"task", "drawer-exchange"},
      {"summary", "reach the red block, translation-augmented"},
      {"frames", {{"R", {{"type", "point"}, {"origin", "red_pos"}}}}},
      {"inputs", {{{"name", "rel"}, {"expr", "red_pos - tcp_pos"}}}},
      {"action", {{"tcp_pos", {{"codec", "target"}, {"frame", "R"}}}}},
      {"augment", {{{"type", "translate"}, {"range", {0.03, 0.03, 0.0}}}}}};
  const prior::Program program = prior::Program::Compile(j, set.schema, set.action_schema, "test");
  ASSERT_EQ(program.augment().size(), 1u);
  EXPECT_EQ(program.augment()[0].action_fields, std::vector<std::string>{"tcp_pos"});
  policy::Recipe recipe = policy::Recipe::Preset("quick");
  recipe.network.down_dims = {16, 32};
  recipe.network.step_embed_dim = 16;
  const policy::InterfaceReport r = policy::CheckInterface(program, set, recipe);
  bool found = false;
  for (const auto& item : r.items) {
    if (item.name != "augment:0") continue;
    found = true;
    EXPECT_TRUE(item.ok) << item.detail;
  }
  EXPECT_TRUE(found) << r.ToTable();
}

}  // namespace
}  // namespace appl
