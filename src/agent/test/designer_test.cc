// The embedded designer: on every single-skill task it drives a whole design session
// through the tools alone (no refusal in a normal run), proposes three compiled, checked
// candidates of different families, derives A4 from the feedback (naming its parents) and
// is deterministic.  Real task schemas, expert demonstrations recorded here, a fake
// evaluator (the designer sees only what get_dev_feedback returns).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <cstdlib>
#include <iostream>
#include <set>

#include <unistd.h>

#include "appl/agent/designer.h"
#include "appl/agent/session.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/data/demos.h"
#include "appl/tasks/env.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/agent_fixtures.h"

namespace appl::agent {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kPriors = fs::path(APPL_SOURCE_DIR) / "priors";
constexpr int kN = 2;  // D_2: one LL and one HH demonstration

const char* const kTasks[] = {"pick-place-wall", "assembly", "drawer-open", "door-open", "peg-insert-side", "stick-push"};

// kN expert demonstrations of the task, recorded once per process.
const fs::path& Demos(const std::string& name) { return appl::testing::ExpertDemos(name, kN); }

DevResult Result(int c_successes, int e_successes) {
  DevResult r;
  r.cells = {{"LL", {5, 5}}, {"HH", {5, 5}}, {"LH", {c_successes, 10}}, {"HL", {c_successes, 10}}};
  for (const char* e : {"ELL", "ELH", "EHL", "EHH"}) r.cells[e] = {e_successes, 5};
  r.latency_ms = 1.0;
  r.parameters = 1000;
  return r;
}

using appl::testing::FakeEvaluator;

// A1 best overall but weak on E; A3 best on E.  A4 must combine A1 with A3.
FakeEvaluator FeedbackA() {
  FakeEvaluator f;
  f.results = {{"B0", Result(2, 0)}, {"B1", Result(3, 1)}, {"A1", Result(9, 1)},
               {"A2", Result(6, 1)}, {"A3", Result(4, 3)}, {"A4", Result(9, 3)}};
  return f;
}
// A2 best overall but weak on C; A1 best on C.  A4 must combine A2 with A1.
FakeEvaluator FeedbackB() {
  FakeEvaluator f;
  f.results = {{"B0", Result(2, 0)}, {"B1", Result(3, 1)}, {"A1", Result(5, 0)},
               {"A2", Result(3, 5)}, {"A3", Result(1, 2)}, {"A4", Result(4, 5)}};
  return f;
}

std::vector<json> Calls(const fs::path& transcript) {
  std::vector<json> out;
  std::ifstream in(transcript);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) {
      json j = json::parse(line);
      if (j.at("kind") == "call") out.push_back(j);
    }
  return out;
}

class DesignerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "_" + info->name();
    std::replace(name.begin(), name.end(), '/', '_');
    root_ = fs::temp_directory_path() / ("appl_agent_designer_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  SessionOptions Options(const std::string& task, const std::string& sub, Evaluator* eval) const {
    SessionOptions o;
    o.task = task;
    o.n = kN;
    o.demos = Demos(task);
    o.priors = kPriors;
    o.out_dir = root_ / sub;
    o.evaluator = eval;
    o.designer = "embedded";
    return o;
  }

  fs::path root_;
};

class DesignerTaskTest : public DesignerTest, public ::testing::WithParamInterface<const char*> {};

// Every task: three submitted candidates of three families with distinct programs, a normal
// run without a single refused call, A4 named from its parents, q3 and q4 recorded.
TEST_P(DesignerTaskTest, ThreeFamiliesThroughTheToolsAlone) {
  const std::string task = GetParam();
  FakeEvaluator eval = FeedbackA();
  DesignSession session(Options(task, "s", &eval));
  EmbeddedDesigner designer;
  const DesignerRun run = designer.Run(session);

  EXPECT_EQ(run.refusals, 0) << ::testing::PrintToString(run.refused);
  ASSERT_EQ(run.proposals.size(), 4u);
  std::cout << task << ":";
  for (const auto& p : run.proposals) std::cout << " " << p.candidate << " " << p.family << " (" << p.status << ")";
  std::cout << "\n";
  if (std::getenv("APPL_DESIGNER_DUMP")) {
    std::cout << run.analysis.ToJson().dump() << "\n";
    for (const auto& p : run.proposals) std::cout << p.prior.dump() << "\n" << p.design.dump() << "\n";
  }
  const json state = session.StateJson();
  EXPECT_EQ(state.at("phase"), "complete");
  std::set<std::string> families, program_hashes, prior_hashes;
  const std::set<std::string> known(std::begin(kDesignFamilies), std::end(kDesignFamilies));
  for (int i = 0; i < 3; ++i) {
    const DesignerProposal& p = run.proposals[i];
    const std::string id = kCandidateIds[i];
    EXPECT_EQ(p.candidate, id);
    EXPECT_EQ(p.status, "submitted") << task << " " << id << " (" << p.family << ")";
    const json& c = state.at("candidates").at(id);
    EXPECT_EQ(c.at("status"), "submitted");
    EXPECT_TRUE(c.at("compiled").get<bool>());
    families.insert(p.family);
    EXPECT_TRUE(known.count(p.family)) << p.family;
    program_hashes.insert(c.at("program_sha256").get<std::string>());
    prior_hashes.insert(c.at("prior_sha256").get<std::string>());
    // The family is recorded in design.json, as written to disk.
    const json design = json::parse(ReadFile(session.options().out_dir / "candidates" / id / "design.json"));
    EXPECT_EQ(design.at("title").get<std::string>().rfind("[" + p.family + "]", 0), 0u) << design.at("title");
    EXPECT_EQ(design.at("reusable_regularity").get<std::string>().rfind("family " + p.family + ":", 0), 0u);
    EXPECT_TRUE(design.at("parents").empty());
    // The check passed on the submitted version.
    const json check = json::parse(ReadFile(session.options().out_dir / "candidates" / id / "check.json"));
    EXPECT_TRUE(check.at("checks").back().at("ok").get<bool>());
  }
  EXPECT_EQ(families.size(), 3u) << task;
  EXPECT_EQ(program_hashes.size(), 3u) << task;
  EXPECT_EQ(prior_hashes.size(), 3u) << task;

  // A4 names its parents and was submitted after the feedback; q3 and q4 are the rule's.
  const DesignerProposal& a4 = run.proposals[3];
  EXPECT_EQ(a4.candidate, "A4");
  EXPECT_FALSE(a4.parents.empty());
  EXPECT_EQ(a4.design.at("parents"), json(a4.parents));
  EXPECT_EQ(a4.status, "submitted") << task << " A4 (" << a4.family << ")";
  EXPECT_EQ(state.at("selections").at("q3").at("candidate"), "A1");
  EXPECT_EQ(state.at("selections").at("q4").at("candidate"), "A4");

  // Only the session's tools, only D_N's demonstrations, and every call accepted.
  const std::set<std::string> allowed = {"read_bundle", "read_demo_steps", "write_candidate", "check_candidate",
                                         "submit", "submit_invalid", "get_dev_feedback", "record_selection"};
  std::set<std::string> demos_read;
  for (const json& call : Calls(session.transcript_path())) {
    EXPECT_TRUE(allowed.count(call.at("tool").get<std::string>())) << call.at("tool");
    EXPECT_TRUE(call.at("result").at("ok").get<bool>()) << call.dump().substr(0, 600);
    if (call.at("tool") == "read_demo_steps") demos_read.insert(call.at("args").at("demo").get<std::string>());
  }
  EXPECT_EQ(demos_read.size(), static_cast<size_t>(kN));
  for (const auto& d : state.at("demos")) EXPECT_TRUE(demos_read.count(d.get<std::string>()));
  // The evaluator saw B0, B1, A1-A3, then A4 — and nothing was evaluated twice.
  std::vector<std::string> requested;
  for (const auto& r : eval.requests) requested.push_back(r.id);
  EXPECT_EQ(requested, (std::vector<std::string>{"B0", "B1", "A1", "A2", "A3", "A4"}));
}

INSTANTIATE_TEST_SUITE_P(AllTasks, DesignerTaskTest, ::testing::ValuesIn(kTasks),
                         [](const auto& info) {
                           std::string n = info.param;
                           std::replace(n.begin(), n.end(), '-', '_');
                           return n;
                         });

// What the analysis finds on tasks whose structure is known.
TEST_F(DesignerTest, AnalysisFindsTheMovedObjectAndTheMechanismFrame) {
  FakeEvaluator eval = FeedbackA();
  DesignSession session(Options("drawer-open", "s", &eval));
  EmbeddedDesigner designer;
  DesignerRun run;
  designer.ProposeInitial(session, run);
  const DemoAnalysis& a = run.analysis;
  EXPECT_EQ(a.moved, "handle_pos");
  EXPECT_EQ(a.approached, "handle_pos");
  EXPECT_EQ(a.yaw_field, "cabinet_yaw");
  EXPECT_EQ(a.yaw_origin, "cabinet_pos");
  EXPECT_TRUE(a.frame_regular) << a.ToJson().dump();
  EXPECT_LT(a.spread_frame, a.spread_world);
  EXPECT_EQ(run.proposals.front().family, "task-frame") << a.ToJson().dump();
  EXPECT_EQ(session.phase(), "awaiting-feedback");
}

TEST_F(DesignerTest, AnalysisFlagsCoVaryingIndependentFactors) {
  FakeEvaluator eval = FeedbackA();
  DesignSession session(Options("assembly", "s", &eval));
  EmbeddedDesigner designer;
  DesignerRun run;
  designer.ProposeInitial(session, run);
  const DemoAnalysis& a = run.analysis;
  bool goal_spurious = false, ring_coupled = false;
  for (const auto& p : a.pairs) {
    if ((p.a == "goal_pos" || p.b == "goal_pos") && !p.coupled) goal_spurious = true;
    if (((p.a == "wrench_pos" && p.b == "ring_pos") || (p.a == "ring_pos" && p.b == "wrench_pos")) && p.coupled)
      ring_coupled = true;
  }
  EXPECT_TRUE(goal_spurious) << a.ToJson().dump();  // nut x and peg x co-vary in LL/HH
  EXPECT_TRUE(ring_coupled) << a.ToJson().dump();   // one rigid body
  EXPECT_TRUE(a.grasps);
  EXPECT_FALSE(a.frame_regular);
  // The coverage gap of every design names the co-varying factors.
  for (const auto& p : run.proposals)
    EXPECT_NE(p.design.at("coverage_gap").get<std::string>().find("independent factors"), std::string::npos);
}

// Same D_N and same feedback: byte-identical transcripts apart from the wall times.
TEST_F(DesignerTest, Deterministic) {
  std::vector<std::vector<json>> runs;
  for (const char* sub : {"one", "two"}) {
    FakeEvaluator eval = FeedbackA();
    DesignSession session(Options("door-open", sub, &eval));
    EmbeddedDesigner().Run(session);
    std::vector<json> calls = Calls(session.transcript_path());
    for (auto& c : calls) c.erase("wall_s");
    runs.push_back(calls);
  }
  ASSERT_EQ(runs[0].size(), runs[1].size());
  for (size_t i = 0; i < runs[0].size(); ++i) EXPECT_EQ(runs[0][i].dump(), runs[1][i].dump()) << "call " << i;
  EXPECT_GT(runs[0].size(), 10u);
  // The transcript replays call by call into a fresh session.
  FakeEvaluator eval = FeedbackA();
  DesignSession fresh(Options("door-open", "replay", &eval));
  const ReplayReport report = ReplayTranscript(root_ / "one" / "transcript.jsonl", fresh);
  EXPECT_TRUE(report.ok()) << report.mismatches.size() << " mismatches";
  EXPECT_EQ(report.calls, static_cast<int>(runs[0].size()));
  EXPECT_EQ(fresh.phase(), "complete");
}

// A4 follows the feedback: the best parent by the frozen score, then the parent that does
// best on the best one's weaker cell group.
TEST_F(DesignerTest, A4ReactsToTheFeedback) {
  std::map<std::string, DesignerRun> runs;
  for (const char* which : {"A", "B"}) {
    FakeEvaluator eval = std::string(which) == "A" ? FeedbackA() : FeedbackB();
    DesignSession session(Options("drawer-open", which, &eval));
    runs[which] = EmbeddedDesigner().Run(session);
    EXPECT_EQ(runs[which].refusals, 0);
  }
  const DesignerProposal& a = runs["A"].proposals[3];
  const DesignerProposal& b = runs["B"].proposals[3];
  EXPECT_EQ(a.parents, (std::vector<std::string>{"A1", "A3"}));  // A1 best; weak on E; A3 best on E
  EXPECT_EQ(b.parents, (std::vector<std::string>{"A2", "A1"}));  // A2 best; weak on C; A1 best on C
  EXPECT_NE(a.prior, b.prior);
  EXPECT_NE(a.family, b.family);
  // The initial proposals did not depend on the feedback.
  for (int i = 0; i < 3; ++i) EXPECT_EQ(runs["A"].proposals[i].prior, runs["B"].proposals[i].prior);
  // The change summary states what the feedback showed.
  const std::string ca = a.design.at("change_summary");
  EXPECT_NE(ca.find("E (extrapolated)"), std::string::npos) << ca;
  const std::string cb = b.design.at("change_summary");
  EXPECT_NE(cb.find("C (recombined)"), std::string::npos) << cb;
  EXPECT_EQ(runs["B"].q3, json("A2"));
  int feedback_refs = 0;
  for (const auto& ref : a.design.at("evidence_refs")) feedback_refs += ref.get<std::string>().rfind("feedback:", 0) == 0;
  EXPECT_GE(feedback_refs, 2);
}

// Revise without ProposeInitial is an error, not undefined behaviour.
TEST_F(DesignerTest, ReviseNeedsTheInitialProposals) {
  FakeEvaluator eval = FeedbackA();
  DesignSession session(Options("drawer-open", "s", &eval));
  DesignerRun run;
  EXPECT_THROW(EmbeddedDesigner().Revise(session, run), Error);
  EXPECT_EQ(session.phase(), "initial");
}

}  // namespace
}  // namespace appl::agent
