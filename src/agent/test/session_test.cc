// The design session: every protocol rule is enforced by its tools, refusals name field,
// value and rule and leave the state unchanged, artifacts are frozen by hash, and a
// transcript replays to identical results.  Real task schemas, three recorded expert
// demonstrations of drawer-open, real programs from priors/, a fake evaluator.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

#include <unistd.h>

#include "appl/agent/session.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/data/demos.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/agent_fixtures.h"

namespace appl::agent {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kPriors = fs::path(APPL_SOURCE_DIR) / "priors";
const char* kTask = "drawer-open";

// Three expert demonstrations (demo/LL/00, demo/HH/01, demo/LL/02), recorded once.
const fs::path& Demos() { return appl::testing::ExpertDemos(kTask, 3); }

using appl::testing::FakeEvaluator;

FakeEvaluator StandardEvaluator() {
  FakeEvaluator f;
  f.results["B0"] = FakeEvaluator::Make(2, 0, 1.0, 1000);
  f.results["B1"] = FakeEvaluator::Make(4, 1, 1.1, 1100);
  f.results["A1"] = FakeEvaluator::Make(6, 2, 1.2, 1200);
  f.results["A2"] = FakeEvaluator::Make(8, 3, 1.3, 1300);  // the best of A1-A3
  f.results["A3"] = FakeEvaluator::Make(9, 0, 1.0, 900);
  f.results["A4"] = FakeEvaluator::Make(9, 4, 1.3, 1250);  // better still
  return f;
}

json LoadJson(const fs::path& p) { return json::parse(ReadFile(p)); }

// A real program from priors/, renamed for its slot.
json Program(const std::string& file, const std::string& id) {
  json p = LoadJson(kPriors / file);
  p["id"] = std::string(kTask) + "." + id;
  return p;
}

std::vector<std::string> AllFields() {
  std::vector<std::string> out;
  for (const auto& f : tasks::FindSingleSkillTask(kTask).info().schema.fields()) out.push_back(f.name);
  return out;
}

json Design(const std::string& title, std::vector<std::string> parents = {},
            std::vector<std::string> evidence = {"bundle:statistics"}) {
  return {{"title", title},
          {"coverage_gap", "the handle moves with the cabinet; world coordinates of the hand do not transfer"},
          {"reusable_regularity", "the approach is regular relative to the handle"},
          {"dependencies_preserved", {"hand to handle", "handle to goal"}},
          {"evidence_refs", evidence},
          {"expected_failure_signature", "misses the handle when the cabinet yaw leaves the demonstrated range"},
          {"required_runtime_fields", AllFields()},
          {"training_only_targets", json::array()},
          {"parents", parents},
          {"change_summary", "initial proposal"}};
}

json Write(const std::string& id, const json& program, const json& design) {
  return {{"candidate", id}, {"prior", program}, {"design", design}};
}

class SessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() / (std::string("appl_agent_") + info->name());
    fs::remove_all(root_);
    eval_ = StandardEvaluator();
  }
  void TearDown() override { fs::remove_all(root_); }

  SessionOptions Options(const std::string& sub, Evaluator* eval) const {
    SessionOptions o;
    o.task = kTask;
    o.n = 2;
    o.demos = Demos();
    o.priors = kPriors;
    o.out_dir = root_ / sub;
    o.evaluator = eval;
    o.designer = "test";
    o.max_rows_per_call = 50;
    return o;
  }

  std::unique_ptr<DesignSession> NewSession(const std::string& sub = "s") {
    return std::make_unique<DesignSession>(Options(sub, &eval_));
  }

  // Expects a refusal with `rule` at `field`, and that it changed nothing but the call count.
  static void ExpectRefused(DesignSession& s, const std::string& tool, const json& args, const std::string& rule,
                            const std::string& field = "") {
    json before = s.StateJson();
    const ToolResult r = s.Call(tool, args);
    ASSERT_FALSE(r.ok) << tool << " " << args.dump() << " was accepted: " << r.value.dump().substr(0, 300);
    EXPECT_EQ(r.error.rule, rule) << r.error.ToString();
    if (!field.empty()) {
      EXPECT_EQ(r.error.field, field) << r.error.ToString();
    }
    EXPECT_FALSE(r.error.message.empty());
    json after = s.StateJson();
    before.erase("calls");
    after.erase("calls");
    EXPECT_EQ(before, after) << "a refused call changed the session state";
  }

  static json Ok(DesignSession& s, const std::string& tool, const json& args) {
    const ToolResult r = s.Call(tool, args);
    EXPECT_TRUE(r.ok) << tool << ": " << r.error.ToString();
    return r.value;
  }

  // A1 (B1's program), A2 (an example residual program) submitted, A3 invalid.
  void SubmitInitial(DesignSession& s) {
    Ok(s, "read_bundle", json::object());
    Ok(s, "write_candidate", Write("A1", Program("drawer-open/B1.json", "A1"), Design("relations")));
    ASSERT_TRUE(Ok(s, "check_candidate", {{"candidate", "A1"}}).at("ok").get<bool>());
    Ok(s, "submit", {{"candidate", "A1"}});
    Ok(s, "write_candidate", Write("A2", Program("examples/drawer-open.residual.json", "A2"), Design("residual")));
    ASSERT_TRUE(Ok(s, "check_candidate", {{"candidate", "A2"}}).at("ok").get<bool>());
    Ok(s, "submit", {{"candidate", "A2"}});
    Ok(s, "submit_invalid", {{"candidate", "A3"}, {"reason", "no third family fits the budget"}});
  }

  fs::path root_;
  FakeEvaluator eval_;
};

TEST_F(SessionTest, BundleDescribesTheTaskAndOnlyDN) {
  auto s = NewSession();
  EXPECT_EQ(s->phase(), "initial");
  const json b = Ok(*s, "read_bundle", json::object());
  EXPECT_EQ(b.at("task").at("name"), kTask);
  EXPECT_FALSE(b.at("success_rule").get<std::string>().empty());
  EXPECT_EQ(b.at("observation_schema"), tasks::FindSingleSkillTask(kTask).info().schema.ToJson());
  const json& ids = b.at("demonstrations").at("ids");
  ASSERT_EQ(ids.size(), 2u) << "D_2 of a file with three demonstrations";
  EXPECT_EQ(ids[0].at("id"), "demo/LL/00");
  EXPECT_EQ(ids[1].at("id"), "demo/HH/01");
  const json& hand = b.at("statistics").at("observation").at("hand_pos");
  EXPECT_EQ(hand.at("dim"), 3);
  const int steps = ids[0].at("steps").get<int>() + ids[1].at("steps").get<int>();
  EXPECT_EQ(hand.at("steps"), steps) << "statistics over the steps of D_N only";
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(hand.at("min")[k].get<double>(), hand.at("mean")[k].get<double>());
    EXPECT_LE(hand.at("mean")[k].get<double>(), hand.at("max")[k].get<double>());
    EXPECT_GE(hand.at("std")[k].get<double>(), 0.0);
  }
  EXPECT_TRUE(b.at("statistics").at("action").contains("move"));
  EXPECT_EQ(b.at("baselines").at("B1").at("id"), "drawer-open.B1");
  // The tool list a designer sees.
  std::set<std::string> names;
  for (const auto& t : s->DescribeTools()) names.insert(t.at("name").get<std::string>());
  EXPECT_EQ(names, (std::set<std::string>{"read_bundle", "read_demo_steps", "write_candidate", "check_candidate", "submit",
                                          "submit_invalid", "get_dev_feedback", "record_selection", "session_status"}));
}

TEST_F(SessionTest, DemoReadsStayInsideDN) {
  auto s = NewSession();
  const json rows = Ok(*s, "read_demo_steps",
                       {{"demo", "demo/HH/01"}, {"fields", {"hand_pos", "handle_pos"}}, {"start", 3}, {"count", 4},
                        {"include_metrics", true}});
  ASSERT_EQ(rows.at("rows").size(), 4u);
  EXPECT_EQ(rows.at("rows")[0].at("t"), 3);
  EXPECT_EQ(rows.at("rows")[0].at("obs").size(), 2u);
  EXPECT_EQ(rows.at("rows")[0].at("action").size(), 4u);
  EXPECT_TRUE(rows.at("rows")[0].at("metrics").contains("success"));

  ExpectRefused(*s, "read_demo_steps", {{"demo", "test/LL/00"}}, "test-data-forbidden", "/demo");
  ExpectRefused(*s, "read_demo_steps", {{"demo", "dev/LH/03"}}, "dev-data-forbidden", "/demo");
  ExpectRefused(*s, "read_demo_steps", {{"demo", "fresh/EHH/00"}}, "fresh-data-forbidden", "/demo");
  // The file holds demo/LL/02, but it is the third demonstration: outside D_2.
  ExpectRefused(*s, "read_demo_steps", {{"demo", "demo/LL/02"}}, "outside-d-n", "/demo");
  ExpectRefused(*s, "read_demo_steps", {{"demo", "banana"}}, "unknown-demo", "/demo");
  ExpectRefused(*s, "read_demo_steps", {{"demo", "demo/LL/00"}, {"fields", {"hand_pos", "nut_pos"}}}, "unknown-field",
                "/fields/1");
  ExpectRefused(*s, "read_demo_steps", {{"demo", "demo/LL/00"}, {"count", 51}}, "schema-maximum", "/count");
  ExpectRefused(*s, "read_demo_steps", {{"demo", "demo/LL/00"}, {"start", 100000}}, "range", "/start");
  // No tool reaches test results.
  ExpectRefused(*s, "read_test_results", json::object(), "unknown-tool", "tool");
}

TEST_F(SessionTest, SchemaViolationsNameTheField) {
  auto s = NewSession();
  json d = Design("x");
  d.erase("title");
  ExpectRefused(*s, "write_candidate", Write("A1", Program("drawer-open/B0.json", "A1"), d), "schema-required",
                "/design/title");
  d = Design("x");
  d["parents"] = {"A7"};
  ExpectRefused(*s, "write_candidate", Write("A1", Program("drawer-open/B0.json", "A1"), d), "schema-enum",
                "/design/parents/0");
  d = Design("x");
  d["mood"] = "optimistic";
  ExpectRefused(*s, "write_candidate", Write("A1", Program("drawer-open/B0.json", "A1"), d),
                "schema-additional-property", "/design/mood");
  d = Design("x");
  d["evidence_refs"] = json::array();
  ExpectRefused(*s, "write_candidate", Write("A1", Program("drawer-open/B0.json", "A1"), d), "schema-min-items",
                "/design/evidence_refs");
  ExpectRefused(*s, "write_candidate", Write("A5", Program("drawer-open/B0.json", "A5"), Design("x")), "schema-enum",
                "/candidate");
  ExpectRefused(*s, "check_candidate", {{"candidate", 1}}, "schema-type", "/candidate");
  // Rule violations found after the schema passed name their field too.
  d = Design("x");
  d["required_runtime_fields"] = {"hand_pos", "hand_velocity"};
  ExpectRefused(*s, "write_candidate", Write("A1", Program("drawer-open/B0.json", "A1"), d), "unknown-field",
                "/design/required_runtime_fields/1");
}

TEST_F(SessionTest, CompileDiagnosticsAreDataAndBlockSubmission) {
  auto s = NewSession();
  Ok(*s, "read_bundle", json::object());
  json p = Program("drawer-open/B1.json", "A1");
  p["inputs"][2]["expr"] = "handle_pos - elbow_pos";
  const json w = Ok(*s, "write_candidate", Write("A1", p, Design("broken")));
  EXPECT_FALSE(w.at("compiled").get<bool>());
  ASSERT_FALSE(w.at("diagnostics").empty());
  EXPECT_EQ(w.at("diagnostics")[0].at("rule"), "unknown-field");
  EXPECT_EQ(w.at("diagnostics")[0].at("path"), "/inputs/2/expr");
  ExpectRefused(*s, "check_candidate", {{"candidate", "A1"}}, "does-not-compile");
  ExpectRefused(*s, "submit", {{"candidate", "A1"}}, "does-not-compile");
  // The draft is on disk as written.
  EXPECT_EQ(LoadJson(root_ / "s/candidates/A1/prior.json"), p);
  // A compiling program that reads fields the design omits cannot be submitted.
  json d = Design("undeclared");
  d["required_runtime_fields"] = {"hand_pos"};
  const json w2 = Ok(*s, "write_candidate", Write("A1", Program("drawer-open/B1.json", "A1"), d));
  EXPECT_TRUE(w2.at("compiled").get<bool>());
  EXPECT_EQ(w2.at("version"), 2);
  ASSERT_FALSE(w2.at("warnings").empty());
  EXPECT_EQ(w2.at("warnings")[0].at("rule"), "runtime-field-undeclared");
  Ok(*s, "check_candidate", {{"candidate", "A1"}});
  ExpectRefused(*s, "submit", {{"candidate", "A1"}}, "runtime-field-undeclared");
}

TEST_F(SessionTest, FourthCandidateAndFeedbackBeforeTheInitialThreeAreRefused) {
  auto s = NewSession();
  Ok(*s, "read_bundle", json::object());
  ExpectRefused(*s, "write_candidate", Write("A4", Program("drawer-open/B1.json", "A4"), Design("early", {"A1"})),
                "fourth-candidate-before-feedback", "/candidate");
  ExpectRefused(*s, "get_dev_feedback", json::object(), "feedback-before-initial-submissions");
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A1"}}, "feedback-not-read");
  // Even with A1-A3 frozen, A4 waits for the feedback to be read.
  SubmitInitial(*s);
  EXPECT_EQ(s->phase(), "awaiting-feedback");
  ExpectRefused(*s, "write_candidate", Write("A4", Program("drawer-open/B1.json", "A4"), Design("early", {"A1"})),
                "feedback-not-read");
  ExpectRefused(*s, "submit_invalid", {{"candidate", "A4"}, {"reason", "x"}}, "feedback-not-read");
  EXPECT_TRUE(eval_.requests.empty()) << "no evaluation before get_dev_feedback";
}

TEST_F(SessionTest, InitialCandidatesAreSubmittedInOrderWithoutParents) {
  auto s = NewSession();
  Ok(*s, "read_bundle", json::object());
  ExpectRefused(*s, "write_candidate", Write("A2", Program("drawer-open/B1.json", "A2"), Design("p", {"A1"})),
                "initial-parents-nonempty", "/design/parents");
  Ok(*s, "write_candidate", Write("A2", Program("drawer-open/B1.json", "A2"), Design("second")));
  Ok(*s, "check_candidate", {{"candidate", "A2"}});
  ExpectRefused(*s, "submit", {{"candidate", "A2"}}, "submission-order");
  ExpectRefused(*s, "submit_invalid", {{"candidate", "A3"}, {"reason", "x"}}, "submission-order");
}

TEST_F(SessionTest, EvidenceMustHaveBeenShown) {
  auto s = NewSession();
  const json p = Program("drawer-open/B0.json", "A1");
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x")), "evidence-not-read", "/design/evidence_refs/0");
  Ok(*s, "read_bundle", json::object());
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x", {}, {"bundle", "demo/HH/01:steps 0-40"})),
                "evidence-not-read", "/design/evidence_refs/1");
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x", {}, {"test/LL/00"})), "test-data-forbidden");
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x", {}, {"demo/LL/02"})), "outside-d-n");
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x", {}, {"feedback:A2"})), "evidence-not-read");
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x", {}, {"check:A1"})), "evidence-not-read");
  ExpectRefused(*s, "write_candidate", Write("A1", p, Design("x", {}, {"intuition"})), "unknown-evidence");
  Ok(*s, "read_demo_steps", {{"demo", "demo/HH/01"}, {"count", 5}});
  Ok(*s, "write_candidate", Write("A1", p, Design("x", {}, {"bundle", "demo/HH/01:steps 0-40"})));
}

TEST_F(SessionTest, AtMostThreeChecksPerCandidate) {
  auto s = NewSession();
  Ok(*s, "read_bundle", json::object());
  const json p = Program("drawer-open/B0.json", "A1");
  Ok(*s, "write_candidate", Write("A1", p, Design("state history")));
  ExpectRefused(*s, "submit", {{"candidate", "A1"}}, "not-checked");
  for (int k = 1; k <= 3; ++k) {
    const json c = Ok(*s, "check_candidate", {{"candidate", "A1"}});
    EXPECT_EQ(c.at("check"), k);
    EXPECT_EQ(c.at("checks_left"), 3 - k);
    EXPECT_TRUE(c.at("ok").get<bool>()) << c.dump();
    EXPECT_GT(c.at("report").at("parameters").get<int64_t>(), 0);
    // A new version between checks does not reset the count.
    if (k == 2) Ok(*s, "write_candidate", Write("A1", p, Design("state history, again")));
  }
  ExpectRefused(*s, "check_candidate", {{"candidate", "A1"}}, "check-limit", "/candidate");
  const json file = LoadJson(root_ / "s/candidates/A1/check.json");
  ASSERT_EQ(file.at("checks").size(), 3u);
  EXPECT_EQ(file.at("checks")[2].at("version"), 2);
  // The last check passed on the current version, so it can still be submitted.
  Ok(*s, "submit", {{"candidate", "A1"}});
}

TEST_F(SessionTest, SubmissionFreezesTheCandidate) {
  auto s = NewSession();
  Ok(*s, "read_bundle", json::object());
  Ok(*s, "write_candidate", Write("A1", Program("drawer-open/B1.json", "A1"), Design("relations")));
  Ok(*s, "check_candidate", {{"candidate", "A1"}});
  const json sub = Ok(*s, "submit", {{"candidate", "A1"}});
  EXPECT_EQ(sub.at("status"), "submitted");
  // The recorded hashes are those of the files on disk.
  const fs::path dir = root_ / "s/candidates/A1";
  EXPECT_EQ(sub.at("prior_sha256"), Sha256Hex(ReadFile(dir / "prior.json")));
  EXPECT_EQ(sub.at("design_sha256"), Sha256Hex(ReadFile(dir / "design.json")));
  const json state = LoadJson(root_ / "s/session.json");
  EXPECT_EQ(state.at("candidates").at("A1").at("prior_sha256"), sub.at("prior_sha256"));
  EXPECT_EQ(state.at("candidates").at("A1").at("frozen"), true);
  const std::string before = ReadFile(dir / "prior.json");
  ExpectRefused(*s, "write_candidate", Write("A1", Program("drawer-open/B0.json", "A1"), Design("changed")),
                "candidate-frozen", "/candidate");
  ExpectRefused(*s, "check_candidate", {{"candidate", "A1"}}, "candidate-frozen");
  ExpectRefused(*s, "submit", {{"candidate", "A1"}}, "candidate-frozen");
  ExpectRefused(*s, "submit_invalid", {{"candidate", "A1"}, {"reason", "changed my mind"}}, "candidate-frozen");
  EXPECT_EQ(ReadFile(dir / "prior.json"), before) << "a frozen candidate's files never change";
}

TEST_F(SessionTest, RevisionPhaseRules) {
  auto s = NewSession();
  SubmitInitial(*s);
  const json fb = Ok(*s, "get_dev_feedback", json::object());
  ASSERT_EQ(fb.at("models").size(), 5u);
  EXPECT_EQ(fb.at("models")[0].at("id"), "B0");
  EXPECT_EQ(fb.at("models")[4].at("valid"), false) << "A3 was submitted invalid";
  EXPECT_DOUBLE_EQ(fb.at("models")[3].at("c").get<double>(), 0.8);
  EXPECT_DOUBLE_EQ(fb.at("models")[3].at("e").get<double>(), 0.6);
  EXPECT_EQ(fb.at("rule_selection").at("selected"), "A2");
  for (const auto& r : eval_.requests) EXPECT_NE(r.id, "A3") << "an invalid candidate is never trained";
  // The evaluator saw the frozen programs and the hashes of their files.
  EXPECT_EQ(eval_.requests[0].id, "B0");
  EXPECT_EQ(eval_.requests[0].program_sha256, Sha256Hex(ReadFile(kPriors / kTask / "B0.json")));
  EXPECT_EQ(eval_.requests[2].program_sha256, Sha256Hex(ReadFile(root_ / "s/candidates/A1/prior.json")));
  EXPECT_EQ(eval_.requests[2].id, "A1");
  EXPECT_EQ(eval_.requests[2].program, Program("drawer-open/B1.json", "A1"));
  EXPECT_EQ(eval_.requests[2].n, 2);

  ExpectRefused(*s, "write_candidate", Write("A4", Program("drawer-open/B1.json", "A4"), Design("a4", {"A2"})),
                "q3-not-recorded");
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", "B1"}}, "baseline-not-selectable");
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A4"}}, "not-a-q3-candidate");
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A1"}}, "selection-rule-mismatch", "/candidate");
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", nullptr}}, "selection-rule-mismatch");
  ExpectRefused(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A2"}}, "q3-not-recorded");
  Ok(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A2"}, {"rationale", "best dev OOD"}});
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A2"}}, "selection-recorded");
  ExpectRefused(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A2"}}, "a4-not-submitted");

  ExpectRefused(*s, "write_candidate", Write("A4", Program("drawer-open/B1.json", "A4"), Design("a4")),
                "a4-parents-required", "/design/parents");
  ExpectRefused(*s, "write_candidate", Write("A2", Program("drawer-open/B1.json", "A2"), Design("edit")),
                "candidate-frozen");
  Ok(*s, "write_candidate",
     Write("A4", Program("drawer-open/B1.json", "A4"), Design("a4", {"A1", "A2"}, {"feedback:A2", "check:A1"})));
  Ok(*s, "check_candidate", {{"candidate", "A4"}});
  ExpectRefused(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A4"}}, "a4-not-submitted");
  Ok(*s, "submit", {{"candidate", "A4"}});
  EXPECT_EQ(s->phase(), "awaiting-a4-feedback");
  ExpectRefused(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A4"}}, "feedback-not-read");
  const size_t before = eval_.requests.size();
  const json fb2 = Ok(*s, "get_dev_feedback", json::object());
  EXPECT_EQ(eval_.requests.size(), before + 1) << "only A4 is new";
  ASSERT_EQ(fb2.at("models").size(), 6u);
  EXPECT_EQ(fb2.at("rule_selection").at("selected"), "A4");
  EXPECT_EQ(s->phase(), "final");
  ExpectRefused(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A2"}}, "selection-rule-mismatch");
  const json q4 = Ok(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A4"}});
  EXPECT_EQ(q4.at("rule").at("decided_by"), "score");
  EXPECT_EQ(s->phase(), "complete");
  ExpectRefused(*s, "write_candidate", Write("A4", Program("drawer-open/B1.json", "A4"), Design("a5", {"A1"})),
                "session-complete");
  const json state = LoadJson(root_ / "s/session.json");
  EXPECT_EQ(state.at("selections").at("q3").at("candidate"), "A2");
  EXPECT_EQ(state.at("selections").at("q4").at("candidate"), "A4");
  EXPECT_EQ(state.at("phase"), "complete");
}

TEST_F(SessionTest, AllInvalidSelectsNull) {
  auto s = NewSession();
  for (const char* id : {"A1", "A2", "A3"}) Ok(*s, "submit_invalid", {{"candidate", id}, {"reason", "did not fit"}});
  const json fb = Ok(*s, "get_dev_feedback", json::object());
  EXPECT_TRUE(fb.at("rule_selection").at("selected").is_null());
  ExpectRefused(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A1"}}, "selection-rule-mismatch");
  Ok(*s, "record_selection", {{"slot", "q3"}, {"candidate", nullptr}});
}

TEST_F(SessionTest, EvaluatorFailureIsReportedAndChangesNothing) {
  eval_.results.erase("B1");
  auto s = NewSession();
  SubmitInitial(*s);
  ExpectRefused(*s, "get_dev_feedback", json::object(), "evaluation-failed", "evaluator");
  EXPECT_EQ(s->phase(), "awaiting-feedback");
}

TEST_F(SessionTest, TranscriptRecordsEveryCallAndReplaysIdentically) {
  {
    auto s = NewSession("original");
    SubmitInitial(*s);
    ExpectRefused(*s, "read_demo_steps", {{"demo", "test/HH/01"}}, "test-data-forbidden");
    s->Call("get_dev_feedback", json::object(), CallCost{120, 30, 0.01});
    Ok(*s, "record_selection", {{"slot", "q3"}, {"candidate", "A2"}});
    Ok(*s, "write_candidate", Write("A4", Program("drawer-open/B1.json", "A4"), Design("a4", {"A2"}, {"feedback"})));
    Ok(*s, "check_candidate", {{"candidate", "A4"}});
    Ok(*s, "submit", {{"candidate", "A4"}});
    Ok(*s, "get_dev_feedback", json::object());
    Ok(*s, "record_selection", {{"slot", "q4"}, {"candidate", "A4"}});
  }
  const fs::path transcript = root_ / "original/transcript.jsonl";
  std::ifstream in(transcript);
  std::string line;
  std::vector<json> lines;
  while (std::getline(in, line)) lines.push_back(json::parse(line));
  ASSERT_EQ(lines.size(), 1u + 16u) << "a header and one line per call";
  EXPECT_EQ(lines[0].at("kind"), "session");
  EXPECT_EQ(lines[0].at("n"), 2);
  for (size_t k = 1; k < lines.size(); ++k) {
    EXPECT_EQ(lines[k].at("seq"), static_cast<int>(k));
    EXPECT_GE(lines[k].at("wall_s").get<double>(), 0.0);
    EXPECT_TRUE(lines[k].contains("args") && lines[k].contains("result") && lines[k].contains("cost"));
  }
  EXPECT_EQ(lines[10].at("tool"), "get_dev_feedback");
  EXPECT_EQ(lines[10].at("cost").at("input_tokens"), 120);
  EXPECT_EQ(lines[9].at("result").at("error").at("rule"), "test-data-forbidden");

  // Replay against a fresh session with the same evaluator: identical results.
  FakeEvaluator same = StandardEvaluator();
  {
    DesignSession fresh(Options("replay", &same));
    const ReplayReport r = ReplayTranscript(transcript, fresh);
    EXPECT_EQ(r.calls, 16);
    EXPECT_TRUE(r.ok()) << r.mismatches.size() << " mismatches; first at seq " << r.mismatches[0].seq << " ("
                        << r.mismatches[0].tool << ")";
    EXPECT_EQ(fresh.phase(), "complete");
  }
  EXPECT_EQ(ReadFile(root_ / "original/candidates/A4/prior.json"), ReadFile(root_ / "replay/candidates/A4/prior.json"));
  EXPECT_EQ(LoadJson(root_ / "original/session.json").at("selections"),
            LoadJson(root_ / "replay/session.json").at("selections"));

  // A different evaluator makes the replay diverge, and the report says where.
  FakeEvaluator other = StandardEvaluator();
  other.results["A1"] = FakeEvaluator::Make(10, 5, 1.0, 10);
  DesignSession diverging(Options("replay2", &other));
  const ReplayReport r2 = ReplayTranscript(transcript, diverging);
  ASSERT_FALSE(r2.ok());
  EXPECT_EQ(r2.mismatches[0].seq, 10);
  EXPECT_EQ(r2.mismatches[0].tool, "get_dev_feedback");
}

TEST_F(SessionTest, OptionsAreChecked) {
  SessionOptions o = Options("bad", &eval_);
  o.n = 3;
  EXPECT_THROW(DesignSession{o}, Error);
  o = Options("bad", &eval_);
  o.n = 5;  // the file holds three
  EXPECT_THROW(DesignSession{o}, Error);
  o = Options("bad", &eval_);
  o.task = "door-open";
  EXPECT_THROW(DesignSession{o}, Error);
  { DesignSession first(Options("twice", &eval_)); }
  EXPECT_THROW(DesignSession{Options("twice", &eval_)}, Error) << "an existing session is never overwritten";
}

}  // namespace
}  // namespace appl::agent
