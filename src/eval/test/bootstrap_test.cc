// The paired stratified bootstrap: estimates, pairing, stratification, the percentile
// interval and its spread against the closed-form binomial variance.
#include "appl/eval/bootstrap.h"

#include <gtest/gtest.h>

#include <cmath>

#include "appl/core/error.h"

namespace appl::eval {
namespace {

// 2 IID cells (LL, HH), 2 C cells (LH, HL), 1 E cell (ELL): k states per cell.
std::vector<std::string> Cells(int k) {
  std::vector<std::string> c;
  for (const char* name : {"LL", "HH", "LH", "HL", "ELL"})
    for (int i = 0; i < k; ++i) c.push_back(name);
  return c;
}

// A series whose cell j has `hits[j]` successes among its k states.
std::vector<uint8_t> Series(int k, std::vector<int> hits) {
  std::vector<uint8_t> y;
  for (int h : hits)
    for (int i = 0; i < k; ++i) y.push_back(i < h ? 1 : 0);
  return y;
}

TEST(QuantileTest, LinearInterpolationBetweenOrderStatistics) {
  EXPECT_DOUBLE_EQ(Quantile({3, 1, 2, 4}, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(Quantile({3, 1, 2, 4}, 1.0), 4.0);
  EXPECT_DOUBLE_EQ(Quantile({3, 1, 2, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4, 5}, 0.25), 2.0);
  EXPECT_DOUBLE_EQ(Quantile({0, 10}, 0.025), 0.25);
  EXPECT_THROW(Quantile({}, 0.5), Error);
  EXPECT_THROW(Quantile({1}, 1.5), Error);
}

TEST(BootstrapTest, EstimatesWeightCellsEqually) {
  const int k = 4;
  BootstrapTask t{"task", Cells(k), {}};
  // LL 4/4, HH 0/4 -> IID 0.5 whatever the state counts; LH 1/4, HL 3/4 -> C 0.5; E 2/4.
  t.series["a"] = Series(k, {4, 0, 1, 3, 2});
  const Bootstrap b({t}, {100, 1, 0.95});
  const GroupRates& g = b.Original("task", "a");
  EXPECT_DOUBLE_EQ(g.iid, 0.5);
  EXPECT_DOUBLE_EQ(g.c, 0.5);
  EXPECT_DOUBLE_EQ(g.e, 0.5);
  EXPECT_DOUBLE_EQ(g.ood(), 0.5);
  EXPECT_DOUBLE_EQ(b.Estimate([](const RatesView& v) { return v.At("task", "a").iid; }), 0.5);
}

TEST(BootstrapTest, CellsThatAreAllSuccessOrAllFailureNeverMove) {
  // Stratification: a resample keeps every cell's size and draws only from that cell,
  // so a cell of all successes stays at 1 and one of all failures at 0.
  const int k = 6;
  BootstrapTask t{"task", Cells(k), {}};
  t.series["a"] = Series(k, {6, 0, 6, 6, 0});
  const Bootstrap b({t}, {500, 2, 0.95});
  const Interval i = b.Summarize([](const RatesView& v) { return v.At("task", "a").iid; });
  EXPECT_DOUBLE_EQ(i.estimate, 0.5);
  EXPECT_DOUBLE_EQ(i.lo, 0.5);
  EXPECT_DOUBLE_EQ(i.hi, 0.5);
}

TEST(BootstrapTest, SeriesArePairedWithinAResample) {
  const int k = 10;
  BootstrapTask t{"task", Cells(k), {}};
  t.series["a"] = Series(k, {5, 7, 3, 6, 4});
  t.series["b"] = t.series["a"];
  t.series["c"] = Series(k, {6, 7, 3, 6, 4});  // one more success in LL than a
  const Bootstrap b({t}, {2000, 3, 0.95});
  // Identical outcomes: the difference is 0 in every resample.
  const Interval same = b.Summarize([](const RatesView& v) { return v.At("task", "a").ood() - v.At("task", "b").ood(); });
  EXPECT_EQ(same.lo, 0.0);
  EXPECT_EQ(same.hi, 0.0);
  // c differs from a only on one LL state: c - a (IID) is 0.5 * (draws of that state) / k >= 0
  // in every resample, never negative, and the marginal intervals overlap widely.
  const Interval diff = b.Summarize([](const RatesView& v) { return v.At("task", "c").iid - v.At("task", "a").iid; });
  EXPECT_NEAR(diff.estimate, 0.05, 1e-12);
  EXPECT_GE(diff.lo, 0.0);
  const Interval a = b.Summarize([](const RatesView& v) { return v.At("task", "a").iid; });
  EXPECT_LT(a.lo, a.estimate - 0.1);
}

TEST(BootstrapTest, SpreadMatchesTheBinomialStandardError) {
  // IID = (rate_LL + 1) / 2 with HH all success: the resampled LL rate has variance
  // p (1 - p) / k, so the IID statistic has sd sqrt(p (1 - p) / k) / 2.
  const int k = 40;
  BootstrapTask t{"task", Cells(k), {}};
  t.series["a"] = Series(k, {16, 40, 20, 20, 20});  // p = 0.4 in LL
  const Bootstrap b({t}, {20000, 4, 0.95});
  const Interval i = b.Summarize([](const RatesView& v) { return v.At("task", "a").iid; });
  const double sd = std::sqrt(0.4 * 0.6 / k) / 2;
  EXPECT_DOUBLE_EQ(i.estimate, 0.7);
  EXPECT_NEAR(i.hi - i.lo, 2 * 1.96 * sd, 0.15 * 2 * 1.96 * sd);
  EXPECT_NEAR(0.5 * (i.lo + i.hi), 0.7, 0.01);
}

TEST(BootstrapTest, ResamplesDependOnSeedAndTaskOnly) {
  const int k = 10;
  BootstrapTask t1{"one", Cells(k), {{"a", Series(k, {5, 5, 5, 5, 5})}}};
  BootstrapTask t2{"two", Cells(k), {{"a", Series(k, {2, 8, 4, 6, 5})}}};
  const auto stat = [](const RatesView& v) { return v.At("one", "a").ood(); };
  const Interval x = Bootstrap({t1}, {3000, 7, 0.95}).Summarize(stat);
  const Interval y = Bootstrap({t1, t2}, {3000, 7, 0.95}).Summarize(stat);
  EXPECT_EQ(x.lo, y.lo) << "adding a task must not change another task's resamples";
  EXPECT_EQ(x.hi, y.hi);
  const Interval z = Bootstrap({t1}, {3000, 8, 0.95}).Summarize(stat);
  EXPECT_TRUE(z.lo != x.lo || z.hi != x.hi) << "another seed draws other resamples";
}

TEST(BootstrapTest, RefusesInconsistentInput) {
  const int k = 2;
  BootstrapTask ok{"t", Cells(k), {{"a", Series(k, {1, 1, 1, 1, 1})}}};
  BootstrapTask short_series = ok;
  short_series.series["a"].pop_back();
  EXPECT_THROW(Bootstrap({short_series}), Error);
  BootstrapTask bad_cell = ok;
  bad_cell.cells[0] = "XX";
  EXPECT_THROW(Bootstrap({bad_cell}), Error);
  BootstrapTask no_e{"t", {"LL", "HH", "LH", "HL"}, {{"a", {1, 0, 1, 0}}}};
  EXPECT_THROW(Bootstrap({no_e}), Error);
  BootstrapTask other_series{"u", Cells(k), {{"b", Series(k, {1, 1, 1, 1, 1})}}};
  EXPECT_THROW(Bootstrap({ok, other_series}), Error);
  EXPECT_THROW(Bootstrap({ok}, {0, 0, 0.95}), Error);
  EXPECT_THROW(Bootstrap({ok}, {10, 0, 1.0}), Error);
  const Bootstrap b({ok}, {10, 0, 0.95});
  EXPECT_THROW(b.Estimate([](const RatesView& v) { return v.At("t", "zzz").iid; }), Error);
  EXPECT_THROW(b.Estimate([](const RatesView& v) { return v.At("nope", "a").iid; }), Error);
}

}  // namespace
}  // namespace appl::eval
