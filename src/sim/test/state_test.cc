#include "appl/sim/state.h"

#include <gtest/gtest.h>

#include "appl/sim/model.h"
#include "appl/testing/expect_throws.h"
#include "scenes.h"

namespace appl::sim {
namespace {

void Drive(const mjModel* m, mjData* d, int steps, int t0) {
  for (int i = 0; i < steps; ++i) {
    d->ctrl[0] = std::sin(0.01 * (t0 + i));
    d->mocap_pos[0] = 0.2 + 0.001 * (t0 + i);
    mj_step(m, d);
  }
}

TEST(StateTest, LayoutCoversWholeVector) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  const auto layout = StateLayout(m.get());
  EXPECT_EQ(layout.front().name, "time");
  EXPECT_EQ(layout.back().offset + layout.back().size, StateSize(m.get()));
}

TEST(StateTest, RestoreAndStepIsBitExact) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  Data a(m);
  Drive(m.get(), a.get(), 150, 0);  // box lands: contacts are active
  const std::vector<double> saved = GetState(m.get(), a.get());
  Drive(m.get(), a.get(), 200, 150);
  const std::vector<double> reference = GetState(m.get(), a.get());

  Data b(m);
  Drive(m.get(), b.get(), 37, 0);  // some unrelated history in b
  SetState(m.get(), b.get(), saved);
  EXPECT_EQ(GetState(m.get(), b.get()), saved);
  Drive(m.get(), b.get(), 200, 150);
  const std::vector<double> replayed = GetState(m.get(), b.get());
  EXPECT_EQ(MaxAbsDiff(reference, replayed), 0.0);
}

TEST(StateTest, WrongSizeIsAnError) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  Data d(m);
  APPL_EXPECT_THROWS_MESSAGE(SetState(m.get(), d.get(), std::vector<double>(3)), Error,
                             "simulator state has 3 values");
}

}  // namespace
}  // namespace appl::sim
