// The prior programs shipped in priors/: B0 and B1 for every single-skill task pass the
// interface check on expert demonstrations, and every example program compiles, passes
// the check, trains (a few updates of a small network) and acts through its decoder.
#include <gtest/gtest.h>

#include <filesystem>

#include "appl/core/atomic_file.h"
#include "appl/data/demos.h"
#include "appl/policy/policy.h"
#include "appl/policy/prior_check.h"
#include "appl/policy/rollout.h"
#include "appl/policy/trainer.h"
#include "appl/prior/describe.h"
#include "appl/tasks/env.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"

namespace appl {
namespace {
namespace fs = std::filesystem;

const fs::path kPriors = fs::path(APPL_SOURCE_DIR) / "priors";

// Three expert demonstrations of a task, written once per test run.
const fs::path& Demos(const std::string& task_name) {
  static std::map<std::string, fs::path> files;
  auto it = files.find(task_name);
  if (it != files.end()) return it->second;
  const tasks::Task& task = tasks::FindTask(task_name);
  std::vector<tasks::EpisodeRecord> eps;
  for (int i = 0; i < 3; ++i) {
    tasks::Env env(task, task.Layouts("demo")[i]);
    auto expert = task.MakeExpert();
    eps.push_back(tasks::RunEpisode(env, *expert));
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
  const auto inv = prior::MeasureInvariances(b1, policy::ToTrajectories(set));
  ASSERT_EQ(inv[0].name, "translate-scene");
  EXPECT_EQ(inv[0].inputs_changed, (std::vector<std::string>{"obs_1_back", "obs_now"}));
  EXPECT_TRUE(inv[0].actions_invariant());
}

INSTANTIATE_TEST_SUITE_P(Tasks, BaselineTest, ::testing::ValuesIn(tasks::TaskNames()),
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
  const tasks::Task& task = tasks::FindTask(task_name);
  const policy::TrainingSet set = policy::LoadTrainingSet(Demos(task_name), 3);
  policy::Recipe recipe = policy::Recipe::Preset("quick");
  recipe.network.down_dims = {16, 32};
  recipe.network.step_embed_dim = 16;
  recipe.updates = 10;
  recipe.batch_size = 8;
  recipe.checkpoint_every = 10;
  recipe.log_every = 5;
  recipe.sampling_steps = 4;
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

}  // namespace
}  // namespace appl
