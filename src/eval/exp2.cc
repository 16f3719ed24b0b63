#include "appl/eval/exp2.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "appl/agent/backend.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/log.h"
#include "appl/core/strings.h"
#include "appl/exec/executor.h"
#include "appl/runtime/composer.h"
#include "appl/runtime/llm_agent.h"
#include "appl/runtime/tools.h"
#include "appl/runtime/views.h"
#include "appl/tasks/panda/env.h"

namespace appl::eval {

using nlohmann::json;
namespace fs = std::filesystem;

const std::vector<std::string>& Exp2MethodNames() {
  static const std::vector<std::string> names = {"appl",     "no-hl",           "no-interface", "no-prior",
                                                 "no-verification", "appl-llm", "dp",           "single-prior",
                                                 "standin"};
  return names;
}

bool IsFullTaskMethod(const std::string& method) { return method == "dp" || method == "single-prior"; }
bool NeedsPackage(const std::string& method) { return IsFullTaskMethod(method) || method == "standin"; }

const std::vector<std::string>& Exp2DefaultMethods() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& m : Exp2MethodNames())
      if (m != "appl-llm" && !NeedsPackage(m)) out.push_back(m);
    return out;
  }();
  return names;
}

void CheckExp2Method(const std::string& name) {
  const auto& known = Exp2MethodNames();
  APPL_CHECK(std::find(known.begin(), known.end(), name) != known.end(), "Exp. 2 method '", name,
             "': unknown (known: ", Join(known, ", "), ")");
}

json Exp2Outcome::ToJson() const {
  return {{"format", kExp2OutcomeFormat},
          {"version", 1},
          {"method", method},
          {"case", case_id},
          {"suite", suite},
          {"goal_reached", goal_reached},
          {"goal_step", goal_step},
          {"episode_steps", episode_steps},
          {"calls", calls},
          {"switches", switches},
          {"regressions", regressions},
          {"requests", requests},
          {"finish_reason", finish_reason},
          {"called", called},
          {"ran", ran},
          {"input_sha256", input_sha256},
          {"agent", agent}};
}

Exp2Outcome Exp2Outcome::FromJson(const json& j) {
  try {
    APPL_CHECK(j.at("format") == kExp2OutcomeFormat, "format = ", j.at("format").dump(), ": expected \"",
               kExp2OutcomeFormat, "\"");
    Exp2Outcome o;
    o.method = j.at("method");
    o.case_id = j.at("case");
    o.suite = j.at("suite");
    o.goal_reached = j.at("goal_reached");
    o.goal_step = j.at("goal_step");
    o.episode_steps = j.at("episode_steps");
    o.calls = j.at("calls");
    o.switches = j.at("switches");
    o.regressions = j.at("regressions");
    o.requests = j.at("requests");
    o.finish_reason = j.at("finish_reason");
    o.called = j.at("called").get<std::vector<std::string>>();
    o.ran = j.at("ran").get<std::vector<std::string>>();
    o.input_sha256 = j.at("input_sha256");
    o.agent = j.value("agent", json());
    return o;
  } catch (const json::exception& e) {
    throw Error(std::string("Exp. 2 outcome: ") + e.what());
  }
}

std::string CaseFileStem(const std::string& case_id) {
  std::string s = case_id;
  for (char& ch : s)
    if (ch == '/') ch = '_';
  return s;
}

double ExactMcNemarP(int b, int c) {
  APPL_CHECK(b >= 0 && c >= 0, "McNemar: counts ", b, ", ", c, ": must be >= 0");
  const int n = b + c;
  if (n == 0) return 1.0;
  const int k = std::min(b, c);
  // P(X <= k) for X ~ Binomial(n, 1/2), summed in log space.
  double tail = 0;
  for (int i = 0; i <= k; ++i)
    tail += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) - n * std::log(2.0));
  return std::min(1.0, 2 * tail);
}

namespace {

fs::path LlmReplayFile(const Exp2Options& o, const tasks::panda::CaseSpec& c) {
  return o.llm_replay.empty() ? fs::path() : o.llm_replay / "appl-llm" / (CaseFileStem(c.id) + ".llm.jsonl");
}

// The model that answers appl-llm: the option's, else the recorded transcript's.
std::string LlmModel(const Exp2Options& o, const tasks::panda::CaseSpec& c) {
  if (!o.llm.model.empty() || o.llm_replay.empty()) return o.llm.model;
  return agent::RecordedModel(LlmReplayFile(o, c));
}

// What an episode's outcome depends on: the method, the catalogue it was shown, the case,
// the view seed and request budget, the methods' version, and for appl-llm the model and
// prompt, for dp and single-prior the package.
std::string InputHash(const std::string& method, const std::string& catalogue_sha, const tasks::panda::CaseSpec& c,
                      const Exp2Options& o) {
  json key = {{"method", method},
                    {"catalogue", catalogue_sha},
                    {"policies", o.policies_identity},
                    {"case", c.ToJson()},
                    {"seed", o.seed},
                    {"max_requests", o.max_requests},
                    {"version", kExp2MethodsVersion}};
  if (NeedsPackage(method)) key["full_task"] = o.full_task_identity.at(method);
  if (method == "appl-llm") {  // what the agent's answers depend on (not the endpoint, nor a replay)
    key["llm"] = {{"model", LlmModel(o, c)},
                  {"temperature", o.llm.temperature},
                  {"max_tokens", o.llm.max_tokens},
                  {"context_turns", o.llm_context_turns},
                  {"prompt_sha256", runtime::RuntimePromptSha256()}};
  }
  return Sha256Hex(key.dump());
}

// dp and single-prior: no runtime agent.  The full-task policy `name` is called from the
// start for the longest call, again and again (each call continues its action queue),
// until the goal holds, the episode cap is reached or the policy stops.  `entries`
// receives each call as a call_policy request, like an agent's transcript.
runtime::ComposerResult CallUntilDone(exec::Executor& ex, const std::string& name,
                                      std::vector<runtime::TranscriptEntry>* entries) {
  runtime::ComposerResult r;
  const json call = {{"policy", name}, {"duration", exec::kMaxCallSteps}};
  while (!ex.finished()) {
    const exec::CallOutcome outcome = ex.Call(call);
    runtime::TranscriptEntry e;
    e.turn = static_cast<int>(entries->size()) + 1;
    e.tool = "call_policy";
    e.args = call;
    e.result = outcome.ok ? agent::ToolResult::Ok(outcome.ToJson()) : agent::ToolResult::Fail(outcome.error);
    entries->push_back(std::move(e));
    if (!outcome.ok) {
      r.finish_reason = "the policy was refused: " + outcome.error.message;
      break;
    }
    ++r.calls;
    r.called.push_back(name);
    if (outcome.reason == exec::StopReason::kPolicyError || outcome.steps == 0) {  // it cannot go on
      r.finish_reason = "the policy stopped: " + std::string(exec::StopReasonName(outcome.reason)) +
                        (outcome.detail.empty() ? "" : " (" + outcome.detail + ")");
      break;
    }
  }
  if (r.finish_reason.empty()) r.finish_reason = ex.goal_reached() ? "the goal holds" : "the episode cap was reached";
  r.goal_reached = ex.goal_reached();
  r.episode_steps = ex.steps();
  return r;
}

Exp2Outcome RunOne(const tasks::panda::LongHorizonTask& task, const std::string& method,
                   const runtime::LibraryView& view, const tasks::panda::CaseSpec& c, const Exp2Options& o,
                   std::string* transcript) {
  tasks::panda::PandaEnv env(task, c.layout);
  tasks::panda::PrepareCase(env, c);
  const bool full_task = IsFullTaskMethod(method);
  exec::Executor ex(env, full_task ? *o.full_task : view.policies, c.goal);
  runtime::ComposerResult r;
  Exp2Outcome out;
  if (full_task) {
    std::vector<runtime::TranscriptEntry> entries;
    r = CallUntilDone(ex, method, &entries);
    out.requests = static_cast<int>(entries.size());
    *transcript = runtime::TranscriptToJsonl(entries);
  } else {
    runtime::SessionOptions so;
    so.max_requests = o.max_requests;
    runtime::RuntimeSession session(ex, view.catalogue, so);
    if (method == "appl-llm") {
      runtime::LlmAgentOptions lo;
      lo.llm = o.llm;
      lo.context_turns = o.llm_context_turns;
      lo.transcript = o.cache_dir / method / (CaseFileStem(c.id) + ".llm.jsonl");
      lo.replay = LlmReplayFile(o, c);
      const runtime::LlmAgentRun run = runtime::ComposeWithLlm(session, task.name(), c.description, lo);
      r = run.result;
      out.agent = run.ToJson();
    } else {
      r = method == "no-hl" ? runtime::ComposeFixedOrder(session) : runtime::Compose(session);
    }
    out.requests = session.requests();
    *transcript = runtime::TranscriptToJsonl(session.transcript());
  }
  out.method = method;
  out.case_id = c.id;
  out.suite = c.suite;
  out.goal_reached = r.goal_reached;
  out.goal_step = ex.goal_step();
  out.episode_steps = r.episode_steps;
  out.calls = r.calls;
  out.switches = r.switches;
  out.regressions = r.regressions;
  out.finish_reason = r.finish_reason;
  out.called = r.called;
  for (const auto& name : r.called) {
    auto it = view.stands_for.find(name);
    out.ran.push_back(it == view.stands_for.end() ? name : it->second);
  }
  return out;
}

runtime::InterfaceView ViewOf(const std::string& method) {
  if (method == "no-interface") return runtime::InterfaceView::kNoInterface;
  if (method == "no-prior") return runtime::InterfaceView::kNoPrior;
  if (method == "no-verification") return runtime::InterfaceView::kNoVerification;
  return runtime::InterfaceView::kFull;  // appl, no-hl
}

std::string Pct(int k, int n) {
  char buf[48];
  if (n == 0) return "-";
  std::snprintf(buf, sizeof buf, "%d/%d (%.0f%%)", k, n, 100.0 * k / n);
  return buf;
}

}  // namespace

Exp2TaskResult RunExp2Task(const tasks::panda::LongHorizonTask& task, const runtime::Catalogue& catalogue,
                           const exec::PolicySet& policies, const std::string& library_label,
                           const std::vector<tasks::panda::CaseSpec>& cases, const Exp2Options& options) {
  APPL_CHECK(!options.methods.empty(), "Exp. 2: no methods");
  for (const auto& m : options.methods) CheckExp2Method(m);
  if (std::find(options.methods.begin(), options.methods.end(), "appl-llm") != options.methods.end()) {
    APPL_CHECK(!options.cache_dir.empty(), "Exp. 2: appl-llm needs a cache directory (its transcripts go there)");
    APPL_CHECK(!options.llm.model.empty() || !options.llm_replay.empty(),
               "Exp. 2: appl-llm needs a model (or an earlier run's transcripts to replay)");
    for (const auto& c : cases) {
      const fs::path f = LlmReplayFile(options, c);
      APPL_CHECK(f.empty() || fs::is_regular_file(f), "Exp. 2: appl-llm replay: ", f.string(),
                 " is missing (the earlier run has no transcript of case ", c.id, ")");
    }
  }
  APPL_CHECK(catalogue.task == task.name(), "Exp. 2: the catalogue is of ", catalogue.task, ", the task is ",
             task.name());
  catalogue.Validate(task.spec());
  for (const auto& c : cases)
    APPL_CHECK(c.task == task.name(), "Exp. 2: case ", c.id, " is of ", c.task, ", not ", task.name());
  Exp2TaskResult result;
  result.task = task.name();
  result.library = library_label;
  result.catalogue_sha256 = Sha256Hex(catalogue.ToJson().dump());
  result.methods = options.methods;
  result.cases = cases;
  for (const auto& m : options.methods) {
    if (!NeedsPackage(m)) continue;
    APPL_CHECK(options.full_task != nullptr && options.full_task->Find(m) != nullptr &&
                   options.full_task_identity.count(m) > 0,
               "Exp. 2: method ", m, " needs its package (",
               m == "standin" ? "the multi-task stand-in trained on every skill's segments of "
                              : "a policy trained on the complete demonstrations of ",
               task.name(), ")");
  }
  for (const auto& method : options.methods) {
    const runtime::LibraryView view =
        method == "standin" ? runtime::MakeStandInView(catalogue, *options.full_task->Find(method),
                                                       options.standin_description, options.standin_support)
                            : runtime::MakeView(catalogue, policies, ViewOf(method), options.seed);
    const std::string view_sha = Sha256Hex(view.catalogue.ToJson().dump() + "\n" + result.catalogue_sha256);
    const fs::path dir = options.cache_dir.empty() ? fs::path() : options.cache_dir / method;
    if (!dir.empty()) fs::create_directories(dir);
    for (const auto& c : cases) {
      const std::string hash = InputHash(method, view_sha, c, options);
      const fs::path cached = dir.empty() ? fs::path() : dir / (CaseFileStem(c.id) + ".json");
      bool done = false;
      if (!cached.empty() && fs::exists(cached)) {
        try {
          Exp2Outcome o = Exp2Outcome::FromJson(json::parse(ReadFile(cached)));
          if (o.input_sha256 == hash) {
            result.outcomes.push_back(std::move(o));
            ++result.reused;
            done = true;
          }
        } catch (const std::exception& e) {
          LogWarn("rerunning ", cached.string(), ": ", e.what());
        }
      }
      if (!done) {
        std::string transcript;
        Exp2Outcome o = RunOne(task, method, view, c, options, &transcript);
        o.input_sha256 = hash;
        if (!dir.empty()) {
          WriteFileAtomic(dir / (CaseFileStem(c.id) + ".transcript.jsonl"), transcript);
          WriteFileAtomic(cached, o.ToJson().dump(1) + "\n");  // last: the outcome marks the episode done
        }
        result.outcomes.push_back(std::move(o));
      }
      if (options.progress != nullptr) {
        int reached = 0, n = 0;
        for (const auto& o : result.outcomes)
          if (o.method == method) {
            reached += o.goal_reached;
            ++n;
          }
        options.progress->SetStatus(method + " " + std::to_string(reached) + "/" + std::to_string(n));
        options.progress->Tick();
      }
    }
  }
  return result;
}

const Exp2Outcome* Exp2TaskResult::Find(const std::string& method, const std::string& case_id) const {
  for (const auto& o : outcomes)
    if (o.method == method && o.case_id == case_id) return &o;
  return nullptr;
}

std::pair<int, int> Exp2TaskResult::Successes(const std::string& method, const std::string& suite) const {
  int k = 0, n = 0;
  for (const auto& o : outcomes)
    if (o.method == method && (suite == "all" || o.suite == suite)) {
      ++n;
      k += o.goal_reached;
    }
  return {k, n};
}

std::vector<PairedComparison> Exp2TaskResult::PairedTests() const {
  std::vector<PairedComparison> out;
  if (std::find(methods.begin(), methods.end(), "appl") == methods.end()) return out;
  for (const auto& m : methods) {
    if (m == "appl") continue;
    PairedComparison pc;
    pc.method = m;
    pc.against = "appl";
    for (const auto& c : cases) {
      const Exp2Outcome *a = Find(m, c.id), *b = Find("appl", c.id);
      if (a == nullptr || b == nullptr) continue;
      if (a->goal_reached && b->goal_reached) ++pc.both;
      else if (a->goal_reached) ++pc.only_method;
      else if (b->goal_reached) ++pc.only_against;
      else ++pc.neither;
    }
    pc.p = ExactMcNemarP(pc.only_method, pc.only_against);
    out.push_back(pc);
  }
  return out;
}

json Exp2TaskResult::ToJson() const {
  json table = json::object();
  for (const auto& m : methods) {
    json row = json::object();
    for (const char* suite : {"motion", "task", "composition", "all"}) {
      const auto [k, n] = Successes(m, suite);
      row[suite] = {{"reached", k}, {"cases", n}};
    }
    table[m] = row;
  }
  json paired = json::array();
  for (const auto& p : PairedTests())
    paired.push_back({{"method", p.method},
                      {"against", p.against},
                      {"both", p.both},
                      {"only_method", p.only_method},
                      {"only_against", p.only_against},
                      {"neither", p.neither},
                      {"p", p.p}});
  json outs = json::array();
  for (const auto& o : outcomes) {
    json j = o.ToJson();
    j.erase("format");
    j.erase("version");
    outs.push_back(j);
  }
  return {{"format", kExp2ResultsFormat}, {"version", 1},         {"task", task},
          {"library", library},           {"catalogue_sha256", catalogue_sha256},
          {"methods", methods},           {"table", table},       {"paired", paired},
          {"outcomes", outs}};
}

std::string Exp2TaskResult::TableMarkdown() const {
  std::ostringstream os;
  os << "| method | motion OOD | task-level | composition | all |\n|---|---|---|---|---|\n";
  for (const auto& m : methods) {
    os << "| " << m;
    for (const char* suite : {"motion", "task", "composition", "all"}) {
      const auto [k, n] = Successes(m, suite);
      os << " | " << Pct(k, n);
    }
    os << " |\n";
  }
  return os.str();
}

std::string Exp2TaskResult::PairedMarkdown() const {
  std::ostringstream os;
  os << "| method | against | both | only method | only against | neither | exact McNemar p |\n"
        "|---|---|---|---|---|---|---|\n";
  char p[32];
  for (const auto& t : PairedTests()) {
    std::snprintf(p, sizeof p, "%.3g", t.p);
    os << "| " << t.method << " | " << t.against << " | " << t.both << " | " << t.only_method << " | "
       << t.only_against << " | " << t.neither << " | " << p << " |\n";
  }
  return os.str();
}

std::string Exp2TaskResult::CasesMarkdown() const {
  std::ostringstream os;
  os << "| case |";
  for (const auto& m : methods) os << " " << m << " |";
  os << "\n|---|";
  for (size_t i = 0; i < methods.size(); ++i) os << "---|";
  os << "\n";
  for (const auto& c : cases) {
    os << "| " << c.id << " |";
    for (const auto& m : methods) {
      const Exp2Outcome* o = Find(m, c.id);
      os << " " << (o == nullptr ? "-" : o->goal_reached ? "yes" : "no") << " |";
    }
    os << "\n";
  }
  return os.str();
}

void WriteExp2Report(const fs::path& dir, const Exp2TaskResult& result) {
  fs::create_directories(dir);
  WriteFileAtomic(dir / "results.json", result.ToJson().dump(1) + "\n");
  WriteFileAtomic(dir / "table.md", "# Exp. 2 on " + result.task + " (" + result.library + ")\n\n" +
                                        result.TableMarkdown());
  WriteFileAtomic(dir / "paired.md", "# Paired exact McNemar tests against APPL, " + result.task + "\n\n" +
                                         result.PairedMarkdown());
  WriteFileAtomic(dir / "cases.md", "# Outcome per case, " + result.task + "\n\n" + result.CasesMarkdown());
}

std::string Exp2SummaryMarkdown(const std::vector<json>& task_results) {
  std::vector<std::string> methods, tasks;
  std::map<std::string, std::map<std::string, std::pair<int, int>>> sum;  // method -> suite -> (k, n)
  for (size_t i = 0; i < task_results.size(); ++i) {
    const json& doc = task_results[i];
    const std::string where = "results document " + std::to_string(i);
    try {
      APPL_CHECK(doc.at("format") == kExp2ResultsFormat, where, ": format = ", doc.at("format").dump(),
                 ": expected \"", kExp2ResultsFormat, "\"");
      tasks.push_back(doc.at("task").get<std::string>());
      for (const auto& m : doc.at("methods")) {
        const std::string name = m.get<std::string>();
        if (std::find(methods.begin(), methods.end(), name) == methods.end()) methods.push_back(name);
        for (const char* suite : {"motion", "task", "composition", "all"}) {
          const json& cell = doc.at("table").at(name).at(suite);
          sum[name][suite].first += cell.at("reached").get<int>();
          sum[name][suite].second += cell.at("cases").get<int>();
        }
      }
    } catch (const json::exception& e) {
      throw Error(where + ": " + e.what());
    }
  }
  std::ostringstream os;
  os << "Tasks: " << Join(tasks, ", ") << "\n\n";
  os << "| method | motion OOD | task-level | composition | all |\n|---|---|---|---|---|\n";
  for (const auto& m : methods) {
    os << "| " << m;
    for (const char* suite : {"motion", "task", "composition", "all"}) os << " | " << Pct(sum[m][suite].first, sum[m][suite].second);
    os << " |\n";
  }
  return os.str();
}

}  // namespace appl::eval
