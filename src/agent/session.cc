// The design session: options, loading, the call loop (tool, transcript, session.json).
// The tool handlers are in session_tools.cc and session_feedback.cc, the phase machine in
// session_phase.cc, the transcript in session_transcript.cc.
#include "appl/agent/session.h"

#include <algorithm>
#include <chrono>

#include "appl/agent/options.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/tasks/registry.h"
#include "session_tools.h"
#include "session_transcript.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

policy::Recipe DefaultCheckRecipe() {
  policy::Recipe r = policy::Recipe::Preset("quick");
  r.name = "session-check";
  r.network.down_dims = {16, 32};
  r.network.step_embed_dim = 16;
  r.batch_size = 8;
  return r;
}

json CallCost::ToJson() const {
  return {{"input_tokens", input_tokens}, {"output_tokens", output_tokens}, {"usd", usd}};
}

CallCost CallCost::FromJson(const json& j) {
  CallCost c;
  c.input_tokens = j.value("input_tokens", int64_t{0});
  c.output_tokens = j.value("output_tokens", int64_t{0});
  c.usd = j.value("usd", 0.0);
  return c;
}

namespace {
std::string Quoted(const fs::path& p) { return "'" + p.string() + "'"; }
fs::path Baseline(const SessionOptions& o, const char* id) { return o.priors / o.task / (std::string(id) + ".json"); }
}  // namespace

void SessionOptions::Validate() const {
  const char* owner = "session";
  tasks::FindSingleSkillTask(task);  // throws naming the known tasks
  RequireOption(std::find(std::begin(kSessionNs), std::end(kSessionNs), n) != std::end(kSessionNs), owner, "n",
                std::to_string(n), "expected 2, 5, 10 or 20 (the nested demonstration sets of Exp. 1)");
  RequireOption(max_rows_per_call >= 1, owner, "max_rows_per_call", std::to_string(max_rows_per_call), "expected >= 1");
  RequireOption(max_checks_per_candidate >= 1, owner, "max_checks_per_candidate",
                std::to_string(max_checks_per_candidate), "expected >= 1");
  check_recipe.Validate();
  std::error_code ec;
  RequireOption(fs::is_regular_file(demos, ec), owner, "demos", Quoted(demos), "does not exist or is not a file");
  {
    const data::DemoReader reader(demos);
    RequireOption(!reader.long_horizon() && reader.info().task == task, owner, "demos", Quoted(demos),
                  "holds demonstrations of '" + reader.info().task + "', not of '" + task + "'");
    RequireOption(reader.info().num_demos >= n, owner, "demos", Quoted(demos),
                  "holds " + std::to_string(reader.info().num_demos) + " demonstrations, fewer than n = " +
                      std::to_string(n));
  }
  for (const char* b : {"B0", "B1"})
    RequireOption(fs::is_regular_file(Baseline(*this, b), ec), owner, "priors", Quoted(priors),
                  Baseline(*this, b).string() + " is missing (the baselines B0 and B1)");
  RequireOption(!out_dir.empty(), owner, "out_dir", "''", "must be given");
  RequireOption(!fs::exists(out_dir / "session.json", ec) && !fs::exists(out_dir / "transcript.jsonl", ec), owner,
                "out_dir", Quoted(out_dir), "already holds a session (choose a fresh directory, or replay into one)");
}

SessionData SessionData::Load(const SessionOptions& o) {
  SessionData s;
  s.task = &tasks::FindSingleSkillTask(o.task);
  const data::DemoReader reader(o.demos);
  for (int k = 0; k < o.n; ++k) s.demos.push_back(reader.Read(k));
  s.data = policy::LoadTrainingSet(o.demos, o.n);
  for (const char* b : {"B0", "B1"}) {
    const fs::path p = Baseline(o, b);
    const std::string text = ReadFile(p);
    try {
      s.baselines[b] = json::parse(text);
    } catch (const json::exception& e) {
      throw Error("session priors: " + p.string() + " is not JSON (" + e.what() + ")");
    }
    s.baseline_sha[b] = Sha256Hex(text);
  }
  return s;
}

// The three parts of a session: what it is about, the tools over their state, the transcript.
struct DesignSession::State {
  SessionOptions opt;
  SessionData data;
  SessionTools handlers;
  Toolbox toolbox;
  SessionTranscript transcript;

  State(SessionOptions o, SessionData d)
      : opt(std::move(o)),
        data(std::move(d)),
        handlers(opt, data),
        transcript(TranscriptPath(opt)) {}

  // Creates the session's directories on the way (candidates/ holds the slots' files).
  static fs::path TranscriptPath(const SessionOptions& o) {
    fs::create_directories(o.out_dir / "candidates");
    return o.out_dir / "transcript.jsonl";
  }

  void WriteState() const { WriteFileAtomic(opt.out_dir / "session.json", handlers.Summary().ToJson().dump(2) + "\n"); }
};

namespace {
SessionOptions Validated(SessionOptions o) {
  o.Validate();
  return o;
}
}  // namespace

DesignSession::DesignSession(SessionOptions options) {
  SessionOptions o = Validated(std::move(options));
  SessionData data = SessionData::Load(o);
  s_ = std::make_unique<State>(std::move(o), std::move(data));
  State& s = *s_;
  s.handlers.Register(s.toolbox);
  s.transcript.WriteHeader(s.opt, s.data.data.data_sha256, s.toolbox.Names());
  s.WriteState();
}

DesignSession::~DesignSession() = default;

ToolResult DesignSession::Call(const std::string& tool, const json& args, const CallCost& cost) {
  State& s = *s_;
  const SessionPhase before = s.handlers.Progress().phase();
  const auto t0 = std::chrono::steady_clock::now();
  ToolResult r = s.toolbox.Call(tool, args);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  s.handlers.CountCall();
  s.transcript.WriteCall(s.handlers.calls(), tool, args, r, before, s.handlers.Progress().phase(), wall, cost);
  s.WriteState();
  return r;
}

json DesignSession::DescribeTools() const { return s_->toolbox.Describe(); }
const Toolbox& DesignSession::toolbox() const { return s_->toolbox; }
std::string DesignSession::phase() const { return PhaseName(current_phase()); }
SessionPhase DesignSession::current_phase() const { return s_->handlers.Progress().phase(); }
SessionSummary DesignSession::Summary() const { return s_->handlers.Summary(); }
json DesignSession::StateJson() const { return Summary().ToJson(); }
const SessionOptions& DesignSession::options() const { return s_->opt; }
fs::path DesignSession::transcript_path() const { return s_->transcript.path(); }

}  // namespace appl::agent
