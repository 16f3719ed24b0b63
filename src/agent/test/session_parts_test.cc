// The design session's parts on their own: the phase machine (phases follow from the
// recorded progress; the ordering guards refuse with the documented rule ids), options
// errors in library and flag terms, and the typed
// session summary against what session.json holds.
#include <gtest/gtest.h>

#include "appl/agent/options.h"
#include "appl/agent/session.h"
#include "appl/agent/session_phase.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::agent {
namespace {
using nlohmann::json;

// The rule id a guard refuses with ("" when it allows the call).
template <typename F>
std::string RefusalRule(F&& guard) {
  try {
    guard();
  } catch (const ToolRefusal& r) {
    return r.error().rule;
  }
  return "";
}

TEST(SessionPhaseTest, PhasesFollowTheRecordedProgress) {
  ProtocolProgress p;
  EXPECT_EQ(p.phase(), SessionPhase::kInitial);
  p.frozen = {true, true, false, false};
  EXPECT_EQ(p.phase(), SessionPhase::kInitial);
  p.frozen[2] = true;
  EXPECT_EQ(p.phase(), SessionPhase::kAwaitingFeedback);
  p.feedback_calls = 1;
  EXPECT_EQ(p.phase(), SessionPhase::kRevision);
  p.q3 = true;
  EXPECT_EQ(p.phase(), SessionPhase::kRevision);
  p.frozen[3] = true;
  EXPECT_EQ(p.phase(), SessionPhase::kAwaitingA4Feedback);
  p.a4_feedback = true;
  EXPECT_EQ(p.phase(), SessionPhase::kFinal);
  p.q4 = true;
  EXPECT_EQ(p.phase(), SessionPhase::kComplete);
  EXPECT_STREQ(PhaseName(SessionPhase::kAwaitingA4Feedback), "awaiting-a4-feedback");
  EXPECT_STREQ(PhaseName(SessionPhase::kComplete), "complete");
}

TEST(SessionPhaseTest, GuardsRefuseOutOfOrderCalls) {
  ProtocolProgress p;
  EXPECT_EQ(RefusalRule([&] { p.RequireFeedbackAllowed(); }), "feedback-before-initial-submissions");
  EXPECT_EQ(RefusalRule([&] { p.RequireSubmissionOrder(1); }), "submission-order");
  EXPECT_EQ(RefusalRule([&] { p.RequireSubmissionOrder(0); }), "");
  EXPECT_EQ(RefusalRule([&] { p.RequireFourthCandidateAllowed("/candidate", "A4"); }),
            "fourth-candidate-before-feedback");
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q3"); }), "feedback-not-read");
  p.frozen = {true, true, true, false};
  EXPECT_EQ(RefusalRule([&] { p.RequireFourthCandidateAllowed("/candidate", "A4"); }), "feedback-not-read");
  p.feedback_calls = 1;
  EXPECT_EQ(RefusalRule([&] { p.RequireFourthCandidateAllowed("/candidate", "A4"); }), "q3-not-recorded");
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q4"); }), "q3-not-recorded");
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q3"); }), "");
  p.q3 = true;
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q3"); }), "selection-recorded");
  EXPECT_EQ(RefusalRule([&] { p.RequireFourthCandidateAllowed("/candidate", "A4"); }), "");
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q4"); }), "a4-not-submitted");
  p.frozen[3] = true;
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q4"); }), "feedback-not-read");
  p.a4_feedback = true;
  EXPECT_EQ(RefusalRule([&] { p.RequireSelectionAllowed("q4"); }), "");
  EXPECT_EQ(RefusalRule([&] { p.RequireOpen("/candidate", "A1", "no more checks"); }), "");
  p.q4 = true;
  EXPECT_EQ(RefusalRule([&] { p.RequireOpen("/candidate", "A1", "no more checks"); }), "session-complete");
}

TEST(OptionErrorTest, OneCheckReadsInLibraryAndInFlagTerms) {
  const auto check = [] { RequireOption(false, "session", "n", "3", "expected 2, 5, 10 or 20"); };
  APPL_EXPECT_THROWS_MESSAGE(check(), OptionError, "session.n = 3: expected 2, 5, 10 or 20");
  APPL_EXPECT_THROWS_MESSAGE(ValidateAsFlags(check, {{"n", "--n"}}), Error, "--n 3: expected 2, 5, 10 or 20");
  // A field without a flag keeps the library's wording; other errors pass through.
  APPL_EXPECT_THROWS_MESSAGE(ValidateAsFlags(check, {{"demos", "--demos"}}), OptionError, "session.n = 3");
  APPL_EXPECT_THROWS_MESSAGE(ValidateAsFlags([] { throw Error("plain"); }, {{"n", "--n"}}), Error, "plain");
  EXPECT_NO_THROW(ValidateAsFlags([] {}, {}));
}

TEST(SessionOptionsTest, ValidateNamesTheField) {
  SessionOptions o;
  o.task = "drawer-open";
  o.n = 3;
  try {
    o.Validate();
    FAIL() << "n = 3 must be refused";
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "n");
    EXPECT_EQ(e.value(), "3");
  }
  o.n = 2;
  o.demos = "/nonexistent/demos.h5";
  try {
    o.Validate();
    FAIL() << "a missing demos file must be refused";
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "demos");
    EXPECT_NE(e.constraint().find("does not exist"), std::string::npos) << e.what();
  }
  o.task = "no-such-task";
  EXPECT_THROW(o.Validate(), Error);
}

TEST(SessionSummaryTest, ToJsonIsTheSessionJsonLayout) {
  SessionSummary s;
  s.task = "drawer-open";
  s.n = 2;
  s.designer = "embedded";
  s.data_sha256 = "abc";
  s.demos = {"demo/LL/00", "demo/HH/01"};
  s.phase = SessionPhase::kRevision;
  CandidateSummary a1;
  a1.status = "submitted";
  a1.version = 2;
  a1.compiled = true;
  a1.checks_used = 1;
  a1.checks_left = 2;
  a1.prior_sha256 = "p";
  a1.design_sha256 = "d";
  a1.program_sha256 = "g";
  a1.frozen = true;
  s.candidates["A1"] = a1;
  CandidateSummary a3;
  a3.status = "invalid";
  a3.reason = "no regularity";
  a3.frozen = true;
  s.candidates["A3"] = a3;
  DevResult r;
  for (const char* c : {"LL", "HH", "LH", "HL", "ELL", "ELH", "EHL", "EHH"}) r.cells[c] = {1, 2};
  r.latency_ms = 3.5;
  r.parameters = 42;
  s.feedback["A1"] = ModelFeedback::FromDev("A1", r);
  s.feedback["A3"] = ModelFeedback::Invalid("A3", "no regularity");
  s.calls = 7;
  const json j = s.ToJson();
  EXPECT_EQ(j.at("phase"), "revision");
  EXPECT_EQ(j.at("calls"), 7);
  EXPECT_EQ(j.at("candidates").at("A1"), json({{"status", "submitted"},
                                               {"version", 2},
                                               {"compiled", true},
                                               {"checks_used", 1},
                                               {"checks_left", 2},
                                               {"prior_sha256", "p"},
                                               {"design_sha256", "d"},
                                               {"program_sha256", "g"},
                                               {"frozen", true}}));
  EXPECT_EQ(j.at("candidates").at("A3").at("reason"), "no regularity");
  EXPECT_FALSE(j.at("candidates").at("A3").contains("prior_sha256")) << "no files were written for A3";
  const json& fb = j.at("feedback").at("A1");
  EXPECT_DOUBLE_EQ(fb.at("ood").get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(fb.at("cells").at("LL").at("rate").get<double>(), 0.5);
  EXPECT_EQ(fb.at("parameters"), 42);
  EXPECT_EQ(j.at("feedback").at("A3"), json({{"id", "A3"}, {"valid", false}, {"reason", "no regularity"}}));
  EXPECT_TRUE(j.at("selections").empty());
  DevResult missing = r;
  missing.cells.erase("EHH");
  APPL_EXPECT_THROWS_MESSAGE(ModelFeedback::FromDev("A2", missing), Error, "no result for cell EHH");
}

}  // namespace
}  // namespace appl::agent
