// The frozen selection rule: score, every tie-break, the latency tolerance, ineligibility,
// the null case, and that load on the measuring machine does not move the decision.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "appl/agent/selection.h"
#include "appl/core/error.h"

namespace appl::agent {
namespace {

SelectionEntry E(std::string id, double c, double e, double latency = 1.0, int64_t params = 1000, bool valid = true) {
  SelectionEntry s;
  s.id = std::move(id);
  s.dev_c = c;
  s.dev_e = e;
  s.latency_ms = latency;
  s.parameters = params;
  s.valid = valid;
  return s;
}

TEST(SelectionTest, HighestOodScoreWins) {
  // A2 has the best C alone, A3 the best mean of C and E.
  EXPECT_EQ(SelectCandidate({E("A1", 0.5, 0.5), E("A2", 0.9, 0.2), E("A3", 0.7, 0.6)}), "A3");
  EXPECT_EQ(ExplainSelection({E("A1", 0.5, 0.5), E("A3", 0.7, 0.6)}).at("decided_by"), "score");
}

TEST(SelectionTest, EqualScoresGoToLowerLatency) {
  // Same score from different C/E splits: 0.5*(0.6+0.4) == 0.5*(0.4+0.6).  A1 is more than
  // (1 + kLatencyTolerance) times slower than A2, so latency decides despite its parameters.
  const std::vector<SelectionEntry> v = {E("A1", 0.6, 0.4, 5.0, 10), E("A2", 0.4, 0.6, 1.5, 99999)};
  EXPECT_EQ(SelectCandidate(v), "A2");
  EXPECT_EQ(ExplainSelection(v).at("decided_by"), "latency");
}

TEST(SelectionTest, ScoresEqualUpToRoundingAreTies) {
  // 0.1 + 0.2 != 0.3 in binary; both are 0.15 + 0.15 as rates of counts.
  const std::vector<SelectionEntry> v = {E("A1", 0.1 + 0.2, 0.0, 7.0), E("A2", 0.3, 0.0, 2.0)};
  ASSERT_NE(v[0].score(), v[1].score());
  EXPECT_EQ(SelectCandidate(v), "A2");
}

TEST(SelectionTest, EqualLatencyGoesToFewerParameters) {
  const std::vector<SelectionEntry> v = {E("A1", 0.5, 0.5, 1.0, 2000), E("A2", 0.5, 0.5, 1.0, 1500),
                                         E("A3", 0.5, 0.5, 1.0, 1800)};
  EXPECT_EQ(SelectCandidate(v), "A2");
  EXPECT_EQ(ExplainSelection(v).at("decided_by"), "parameters");
}

TEST(SelectionTest, FullTieGoesToTheSmallerId) {
  const std::vector<SelectionEntry> v = {E("A3", 0.5, 0.5), E("A2", 0.5, 0.5), E("A4", 0.5, 0.5)};
  EXPECT_EQ(SelectCandidate(v), "A2");
  EXPECT_EQ(ExplainSelection(v).at("decided_by"), "id");
}

TEST(SelectionTest, InvalidCandidatesAreIneligible) {
  const std::vector<SelectionEntry> v = {E("A1", 1.0, 1.0, 0.1, 1, /*valid=*/false), E("A2", 0.1, 0.0)};
  EXPECT_EQ(SelectCandidate(v), "A2");
  EXPECT_EQ(ExplainSelection(v).at("decided_by"), "only-eligible");
  EXPECT_EQ(ExplainSelection(v).at("candidates")[0].at("eligible"), false);
  // Non-finite measurements are ineligible too.
  EXPECT_EQ(SelectCandidate({E("A1", NAN, 1.0), E("A2", 0.0, 0.0)}), "A2");
  EXPECT_EQ(SelectCandidate({E("A1", 1.0, 1.0, INFINITY), E("A2", 0.0, 0.0)}), "A2");
}

TEST(SelectionTest, NoEligibleCandidateIsNull) {
  EXPECT_EQ(SelectCandidate({}), std::nullopt);
  const std::vector<SelectionEntry> v = {E("A1", 1, 1, 1, 1, false), E("A2", 1, 1, 1, 1, false)};
  EXPECT_EQ(SelectCandidate(v), std::nullopt);
  EXPECT_TRUE(ExplainSelection(v).at("selected").is_null());
  EXPECT_EQ(ExplainSelection(v).at("decided_by"), "none");
}

TEST(SelectionTest, ZeroSuccessIsStillEligible) {
  EXPECT_EQ(SelectCandidate({E("A2", 0, 0, 5), E("A1", 0, 0, 60)}), "A2");
}

TEST(SelectionTest, LatenciesWithinTheToleranceAreEqual) {
  // A1 is 2.9 times slower than A4: within the tolerance, so the parameters decide.
  const double fast = 1.0, slow = fast * (1.0 + kLatencyTolerance) * 0.99;
  const std::vector<SelectionEntry> v = {E("A1", 1, 1, slow, 1000), E("A4", 1, 1, fast, 1001)};
  EXPECT_EQ(SelectCandidate(v), "A1");
  const auto why = ExplainSelection(v);
  EXPECT_EQ(why.at("decided_by"), "parameters");
  EXPECT_EQ(why.at("version"), kSelectionRuleVersion);
  EXPECT_EQ(why.at("latency_tolerance"), kLatencyTolerance);
  EXPECT_EQ(why.at("latency_tied"), nlohmann::json({"A1", "A4"}));
  EXPECT_EQ(why.at("candidates")[0].at("latency_tied"), true);
  EXPECT_NE(why.at("decision").get<std::string>().find("fewest parameters"), std::string::npos)
      << why.at("decision");
  // Just past the tolerance, latency decides.
  const std::vector<SelectionEntry> w = {E("A1", 1, 1, fast * (1.0 + kLatencyTolerance) * 1.01, 1000),
                                         E("A4", 1, 1, fast, 1001)};
  EXPECT_EQ(SelectCandidate(w), "A4");
  EXPECT_EQ(ExplainSelection(w).at("decided_by"), "latency");
  EXPECT_EQ(ExplainSelection(w).at("latency_tied"), nlohmann::json({"A4"}));
}

TEST(SelectionTest, TheBandIsMeasuredFromTheFastestTiedCandidate) {
  // A3 is within the tolerance of A2 but not of the fastest, A1: it is out, whatever the order.
  const double f = 1.0 + kLatencyTolerance;
  std::vector<SelectionEntry> v = {E("A1", 1, 1, 1.0, 3000), E("A2", 1, 1, 0.9 * f, 2000),
                                   E("A3", 1, 1, 1.1 * f, 1000), E("A4", 0.5, 0.5, 0.1, 10)};
  EXPECT_EQ(SelectCandidate(v), "A2");
  EXPECT_EQ(ExplainSelection(v).at("latency_tied"), nlohmann::json({"A1", "A2"}));
  EXPECT_EQ(ExplainSelection(v).at("score_tied"), nlohmann::json({"A1", "A2", "A3"}));
  std::sort(v.begin(), v.end(), [](const SelectionEntry& a, const SelectionEntry& b) { return a.id > b.id; });
  EXPECT_EQ(SelectCandidate(v), "A2");
  std::rotate(v.begin(), v.begin() + 1, v.end());
  EXPECT_EQ(SelectCandidate(v), "A2");
}

// Drawer-open N=2 (engine 3): A1 and A4 tie on the dev score.  One machine measured
// A1 8.41 ms and A4 6.84 ms, another 7.96 ms and 3.75 ms; with an exact comparison both
// picked A4 by latency here and the outcome depended on which machine was less loaded.
TEST(SelectionTest, TheSameModelsMeasuredOnTwoMachinesSelectTheSame) {
  const auto pick = [](double a1_ms, double a4_ms) {
    return ExplainSelection({E("A1", 1, 1, a1_ms, 1139236), E("A2", 1.0, 0.25, 6.77, 1139236),
                             E("A3", 1.0, 0.65, 8.39, 1156197), E("A4", 1, 1, a4_ms, 1149988)});
  };
  for (const auto& [a1, a4] : std::vector<std::pair<double, double>>{{8.409661, 6.844481}, {7.96, 3.75}, {3.75, 7.96}}) {
    const auto why = pick(a1, a4);
    EXPECT_EQ(why.at("selected"), "A1") << a1 << " " << a4;
    EXPECT_EQ(why.at("decided_by"), "parameters") << a1 << " " << a4;
  }
}

// Load only ever slows a measurement down.  Whatever slowdown, up to the tolerance, each
// candidate's measurement suffers, the winner and the deciding criterion stay the same:
// among equally fast models the parameters decide, and a model that is truly more than
// (1 + tolerance) x (1 + tolerance) slower loses on latency however the others are slowed.
TEST(SelectionTest, TheDecisionDoesNotMoveWithMachineLoad) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> slowdown(1.0, 1.0 + kLatencyTolerance);
  struct Case {
    std::vector<SelectionEntry> truth;
    std::string winner, decided_by;
  };
  const double heavy = (1.0 + kLatencyTolerance) * (1.0 + kLatencyTolerance) * 1.05;
  const std::vector<Case> cases = {
      // Three equally fast models tied on score: fewer parameters win.
      {{E("A1", 1, 1, 7.0, 1139236), E("A2", 1, 1, 7.0, 1156197), E("A3", 1, 1, 7.0, 1130276)}, "A3", "parameters"},
      // Same parameters too: the id.
      {{E("A3", 0.8, 0.6, 5.0, 900), E("A2", 0.6, 0.8, 5.0, 900), E("A1", 0.2, 0.2, 1.0, 10)}, "A2", "id"},
      // A2 is truly much slower (a heavy program); A1 and A3 are equally fast.
      {{E("A1", 1, 1, 4.0, 2000), E("A2", 1, 1, 4.0 * heavy, 100), E("A3", 1, 1, 4.0, 1500)}, "A3", "parameters"},
      // The fastest model with the most parameters against one truly heavy rival.
      {{E("A1", 1, 1, 4.0, 5000), E("A4", 1, 1, 4.0 * heavy, 100)}, "A1", "latency"},
      // A clear score never depends on latency.
      {{E("A1", 0.9, 0.9, 50.0, 5000), E("A2", 0.9, 0.8, 1.0, 100)}, "A1", "score"}};
  for (size_t k = 0; k < cases.size(); ++k) {
    const Case& c = cases[k];
    ASSERT_EQ(SelectCandidate(c.truth), c.winner) << "case " << k;
    ASSERT_EQ(ExplainSelection(c.truth).at("decided_by"), c.decided_by) << "case " << k;
    for (int trial = 0; trial < 2000; ++trial) {
      std::vector<SelectionEntry> measured = c.truth;
      for (auto& e : measured) e.latency_ms *= slowdown(rng);
      const auto why = ExplainSelection(measured);
      ASSERT_EQ(why.at("selected"), c.winner) << "case " << k << ", trial " << trial;
      ASSERT_EQ(why.at("decided_by"), c.decided_by) << "case " << k << ", trial " << trial;
    }
  }
}

TEST(SelectionTest, RecordedExplanationsGiveBackTheirEntries) {
  const std::vector<SelectionEntry> v = {E("A1", 0.6, 0.4, 2.0, 10), E("A2", 0.4, 0.6, 1.5, 99999),
                                         E("A3", 0, 0, 0, 0, /*valid=*/false)};
  const std::vector<SelectionEntry> back = EntriesFromExplanation(ExplainSelection(v));
  ASSERT_EQ(back.size(), v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    EXPECT_EQ(back[i].id, v[i].id);
    EXPECT_EQ(back[i].valid, v[i].valid);
    EXPECT_EQ(back[i].dev_c, v[i].dev_c);
    EXPECT_EQ(back[i].dev_e, v[i].dev_e);
    EXPECT_EQ(back[i].latency_ms, v[i].latency_ms);
    EXPECT_EQ(back[i].parameters, v[i].parameters);
  }
  nlohmann::json broken = ExplainSelection(v);
  broken["candidates"][1].erase("latency_ms");
  try {
    EntriesFromExplanation(broken);
    FAIL() << "expected appl::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("candidates/1/latency_ms"), std::string::npos) << e.what();
  }
}

TEST(GroupSuccessTest, CellsWeighEquallyWhateverTheirSize) {
  std::map<std::string, CellOutcome> cells = {{"LL", {5, 5}},  {"HH", {0, 5}},  {"LH", {10, 10}}, {"HL", {0, 10}},
                                              {"ELL", {5, 5}}, {"ELH", {0, 5}}, {"EHL", {0, 5}},   {"EHH", {0, 5}}};
  EXPECT_DOUBLE_EQ(GroupSuccess(cells, "iid"), 0.5);
  EXPECT_DOUBLE_EQ(GroupSuccess(cells, "c"), 0.5);
  EXPECT_DOUBLE_EQ(GroupSuccess(cells, "e"), 0.25);
  // A pooled rate would be 10/20 for C as well, but 3/8 != 0.5 for an unbalanced split:
  cells["LH"] = {1, 2};
  cells["HL"] = {0, 10};
  EXPECT_DOUBLE_EQ(GroupSuccess(cells, "c"), 0.25);
}

TEST(GroupSuccessTest, MissingOrEmptyCellsAreErrors) {
  std::map<std::string, CellOutcome> cells = {{"LH", {1, 10}}};
  try {
    GroupSuccess(cells, "c");
    FAIL() << "expected appl::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cells/HL"), std::string::npos) << e.what();
  }
  cells["HL"] = {0, 0};
  EXPECT_THROW(GroupSuccess(cells, "c"), Error);
  cells["HL"] = {11, 10};
  EXPECT_THROW(GroupSuccess(cells, "c"), Error);
  cells["XX"] = {0, 1};
  EXPECT_THROW(GroupSuccess(cells, "c"), Error);
  EXPECT_THROW(GroupSuccess({}, "ood"), Error);
}

}  // namespace
}  // namespace appl::agent
