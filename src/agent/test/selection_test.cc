// The frozen selection rule: score, every tie-break, ineligibility, the null case.
#include <gtest/gtest.h>

#include <cmath>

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
  // Same score from different C/E splits: 0.5*(0.6+0.4) == 0.5*(0.4+0.6).
  const std::vector<SelectionEntry> v = {E("A1", 0.6, 0.4, 2.0, 10), E("A2", 0.4, 0.6, 1.5, 99999)};
  EXPECT_EQ(SelectCandidate(v), "A2");
  EXPECT_EQ(ExplainSelection(v).at("decided_by"), "latency");
}

TEST(SelectionTest, ScoresEqualUpToRoundingAreTies) {
  // 0.1 + 0.2 != 0.3 in binary; both are 0.15 + 0.15 as rates of counts.
  const std::vector<SelectionEntry> v = {E("A1", 0.1 + 0.2, 0.0, 3.0), E("A2", 0.3, 0.0, 2.0)};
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
  EXPECT_EQ(SelectCandidate({E("A2", 0, 0, 5), E("A1", 0, 0, 6)}), "A2");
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
