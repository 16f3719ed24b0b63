#include "appl/tasks/layout.h"

#include <gtest/gtest.h>

#include <set>

#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::tasks {
namespace {

const std::array<FactorSpec, 2>& Factors() { return FindSingleSkillTask("pick-place-wall").info().factors; }

TEST(LayoutTest, CellsMapToIntervals) {
  const auto& f = Factors()[0];
  EXPECT_EQ(&CellInterval(f, Cell::kLH, 0), &f.low);
  EXPECT_EQ(&CellInterval(f, Cell::kLH, 1), &f.high);
  EXPECT_EQ(&CellInterval(f, Cell::kEHL, 0), &f.ext_high);
  EXPECT_EQ(&CellInterval(f, Cell::kEHL, 1), &f.ext_low);
  EXPECT_EQ(GroupOf(Cell::kHH), Group::kIid);
  EXPECT_EQ(GroupOf(Cell::kHL), Group::kC);
  EXPECT_EQ(GroupOf(Cell::kELL), Group::kE);
  EXPECT_EQ(ParseCell("ehl"), Cell::kEHL);
  APPL_EXPECT_THROWS_MESSAGE(ParseCell("XL"), Error, "cell 'XL' is unknown (known: LL, HH");
}

TEST(LayoutTest, SplitSizesAndCellCounts) {
  for (const SingleSkillTask* t : SingleSkillTasks()) {
    EXPECT_EQ(t->Layouts("demo").size(), 20u);
    EXPECT_EQ(t->Layouts("dev").size(), 50u);
    EXPECT_EQ(t->Layouts("test").size(), 100u);
    EXPECT_EQ(t->Layouts("fresh").size(), 600u);
    int iid = 0, c = 0, e = 0;
    for (const auto& l : t->Layouts("dev")) {
      const Group g = GroupOf(l.cell);
      (g == Group::kIid ? iid : g == Group::kC ? c : e)++;
    }
    EXPECT_EQ(iid, 10);
    EXPECT_EQ(c, 20);
    EXPECT_EQ(e, 20);
  }
  APPL_EXPECT_THROWS_MESSAGE(CheckSplitName("train"), Error,
                             "split 'train' is unknown (known: demo, dev, test, fresh)");
}

TEST(LayoutTest, DemoSetsAlternateAndNest) {
  const auto demos = FindSingleSkillTask("pick-place-wall").Layouts("demo");
  auto count = [&](int n, Cell c) {
    int k = 0;
    for (int i = 0; i < n; ++i) k += demos[i].cell == c;
    return k;
  };
  EXPECT_EQ(count(2, Cell::kLL), 1);
  EXPECT_EQ(count(2, Cell::kHH), 1);
  EXPECT_EQ(count(5, Cell::kLL), 3);
  EXPECT_EQ(count(5, Cell::kHH), 2);
  EXPECT_EQ(count(10, Cell::kLL), 5);
  EXPECT_EQ(count(20, Cell::kHH), 10);
}

TEST(LayoutTest, DeterministicInsideIntervalsAndDisjoint) {
  for (const SingleSkillTask* t : SingleSkillTasks()) {
    std::set<std::pair<double, double>> seen;
    size_t total = 0;
    for (auto split : kSplitNames) {
      const auto a = t->Layouts(split);
      const auto b = t->Layouts(split);
      ASSERT_EQ(a.size(), b.size());
      for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].factors, b[i].factors);
        EXPECT_EQ(a[i].seed, b[i].seed);
        EXPECT_NO_THROW(ValidateLayout(t->info().factors, a[i])) << a[i].Id();
        seen.insert({a[i].factors[0], a[i].factors[1]});
      }
      total += a.size();
    }
    EXPECT_EQ(seen.size(), total) << t->name() << ": a layout repeats across splits";
  }
}

TEST(LayoutTest, FactorOutsideCellIsRejectedWithDetails) {
  Layout l = FindSingleSkillTask("pick-place-wall").Layouts("dev")[0];
  ASSERT_EQ(l.cell, Cell::kLL);
  l.factors[1] = 0.2;
  APPL_EXPECT_THROWS_MESSAGE(ValidateLayout(Factors(), l), Error,
                             "factor goal_x = 0.2 m is outside cell LL's interval [-0.03, -0.015]");
}

TEST(LayoutTest, JsonRoundTripAndErrors) {
  const Layout l = FindSingleSkillTask("pick-place-wall").Layouts("test")[33];
  const Layout back = Layout::FromJson(l.ToJson());
  EXPECT_EQ(back.factors, l.factors);
  EXPECT_EQ(back.cell, l.cell);
  EXPECT_EQ(back.Id(), l.Id());
  APPL_EXPECT_THROWS_MESSAGE(Layout::FromJson({{"task", "x"}, {"cell", "LL"}}), Error,
                             "layout: missing field 'factors'");
  APPL_EXPECT_THROWS_MESSAGE(
      Layout::FromJson({{"task", "x"}, {"cell", "LL"}, {"factors", {1}}}), Error,
      "layout.factors: expected an array of two numbers");
}

}  // namespace
}  // namespace appl::tasks
