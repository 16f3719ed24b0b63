// The LLM designer against a local Chat Completions server that the test starts itself
// (POSIX sockets on 127.0.0.1, an ephemeral port, one thread per connection) and that
// answers with scripted responses in the wire format of the real services.  Covers a
// whole design session (A1-A3, feedback, q3, A4, q4), the tolerant reader (arguments as
// object or string, missing ids, legacy and embedded calls), retries on 429/5xx and
// timeouts, the request budget, malformed and schema-violating arguments, repeated
// failures, record and replay (equal artifacts; divergence named), and that the key never
// reaches a file.  The server and the reply builders are in llm_wire.h; the tests that
// need no server are in llm_parse_test.cc.
#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "appl/agent/backend.h"
#include "appl/agent/llm.h"
#include "appl/agent/session.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/data/demos.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/agent_fixtures.h"
#include "llm_wire.h"

namespace appl::agent {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using llm_testing::Call;
using llm_testing::Completion;
using llm_testing::ExpectPaired;
using llm_testing::Received;
using llm_testing::Reply;
using llm_testing::Scripted;
using llm_testing::ScriptServer;
using llm_testing::Text;

const fs::path kPriors = fs::path(APPL_SOURCE_DIR) / "priors";
const char* kTask = "drawer-open";
const char* kKey = "sk-appl-test-3f9c2e7d51a0";

// --------------------------------------------------------------- the session's inputs

const fs::path& Demos() { return appl::testing::ExpertDemos(kTask, 3); }

using appl::testing::FakeEvaluator;

FakeEvaluator StandardEvaluator() {
  FakeEvaluator f;
  f.results["B0"] = FakeEvaluator::Make(2, 0, 1.0, 1000);
  f.results["B1"] = FakeEvaluator::Make(4, 1, 1.1, 1100);
  f.results["A1"] = FakeEvaluator::Make(6, 2, 1.2, 1200);  // score 0.5
  f.results["A2"] = FakeEvaluator::Make(8, 3, 1.3, 1300);  // score 0.7: q3
  f.results["A4"] = FakeEvaluator::Make(9, 4, 1.3, 1250);  // score 0.85: q4
  return f;
}

json LoadJson(const fs::path& p) { return json::parse(ReadFile(p)); }

json Program(const std::string& file, const std::string& id) {
  json p = LoadJson(kPriors / file);
  p["id"] = std::string(kTask) + "." + id;
  return p;
}

json Design(const std::string& title, std::vector<std::string> parents, std::vector<std::string> evidence) {
  std::vector<std::string> fields;
  for (const auto& f : tasks::FindSingleSkillTask(kTask).info().schema.fields()) fields.push_back(f.name);
  return {{"title", title},
          {"coverage_gap", "the handle moves with the cabinet; world coordinates of the hand do not transfer"},
          {"reusable_regularity", "the approach is regular relative to the handle"},
          {"dependencies_preserved", {"hand to handle"}},
          {"evidence_refs", evidence},
          {"expected_failure_signature", "misses the handle outside the demonstrated yaw range"},
          {"required_runtime_fields", fields},
          {"training_only_targets", json::array()},
          {"parents", parents},
          {"change_summary", parents.empty() ? "initial proposal" : "A2's residual moves with B1's relations"}};
}

json Write(const std::string& id, const std::string& file, const json& design) {
  return {{"candidate", id}, {"prior", Program(file, id)}, {"design", design}};
}

// A whole session in 9 replies: arguments as strings and as objects, a missing id, the
// notebook, several calls per reply, a 429 before the third reply.
std::vector<Scripted> FullScript() {
  const std::vector<std::string> ev = {"bundle:statistics", "demo/LL/00:steps 0-4"};
  std::vector<Scripted> s;
  s.push_back(Reply({Call("call_a", "read_bundle", json::object())}));
  s.push_back(Reply({Call("call_b", kNotebookTool, {{"text", "handle moves with the cabinet"}}, true),
                     Call("", "read_demo_steps", {{"demo", "demo/LL/00"}, {"count", 5}, {"fields", {"hand_pos", "handle_pos"}}}, true)}));
  s.push_back({429, R"({"error": {"message": "rate limited", "type": "rate_limit_exceeded"}})", 0, {"Retry-After: 0"}});
  s.push_back(Reply({Call("call_c", "write_candidate", Write("A1", "drawer-open/B1.json", Design("relations", {}, ev))),
                     Call("call_d", "check_candidate", {{"candidate", "A1"}}),
                     Call("call_e", "submit", {{"candidate", "A1"}})}));
  s.push_back(Reply({Call("call_f", "write_candidate",
                          Write("A2", "examples/drawer-open.residual.json", Design("residual", {}, ev))),
                     Call("call_g", "check_candidate", {{"candidate", "A2"}}),
                     Call("call_h", "submit", {{"candidate", "A2"}})}));
  s.push_back(Reply({Call("call_i", "submit_invalid", {{"candidate", "A3"}, {"reason", "no third idea fits"}})}));
  s.push_back(Reply({Call("call_j", "get_dev_feedback", json::object())}, "stop"));  // "stop" with tool calls
  s.push_back(Reply({Call("call_k", "record_selection", {{"slot", "q3"}, {"candidate", "A2"}}),
                     Call("call_l", "write_candidate",
                          Write("A4", "drawer-open/B1.json",
                                Design("relations after feedback", {"A2"}, {"bundle:statistics", "feedback:A2"}))),
                     Call("call_m", "check_candidate", {{"candidate", "A4"}}),
                     Call("call_n", "submit", {{"candidate", "A4"}})}));
  s.push_back(Reply({Call("call_o", "get_dev_feedback", json::object())}));
  s.push_back(Reply({Call("call_p", "record_selection", {{"slot", "q4"}, {"candidate", "A4"}})}));
  return s;
}

std::string WithoutWall(const std::string& text) {
  std::string out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    json j = json::parse(line);
    j.erase("wall_s");
    out += j.dump() + "\n";
  }
  return out;
}

class LlmTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // The local server must be reached directly, whatever proxy the environment names.
    ::setenv("NO_PROXY", "127.0.0.1,localhost", 1);
    ::setenv("no_proxy", "127.0.0.1,localhost", 1);
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() / (std::string("appl_agent_llm_") + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    eval_ = StandardEvaluator();
  }
  void TearDown() override { fs::remove_all(root_); }

  SessionOptions Options(const std::string& sub, Evaluator* eval, const std::string& designer = "llm:test-model") {
    SessionOptions o;
    o.task = kTask;
    o.n = 2;
    o.demos = Demos();
    o.priors = kPriors;
    o.out_dir = root_ / sub;
    o.evaluator = eval;
    o.designer = designer;
    o.max_rows_per_call = 50;
    return o;
  }

  LlmOptions Llm(const std::string& base_url) {
    LlmOptions o;
    o.base_url = base_url;
    o.model = "test-model";
    o.api_key = kKey;
    o.request_timeout_s = 5;
    o.connect_timeout_s = 2;
    o.max_retries = 3;
    o.backoff_initial_s = 0.5;
    o.backoff_max_s = 4;
    o.jitter_seed = 7;
    o.sleep = [this](double s) { slept_.push_back(s); };
    return o;
  }

  fs::path root_;
  FakeEvaluator eval_;
  std::vector<double> slept_;
};

// ------------------------------------------------------------------------------ tests

TEST_F(LlmTest, FullSessionThroughTheProtocol) {
  ScriptServer server(FullScript());
  DesignSession session(Options("rec", &eval_));
  LlmOptions o = Llm(server.base_url());
  o.usd_per_mtok_input = 2;
  o.usd_per_mtok_output = 8;
  const LlmRun run = LlmDesigner(o).Run(session);

  EXPECT_EQ(run.stop_reason, "complete") << run.stop_detail;
  EXPECT_NEAR(run.usd, (9000 * 2 + 450 * 8) / 1e6, 1e-12);
  EXPECT_EQ(session.phase(), "complete");
  EXPECT_EQ(run.requests, 9) << "no request after q4";
  EXPECT_EQ(run.attempts, 10) << "one retry after the 429";
  EXPECT_EQ(run.retries, 1);
  ASSERT_EQ(slept_.size(), 1u);
  EXPECT_GE(slept_[0], 0.25);
  EXPECT_LE(slept_[0], 0.5);
  EXPECT_EQ(run.refusals, 0) << ::testing::PrintToString(run.refused);
  EXPECT_EQ(run.rejected, 0);
  EXPECT_EQ(run.tool_calls, 16);
  EXPECT_EQ(run.notebook_writes, 1);
  EXPECT_EQ(run.prompt_tokens, 9000);
  EXPECT_EQ(run.completion_tokens, 450);
  EXPECT_EQ(server.left(), 0u);

  const json state = session.StateJson();
  EXPECT_EQ(state.at("selections").at("q3").at("candidate"), "A2");
  EXPECT_EQ(state.at("selections").at("q4").at("candidate"), "A4");
  EXPECT_EQ(state.at("candidates").at("A3").at("status"), "invalid");
  EXPECT_EQ(state.at("candidates").at("A4").at("status"), "submitted");

  const std::vector<Received> got = server.received();
  ASSERT_EQ(got.size(), 10u);
  for (const auto& r : got) {
    EXPECT_EQ(r.method, "POST");
    EXPECT_EQ(r.path, "/v1/chat/completions");
    EXPECT_EQ(r.headers.at("authorization"), std::string("Bearer ") + kKey);
    EXPECT_EQ(r.headers.at("content-type"), "application/json");
  }
  EXPECT_EQ(got[2].body, got[3].body) << "a retry resends the same request";
  const json first = got[0].Json();
  EXPECT_EQ(first.at("model"), "test-model");
  EXPECT_EQ(first.at("tool_choice"), "auto");
  EXPECT_EQ(first.at("temperature"), 0);
  EXPECT_EQ(first.at("max_tokens"), 4096);
  EXPECT_EQ(first.at("messages")[0].at("role"), "system");
  EXPECT_EQ(first.at("messages")[0].at("content"), DesignerPrompt());
  // The session's tools plus the notebook, each a function with its schema.
  std::map<std::string, json> tools;
  for (const auto& t : first.at("tools")) {
    EXPECT_EQ(t.at("type"), "function");
    tools[t.at("function").at("name").get<std::string>()] = t.at("function").at("parameters");
  }
  EXPECT_EQ(tools.size(), 10u);
  for (const auto& t : session.DescribeTools()) EXPECT_EQ(tools.at(t.at("name").get<std::string>()), t.at("schema"));
  EXPECT_TRUE(tools.count(kNotebookTool));

  for (size_t i = 1; i < got.size(); ++i) ExpectPaired(got[i].Json().at("messages"));
  // The call without an id got a deterministic one, and its result carries it.
  const json third = got[2].Json().at("messages");
  bool synthesized = false;
  for (const auto& m : third)
    if (m.at("role") == "tool" && m.at("tool_call_id") == "call_1_1") {
      synthesized = true;
      const json result = json::parse(m.at("content").get<std::string>());
      EXPECT_TRUE(result.at("ok").get<bool>());
      EXPECT_EQ(result.at("value").at("rows").size(), 5u);
    }
  EXPECT_TRUE(synthesized) << third.dump().substr(0, 2000);
  // The notebook travels in the first user message.
  EXPECT_NE(got[9].Json().at("messages")[1].at("content").get<std::string>().find("handle moves with the cabinet"),
            std::string::npos);

  // llm.jsonl: a header naming the prompt's hash, one exchange per request, an end line.
  std::ifstream in(session.options().out_dir / "llm.jsonl");
  std::vector<json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(json::parse(line));
  ASSERT_EQ(lines.size(), 11u);
  EXPECT_EQ(lines[0].at("kind"), "header");
  EXPECT_EQ(lines[0].at("prompt_sha256"), Sha256Hex(ReadFile(fs::path(APPL_SOURCE_DIR) / "prompts/designer.md")));
  EXPECT_EQ(lines[0].at("prompt_sha256"), DesignerPromptSha256());
  for (int i = 0; i < 9; ++i) {
    EXPECT_EQ(lines[1 + i].at("kind"), "exchange");
    EXPECT_EQ(lines[1 + i].at("index"), i);
    EXPECT_EQ(lines[1 + i].at("request"), got[i < 3 ? i : i + 1].Json());
    EXPECT_EQ(lines[1 + i].at("request_sha256"), Sha256Hex(got[i < 3 ? i : i + 1].body));
  }
  EXPECT_EQ(lines[3].at("attempts").size(), 2u);
  EXPECT_EQ(lines[3].at("attempts")[0].at("status"), 429);
  EXPECT_EQ(lines[10].at("kind"), "end");
  EXPECT_EQ(lines[10].at("stop_reason"), "complete");
  // Tokens reach the session transcript through the call costs.
  std::ifstream st(session.transcript_path());
  int64_t in_tokens = 0, out_tokens = 0;
  double usd = 0;
  for (std::string line; std::getline(st, line);) {
    const json j = json::parse(line);
    if (j.at("kind") != "call") continue;
    in_tokens += j.at("cost").at("input_tokens").get<int64_t>();
    out_tokens += j.at("cost").at("output_tokens").get<int64_t>();
    usd += j.at("cost").at("usd").get<double>();
  }
  EXPECT_EQ(in_tokens, 9000);
  EXPECT_EQ(out_tokens, 450);
  EXPECT_NEAR(usd, run.usd, 1e-12);
}

TEST_F(LlmTest, TheKeyNeverReachesAFile) {
  fs::create_directories(root_);
  // A server that echoes the key back in a reply: it must not reach llm.jsonl either.
  std::vector<Scripted> script = FullScript();
  json first = json::parse(script[0].body);
  first["choices"][0]["message"]["content"] = std::string("authorized as ") + kKey;
  script[0].body = first.dump();
  ScriptServer server(script);
  {
    DesignSession session(Options("rec", &eval_));
    LlmOptions o = Llm(server.base_url());
    const LlmRun run = LlmDesigner(o).Run(session);
    ASSERT_EQ(run.stop_reason, "complete");
  }
  ASSERT_EQ(server.received()[0].headers.at("authorization"), std::string("Bearer ") + kKey) << "the key was used";
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(root_)) {
    if (!e.is_regular_file()) continue;
    ++files;
    EXPECT_EQ(ReadFile(e.path()).find(kKey), std::string::npos) << e.path();
  }
  EXPECT_GE(files, 10);
}

TEST_F(LlmTest, ReplayReproducesTheArtifactsWithoutTheModel) {
  {
    ScriptServer server(FullScript());
    DesignSession session(Options("rec", &eval_));
    ASSERT_EQ(LlmDesigner(Llm(server.base_url())).Run(session).stop_reason, "complete");
  }
  // No server: a closed port, no key, no model (taken from the transcript).
  LlmOptions o = Llm("http://127.0.0.1:9/v1");
  o.api_key.clear();
  o.model.clear();
  FakeEvaluator eval = StandardEvaluator();
  DesignerBackendOptions b;
  b.agent = "llm";
  b.llm = o;
  b.replay = root_ / "rec/llm.jsonl";
  EXPECT_EQ(b.SessionDesignerName(), "llm:test-model");
  DesignSession session(Options("rep", &eval, b.SessionDesignerName()));
  const DesignerSummary s = RunDesigner(session, b);
  EXPECT_EQ(s.stop_reason, "complete");
  EXPECT_EQ(s.requests, 9);
  EXPECT_EQ(s.retries, 0);
  EXPECT_EQ(s.input_tokens, 9000);
  EXPECT_EQ(s.model, "test-model");
  EXPECT_EQ(s.refusals, 0);

  for (const char* id : {"A1", "A2", "A3", "A4"})
    for (const char* f : {"prior.json", "design.json", "check.json"}) {
      const fs::path a = root_ / "rec/candidates" / id / f, r = root_ / "rep/candidates" / id / f;
      ASSERT_EQ(fs::exists(a), fs::exists(r)) << a;
      if (fs::exists(a)) {
        EXPECT_EQ(ReadFile(a), ReadFile(r)) << a;
      }
    }
  EXPECT_EQ(ReadFile(root_ / "rec/session.json"), ReadFile(root_ / "rep/session.json"));
  EXPECT_EQ(WithoutWall(ReadFile(root_ / "rec/transcript.jsonl")), WithoutWall(ReadFile(root_ / "rep/transcript.jsonl")));
  // The replay's own llm.jsonl holds the same requests and responses.
  std::ifstream a(root_ / "rec/llm.jsonl"), r(root_ / "rep/llm.jsonl");
  std::string la, lr;
  int exchanges = 0;
  while (std::getline(a, la) && std::getline(r, lr)) {
    const json ja = json::parse(la), jr = json::parse(lr);
    if (ja.at("kind") == "exchange") {
      ++exchanges;
      EXPECT_EQ(ja.at("request_sha256"), jr.at("request_sha256"));
      EXPECT_EQ(ja.at("response"), jr.at("response"));
      EXPECT_TRUE(jr.at("replayed").get<bool>());
    }
  }
  EXPECT_EQ(exchanges, 9);
}

TEST_F(LlmTest, ReplayDivergenceNamesTheRequestAndTheField) {
  {
    ScriptServer server(FullScript());
    DesignSession session(Options("rec", &eval_));
    ASSERT_EQ(LlmDesigner(Llm(server.base_url())).Run(session).stop_reason, "complete");
  }
  // Other feedback for A1: the result of get_dev_feedback (answered in request 6) differs.
  FakeEvaluator other = StandardEvaluator();
  other.results["A1"] = FakeEvaluator::Make(7, 2, 1.2, 1200);
  DesignSession session(Options("rep", &other));
  LlmOptions o = Llm("http://127.0.0.1:9/v1");
  try {
    LlmDesigner(o, root_ / "rec/llm.jsonl").Run(session);
    FAIL() << "the replay did not notice the divergence";
  } catch (const LlmReplayDivergence& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("request 6 differs"), std::string::npos) << what;
    EXPECT_NE(what.find("field /messages/"), std::string::npos) << what;
    EXPECT_NE(what.find("/content"), std::string::npos) << what;
  }
  // A transcript recorded with another prompt is refused up front, naming the prompt.
  {
    std::ifstream in(root_ / "rec/llm.jsonl");
    std::string text, line;
    bool first = true;
    while (std::getline(in, line)) {
      if (first) {
        json h = json::parse(line);
        h["prompt_sha256"] = std::string(64, '0');
        line = h.dump();
        first = false;
      }
      text += line + "\n";
    }
    WriteFileAtomic(root_ / "other-prompt.jsonl", text);
    DesignSession s3(Options("rep3", &eval_));
    try {
      LlmDesigner(o, root_ / "other-prompt.jsonl").Run(s3);
      FAIL() << "a transcript of another prompt was replayed";
    } catch (const LlmReplayDivergence& e) {
      EXPECT_NE(std::string(e.what()).find("designer prompt sha256 0000"), std::string::npos) << e.what();
    }
  }
  // Another model diverges at the first request, at /model.
  DesignSession again(Options("rep2", &eval_));
  o.model = "other-model";
  try {
    LlmDesigner(o, root_ / "rec/llm.jsonl").Run(again);
    FAIL() << "a replay under another model was accepted";
  } catch (const LlmReplayDivergence& e) {
    EXPECT_NE(std::string(e.what()).find("request 0 differs from the recorded one at field /model"), std::string::npos)
        << e.what();
  }
}

TEST_F(LlmTest, AnInterruptedSessionResumesFromItsTranscript) {
  // The uninterrupted session, for comparison.
  const std::vector<Scripted> full = FullScript();
  std::vector<Received> uninterrupted;
  {
    ScriptServer server(full);
    DesignSession session(Options("rec", &eval_));
    ASSERT_EQ(LlmDesigner(Llm(server.base_url())).Run(session).stop_reason, "complete");
    uninterrupted = server.received();
  }
  // The same session cut off after 4 requests (script entries 0-4: a 429 among them).
  {
    ScriptServer server(full);
    DesignSession session(Options("cut", &eval_));
    LlmOptions o = Llm(server.base_url());
    o.max_requests = 4;
    ASSERT_EQ(LlmDesigner(o).Run(session).stop_reason, "request-budget");
  }
  // A plain replay of it stops where the recording ends ...
  {
    DesignSession session(Options("replay-only", &eval_));
    try {
      LlmDesigner(Llm("http://127.0.0.1:9/v1"), root_ / "cut/llm.jsonl").Run(session);
      FAIL() << "a replay past the end of its recording was accepted";
    } catch (const LlmReplayDivergence& e) {
      EXPECT_NE(std::string(e.what()).find("request 4 was not recorded (the transcript holds 4 requests)"),
                std::string::npos)
          << e.what();
    }
  }
  // ... and a resumed one answers the 4 from the recording and asks the model for the rest.
  ScriptServer rest(std::vector<Scripted>(full.begin() + 5, full.end()));
  DesignSession session(Options("resumed", &eval_));
  LlmOptions o = Llm(rest.base_url());
  o.resume = true;
  const LlmRun run = LlmDesigner(o, root_ / "cut/llm.jsonl").Run(session);
  EXPECT_EQ(run.stop_reason, "complete") << run.stop_detail;
  EXPECT_EQ(run.requests, 9);
  EXPECT_EQ(run.replayed, 4);
  const std::vector<Received> got = rest.received();
  ASSERT_EQ(got.size(), 5u);
  for (size_t k = 0; k < got.size(); ++k)
    EXPECT_EQ(got[k].body, uninterrupted[5 + k].body) << "resumed request " << 4 + k << " differs";
  EXPECT_EQ(ReadFile(root_ / "rec/session.json"), ReadFile(root_ / "resumed/session.json"));
  EXPECT_EQ(WithoutWall(ReadFile(root_ / "rec/transcript.jsonl")),
            WithoutWall(ReadFile(root_ / "resumed/transcript.jsonl")));
}

TEST_F(LlmTest, MalformedAndSchemaViolatingArgumentsAreAnsweredWithTheSchema) {
  ScriptServer broken({
      {200, Completion({{"role", "assistant"},
                        {"content", nullptr},
                        {"tool_calls",
                         {{{"id", "c1"},
                           {"type", "function"},
                           {"function", {{"name", "read_demo_steps"}, {"arguments", "{\"demo\": \"demo/LL/00\", "}}}}}}})
                .dump()},
      Reply({Call("c2", "read_demo_steps", {{"demo", 5}})}),
      Reply({Call("c3", "read_demo_steps", {{"demo", 5}})}),
      Reply({Call("c4", "read_bundle", json::object()), Call("c5", "read_test_results", json::object())}),
  });
  DesignSession session(Options("s", &eval_));
  LlmOptions o = Llm(broken.base_url());
  o.max_requests = 4;
  const LlmRun run = LlmDesigner(o).Run(session);
  EXPECT_EQ(run.stop_reason, "request-budget");
  EXPECT_EQ(run.requests, 4);
  EXPECT_EQ(run.rejected, 1) << "the malformed call never reached the session";
  EXPECT_EQ(run.refusals, 3) << "two schema refusals and an unknown tool";
  EXPECT_EQ(run.repeated, 1);
  EXPECT_EQ(run.tool_calls, 4);

  const json schema = session.toolbox().Spec("read_demo_steps").schema;
  auto last_tool = [&](size_t request) {
    const json m = broken.received().at(request).Json().at("messages");
    return m.back();
  };
  const json r1 = last_tool(1);
  EXPECT_EQ(r1.at("tool_call_id"), "c1");
  const json e1 = json::parse(r1.at("content").get<std::string>());
  EXPECT_FALSE(e1.at("ok").get<bool>());
  EXPECT_EQ(e1.at("error").at("rule"), "malformed-json");
  EXPECT_EQ(e1.at("schema"), schema);
  const json e2 = json::parse(last_tool(2).at("content").get<std::string>());
  EXPECT_EQ(e2.at("error").at("rule"), "schema-type");
  EXPECT_EQ(e2.at("error").at("field"), "/demo");
  EXPECT_EQ(e2.at("schema"), schema);
  EXPECT_FALSE(e2.contains("repeated"));
  const json e3 = json::parse(last_tool(3).at("content").get<std::string>());
  EXPECT_EQ(e3.at("repeated"), 2);
  EXPECT_NE(e3.at("notice").get<std::string>().find("failed 2 times"), std::string::npos);
  // The repair went through; the unknown tool was refused by the session.
  std::ifstream st(session.transcript_path());
  std::vector<json> calls;
  for (std::string line; std::getline(st, line);) {
    const json j = json::parse(line);
    if (j.at("kind") == "call") calls.push_back(j);
  }
  ASSERT_EQ(calls.size(), 4u);
  EXPECT_EQ(calls[2].at("tool"), "read_bundle");
  EXPECT_TRUE(calls[2].at("result").at("ok").get<bool>());
  EXPECT_EQ(calls[3].at("result").at("error").at("rule"), "unknown-tool");
}

TEST_F(LlmTest, RepeatedFailuresEndTheSession) {
  std::vector<Scripted> script;
  for (int i = 0; i < 6; ++i) script.push_back(Reply({Call("c" + std::to_string(i), "submit", {{"candidate", "A1"}})}));
  ScriptServer server(script);
  DesignSession session(Options("s", &eval_));
  LlmOptions o = Llm(server.base_url());
  o.max_repeated_failures = 3;
  const LlmRun run = LlmDesigner(o).Run(session);
  EXPECT_EQ(run.stop_reason, "repeated-failures");
  EXPECT_EQ(run.requests, 3);
  EXPECT_NE(run.stop_detail.find("not-written"), std::string::npos) << run.stop_detail;
}

TEST_F(LlmTest, RetriesBackOffDeterministicallyAndAreBounded) {
  const std::string ok = Completion({{"role", "assistant"}, {"content", "hello"}}, "stop").dump();
  auto run_client = [&](std::vector<Scripted> script, int max_retries, std::vector<double>* waits) {
    ScriptServer server(std::move(script));
    LlmOptions o = Llm(server.base_url());
    o.max_retries = max_retries;
    std::vector<double> slept;
    o.sleep = [&](double s) { slept.push_back(s); };
    fs::create_directories(root_);
    ChatClient client(o, root_ / ("c" + std::to_string(slept_.size()) + ".jsonl"), json::object());
    slept_.push_back(0);
    ChatReply r = client.Complete(json::array({{{"role", "user"}, {"content", "hi"}}}), json::array());
    *waits = slept;
    EXPECT_EQ(client.waits(), slept);
    return std::make_pair(r, client.attempts());
  };
  std::vector<double> w1, w2;
  const auto [r1, a1] = run_client({{429, "{}"}, {503, "oops"}, {500, "{}"}, {200, ok}}, 3, &w1);
  EXPECT_EQ(r1.content, "hello");
  EXPECT_EQ(a1, 4);
  ASSERT_EQ(w1.size(), 3u);
  for (size_t k = 0; k < w1.size(); ++k) {  // 0.5 · 2^k, jittered into [half, full), capped at 4
    const double base = std::min(4.0, 0.5 * std::pow(2.0, static_cast<double>(k)));
    EXPECT_GE(w1[k], 0.5 * base);
    EXPECT_LE(w1[k], base);
  }
  run_client({{429, "{}"}, {503, "oops"}, {500, "{}"}, {200, ok}}, 3, &w2);
  EXPECT_EQ(w1, w2) << "same seed, same waits";

  // Bounded: every attempt fails, the client gives up after 1 + max_retries.
  {
    ScriptServer server({{429, "{}"}, {429, "{}"}, {429, "{}"}, {200, ok}});
    LlmOptions o = Llm(server.base_url());
    o.max_retries = 2;
    ChatClient client(o, root_ / "bounded.jsonl", json::object());
    EXPECT_THROW(client.Complete(json::array({{{"role", "user"}, {"content", "hi"}}}), json::array()), LlmUnavailable);
    EXPECT_EQ(client.attempts(), 3);
    EXPECT_EQ(server.left(), 1u);
  }
  // Not retryable: a 401 ends at once, and its error names the status.
  {
    ScriptServer server({{401, R"({"error": {"message": "bad key"}})"}, {200, ok}});
    ChatClient client(Llm(server.base_url()), root_ / "auth.jsonl", json::object());
    try {
      client.Complete(json::array({{{"role", "user"}, {"content", "hi"}}}), json::array());
      FAIL() << "a 401 was accepted";
    } catch (const LlmUnavailable& e) {
      EXPECT_NE(std::string(e.what()).find("HTTP 401"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("not retryable"), std::string::npos) << e.what();
    }
    EXPECT_EQ(client.attempts(), 1);
  }
  // A Retry-After header longer than the jittered wait is honoured (within the cap).
  {
    ScriptServer server({{429, "{}", 0, {"Retry-After: 3"}}, {200, ok}});
    LlmOptions o = Llm(server.base_url());
    std::vector<double> slept;
    o.sleep = [&](double s) { slept.push_back(s); };
    ChatClient client(o, root_ / "after.jsonl", json::object());
    client.Complete(json::array({{{"role", "user"}, {"content", "hi"}}}), json::array());
    ASSERT_EQ(slept.size(), 1u);
    EXPECT_DOUBLE_EQ(slept[0], 3.0);
  }
}

TEST_F(LlmTest, ATimedOutAttemptIsRetried) {
  const std::string ok = Completion({{"role", "assistant"}, {"content", "late but fine"}}, "stop").dump();
  ScriptServer server({{200, ok, 1.0}, {200, ok}});
  LlmOptions o = Llm(server.base_url());
  o.request_timeout_s = 0.2;
  fs::create_directories(root_);
  ChatClient client(o, root_ / "t.jsonl", json::object());
  const auto t0 = std::chrono::steady_clock::now();
  const ChatReply r = client.Complete(json::array({{{"role", "user"}, {"content", "hi"}}}), json::array());
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.content, "late but fine");
  EXPECT_EQ(client.attempts(), 2);
  EXPECT_LT(wall, 0.9) << "the first attempt was cut at the request timeout";
  std::ifstream in(root_ / "t.jsonl");
  std::vector<json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(json::parse(line));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_TRUE(lines[1].at("attempts")[0].at("timed_out").get<bool>());
  EXPECT_EQ(lines[1].at("attempts")[1].at("status"), 200);
}

TEST_F(LlmTest, TheRequestBudgetStopsTheSession) {
  std::vector<Scripted> script;
  for (int i = 0; i < 5; ++i) script.push_back(Reply({Call("c" + std::to_string(i), "session_status", json::object())}));
  ScriptServer server(script);
  DesignSession session(Options("s", &eval_));
  LlmOptions o = Llm(server.base_url());
  o.max_requests = 2;
  DesignerBackendOptions b;
  b.agent = "llm";
  b.llm = o;
  const DesignerSummary s = RunDesigner(session, b);
  EXPECT_EQ(s.stop_reason, "request-budget");
  EXPECT_NE(s.stop_detail.find("max_requests 2"), std::string::npos);
  EXPECT_EQ(s.requests, 2);
  EXPECT_EQ(s.phase, "initial");
  EXPECT_EQ(server.received().size(), 2u) << "nothing is sent beyond the budget";
}

TEST_F(LlmTest, AnUnreachableServerIsAStopReasonNotACrash) {
  DesignSession session(Options("s", &eval_));
  LlmOptions o = Llm("http://127.0.0.1:9/v1");  // nothing listens on the discard port
  o.max_retries = 1;
  const LlmRun run = LlmDesigner(o).Run(session);
  EXPECT_EQ(run.stop_reason, "llm-unavailable");
  EXPECT_NE(run.stop_detail.find("no response"), std::string::npos) << run.stop_detail;
  EXPECT_EQ(run.attempts, 2);
}

TEST_F(LlmTest, ServersWithoutNativeToolCallsAndIdleReplies) {
  ScriptServer server({
      Text("I will read the bundle first.\n```json\n{\"name\": \"read_bundle\", \"arguments\": {}}\n```"),
      Text("An input could be:\n```json\n{\"name\": \"rel\", \"expr\": \"handle_pos - hand_pos\"}\n```", "length"),
      Text("Still thinking."),
      Text("Done."),
  });
  DesignSession session(Options("s", &eval_));
  LlmOptions o = Llm(server.base_url());
  o.max_idle_replies = 3;
  const LlmRun run = LlmDesigner(o).Run(session);
  EXPECT_EQ(run.stop_reason, "idle");
  EXPECT_EQ(run.requests, 4);
  EXPECT_EQ(run.tool_calls, 1) << "JSON that names no tool is text, not a call";
  EXPECT_EQ(run.refusals, 0);
  const auto got = server.received();
  const json m1 = got[1].Json().at("messages");
  EXPECT_EQ(m1.back().at("role"), "user");
  EXPECT_NE(m1.back().at("content").get<std::string>().find("### read_bundle (call_0_0)"), std::string::npos);
  for (const auto& m : m1) EXPECT_NE(m.at("role"), "tool") << "no tool message answers a call the server never made";
  const std::string nudge = got[2].Json().at("messages").back().at("content").get<std::string>();
  EXPECT_NE(nudge.find("cut at max_tokens"), std::string::npos) << nudge;
  EXPECT_NE(nudge.find("phase 'initial'"), std::string::npos) << nudge;
}

}  // namespace
}  // namespace appl::agent
