#include "appl/policy/dataset.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"

namespace appl::policy {
namespace {

// Observations equal to the step index, actions to 10 + step index: padding is visible.
TrainingSet Counting(std::vector<int> lengths) {
  TrainingSet set;
  set.task = "test";
  set.schema = ObservationSchema("test", {{"x", 1, FieldKind::kScalar, "", "", "step"}});
  set.obs_dim = 1;
  set.action_dim = 1;
  for (int len : lengths) {
    Episode e;
    e.length = len;
    for (int t = 0; t < len; ++t) {
      e.obs.push_back(static_cast<float>(t));
      e.actions.push_back(10.0f + t);
    }
    set.episodes.push_back(e);
  }
  HashTrainingSet(set);
  return set;
}

TEST(DatasetTest, WindowCountFollowsPadding) {
  // per episode: L - H + (To - 1) + (Ta - 1) + 1 windows
  const TrainingSet set = Counting({30, 20});
  const WindowSampler w(set, 2, 16, 4);
  EXPECT_EQ(w.size(), static_cast<size_t>((30 - 16 + 1 + 3 + 1) + (20 - 16 + 1 + 3 + 1)));
}

TEST(DatasetTest, EdgesRepeat) {
  const TrainingSet set = Counting({20});
  const WindowSampler w(set, 2, 16, 4);
  float obs[2], act[16];
  w.Fill(0, obs, act);  // starts one step before the episode
  EXPECT_EQ(obs[0], 0);
  EXPECT_EQ(obs[1], 0);
  EXPECT_EQ(act[0], 10);
  EXPECT_EQ(act[1], 10);
  EXPECT_EQ(act[2], 11);
  w.Fill(w.size() - 1, obs, act);  // ends three steps after it
  EXPECT_EQ(obs[0], 7);
  EXPECT_EQ(act[12], 29);
  EXPECT_EQ(act[15], 29);
}

TEST(DatasetTest, EmptyOrTooShortDataIsRejected) {
  TrainingSet empty = Counting({});
  APPL_EXPECT_THROWS_MESSAGE(WindowSampler(empty, 2, 16, 4), Error, "training set is empty");
  TrainingSet shortset = Counting({5});
  APPL_EXPECT_THROWS_MESSAGE(WindowSampler(shortset, 2, 16, 4), Error, "no window of horizon 16 fits");
}

TEST(DatasetTest, HashDependsOnData) {
  TrainingSet a = Counting({10}), b = Counting({10});
  EXPECT_EQ(a.data_sha256, b.data_sha256);
  b.episodes[0].actions[3] += 1;
  HashTrainingSet(b);
  EXPECT_NE(a.data_sha256, b.data_sha256);
}

}  // namespace
}  // namespace appl::policy
