// The scripted experts must solve the states policies are later judged on: at least 98%
// of the 200 fresh states of each group (iid, c, e) and at least 95% of the test states
// of each group, with no simulator warnings.  One test per task and split.
#include <gtest/gtest.h>

#include <thread>

#include "appl/tasks/evaluate.h"
#include "appl/tasks/registry.h"

namespace appl::tasks {
namespace {

struct Case {
  std::string task;
  std::string split;
  double threshold;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.task << " " << c.split; }

class ExpertQualityTest : public ::testing::TestWithParam<Case> {};

TEST_P(ExpertQualityTest, EveryGroupMeetsItsThreshold) {
  const Case& c = GetParam();
  const SingleSkillTask& task = FindSingleSkillTask(c.task);
  const auto layouts = task.Layouts(c.split);
  const int threads = std::max(1u, std::thread::hardware_concurrency());
  const auto outcomes = RunLayouts(task, layouts, [&] { return task.MakeExpert(); }, threads);
  const auto groups = Summarize(outcomes);
  ASSERT_EQ(groups.size(), 3u);
  for (const auto& g : groups) {
    EXPECT_GE(g.rate(), c.threshold) << c.task << " " << c.split << " " << GroupName(g.group)
                                     << ": " << g.successes() << "/" << g.n();
  }
  int warnings = 0;
  for (const auto& o : outcomes) warnings += o.warnings;
  EXPECT_EQ(warnings, 0);
}

std::vector<Case> Cases() {
  std::vector<Case> cases;
  for (const auto& name : TaskNames(Suite::kSingleSkill)) {
    cases.push_back({name, "fresh", 0.98});
    cases.push_back({name, "test", 0.95});
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(AllTasks, ExpertQualityTest, ::testing::ValuesIn(Cases()),
                         [](const auto& info) {
                           std::string n = info.param.task + "_" + info.param.split;
                           for (char& ch : n)
                             if (ch == '-') ch = '_';
                           return n;
                         });

}  // namespace
}  // namespace appl::tasks
