// End to end (label `slow`): a `quick` diffusion policy trained on 5 expert demonstrations
// of drawer-open reaches at least 80% success on the task's IID development states.
#include <gtest/gtest.h>

#include <filesystem>

#include "appl/data/demos.h"
#include "appl/policy/rollout.h"
#include "appl/policy/trainer.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"

namespace appl::policy {
namespace {
namespace fs = std::filesystem;

TEST(DpEndToEndTest, QuickPolicyOnFiveDrawerDemosSolvesIidDevStates) {
  const tasks::SingleSkillTask& task = tasks::FindSingleSkillTask("drawer-open");
  std::vector<tasks::EpisodeRecord> eps;
  for (int i = 0; i < 5; ++i) {
    tasks::SingleSkillEnv env(task, task.Layouts("demo")[i]);
    auto expert = task.MakeExpert();
    eps.push_back(tasks::RunEpisode(env, *expert, tasks::DemoRecording()));
    ASSERT_TRUE(eps.back().success);
  }
  const fs::path root = fs::temp_directory_path() / "appl_dp_end_to_end";
  fs::remove_all(root);
  data::WriteDemos(root / "demos.h5", task, eps, "dp_end_to_end_test");
  TrainOptions o;
  o.out_dir = root / "policy";
  o.threads = 0;
  const TrainSummary s = Train(LoadTrainingSet(root / "demos.h5", 5), Recipe::Preset("quick"), o);
  ASSERT_TRUE(s.complete);
  std::vector<tasks::Layout> iid;
  for (const auto& l : task.Layouts("dev"))
    if (tasks::GroupOf(l.cell) == tasks::Group::kIid) iid.push_back(l);
  ASSERT_EQ(iid.size(), 10u);
  const auto outcomes = RolloutLayouts(Policy::Load(o.out_dir), task, iid);
  int ok = 0;
  for (const auto& r : outcomes) ok += r.success;
  EXPECT_GE(ok, 8) << ok << "/10 IID development states solved";
}

}  // namespace
}  // namespace appl::policy
