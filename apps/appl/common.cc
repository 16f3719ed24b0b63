#include "common.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::cli {

std::string DefaultThreads() { return "auto"; }

int ThreadsFlag(const Args& args) {
  if (args.Get("threads") == "auto") {
    const unsigned hw = std::thread::hardware_concurrency();
    return hw == 0 ? 1 : static_cast<int>(std::min(hw, 256u));
  }
  const int64_t n = args.GetInt("threads");
  APPL_CHECK(n >= 1 && n <= 256, "--threads: expected an integer in [1, 256], got ", n);
  return static_cast<int>(n);
}

std::vector<tasks::Layout> SelectLayouts(const tasks::SingleSkillTask& task, const Args& args) {
  if (args.Has("layout")) {
    const std::string text = args.Get("layout");
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
      throw Error("--layout: not valid JSON (" + std::string(e.what()) + "): " + text);
    }
    if (j.is_object() && !j.contains("task")) j["task"] = task.name();
    if (j.is_object() && !j.contains("split")) j["split"] = "custom";
    tasks::Layout l = tasks::Layout::FromJson(j);
    APPL_CHECK(l.task == task.name(), "--layout: layout is for task '", l.task, "', not '",
               task.name(), "'");
    tasks::ValidateLayout(task.info().factors, l);
    return {l};
  }
  const std::string split = args.Get("split");
  tasks::CheckSplitName(split);
  std::vector<tasks::Layout> layouts = task.Layouts(split);
  if (args.Has("cell")) {
    std::vector<tasks::Cell> cells;
    for (const auto& c : Split(args.Get("cell"), ',')) cells.push_back(tasks::ParseCell(c));
    std::vector<tasks::Layout> kept;
    for (const auto& l : layouts)
      if (std::find(cells.begin(), cells.end(), l.cell) != cells.end()) kept.push_back(l);
    APPL_CHECK(!kept.empty(), "--cell ", args.Get("cell"), ": split '", split,
               "' has no layouts in these cells");
    layouts = std::move(kept);
  }
  if (args.Has("limit")) {
    const int64_t limit = args.GetInt("limit");
    APPL_CHECK(limit >= 1, "--limit: expected a positive integer, got ", limit);
    if (static_cast<size_t>(limit) < layouts.size()) layouts.resize(limit);
  }
  return layouts;
}

void PrintOutcomes(const tasks::SingleSkillTask& task, const std::vector<tasks::LayoutOutcome>& outcomes) {
  for (const auto& g : tasks::Summarize(outcomes)) {
    std::string cells;
    for (const auto& c : g.cells) {
      cells += "  " + std::string(tasks::CellName(c.cell)) + " " + FormatFixed(100 * c.rate(), 1) +
               "% (" + std::to_string(c.successes) + "/" + std::to_string(c.n) + ")";
    }
    std::printf("%-4s %6s%%  (%d/%d)   cells:%s\n", std::string(tasks::GroupName(g.group)).c_str(),
                FormatFixed(100 * g.rate(), 1).c_str(), g.successes(), g.n(), cells.c_str());
  }
  double steps = 0;
  int ok = 0, warnings = 0;
  for (const auto& o : outcomes) {
    if (o.success) {
      steps += o.success_step;
      ++ok;
    }
    warnings += o.warnings;
  }
  std::printf("mean first-success step %.1f; simulator warnings %d\n", ok ? steps / ok : 0.0,
              warnings);
  int failures = 0;
  const auto& metric_specs = task.info().metrics;
  for (const auto& o : outcomes) {
    if (o.success) continue;
    if (failures++ == 0) std::printf("failed states:\n");
    std::string metrics;
    for (size_t i = 0; i + 1 < metric_specs.size(); ++i) {
      metrics += " " + metric_specs[i].name + "=" + FormatFixed(o.final_metrics[i], 4);
    }
    std::printf("  %s  factors (%s, %s)  seed %llu  after %d steps:%s\n", o.layout.Id().c_str(),
                FormatFixed(o.layout.factors[0], 4).c_str(),
                FormatFixed(o.layout.factors[1], 4).c_str(),
                static_cast<unsigned long long>(o.layout.seed), o.steps, metrics.c_str());
  }
  if (failures == 0) std::printf("failed states: none\n");
}

std::vector<Flag> AgentBackendFlags(const AgentBackendUse& use) {
  std::vector<Flag> flags;
  if (use.agent_flag)
    flags.push_back({"agent", "NAME", use.who + ": embedded (deterministic, offline) or llm (an OpenAI-compatible chat model)",
                     "embedded", false});
  const std::vector<Flag> llm = {
      {"llm-model", "NAME", "model name sent to the endpoint (default: $APPL_LLM_MODEL; with --replay: the recorded one)",
       "", false},
      {"llm-base-url", "URL", "endpoint base, requests go to URL/chat/completions (or $APPL_LLM_BASE_URL)",
       "https://api.openai.com/v1", false},
      {"llm-key-file", "FILE", "file holding the API key (default: $APPL_LLM_API_KEY, then $OPENAI_API_KEY; none for local servers)",
       "", false},
      {"llm-temperature", "T", "sampling temperature in [0, 2]", "0", false},
      {"llm-max-tokens", "N", "most tokens per model response", "4096", false},
      {"llm-timeout", "S", "seconds per HTTP attempt", "120", false},
      {"llm-max-retries", "N", "further attempts after a 429, a 5xx or a timeout (exponential backoff)", "4", false},
      {"llm-max-requests", "N", "model requests per " + use.unit + " (the budget)", "200", false},
      {"replay", use.replay_is_run_dir ? "DIR" : "FILE",
       use.replay_is_run_dir ? "answer every model request from the " + use.unit + "s of an earlier llm run (its --out), offline"
                             : "answer every model request from a recorded llm.jsonl, offline" +
                                   std::string(use.agent_flag ? " (implies --agent llm)" : ""),
       "", false},
      {"llm-price", "IN,OUT", "USD per million input and output tokens, for the cost in the transcripts", "0,0",
       false},
      {"resume", "", "with --replay: after the recorded requests (or at a recorded failure) go on with the live model",
       "", false}};
  flags.insert(flags.end(), llm.begin(), llm.end());
  return flags;
}

std::vector<Flag> DesignerBackendFlags() { return AgentBackendFlags({}); }

agent::DesignerBackendOptions DesignerBackendFromArgs(const Args& args, bool replay_is_run_dir) {
  AgentBackendUse use;
  use.replay_is_run_dir = replay_is_run_dir;
  return AgentBackendFromArgs(args, use);
}

agent::DesignerBackendOptions AgentBackendFromArgs(const Args& args, const AgentBackendUse& use) {
  const bool replay_is_run_dir = use.replay_is_run_dir;
  agent::DesignerBackendOptions b;
  b.agent = use.agent_flag ? args.Get("agent") : use.agent;
  if (args.Has("replay")) {
    if (use.agent_flag) {
      APPL_CHECK(!args.Has("agent") || b.agent == "llm",
                 "--replay: replays an llm session and cannot be combined with --agent ", b.agent);
      b.agent = "llm";
    }
    APPL_CHECK(b.agent == "llm", "--replay: only ", use.llm_condition, " (it replays a model's answers)");
    b.replay = args.Get("replay");
    std::error_code ec;
    if (replay_is_run_dir)
      APPL_CHECK(std::filesystem::is_directory(b.replay, ec), "--replay '", b.replay.string(),
                 "': does not exist or is not a directory (expected the --out directory of an earlier run)");
    else
      APPL_CHECK(std::filesystem::is_regular_file(b.replay, ec), "--replay '", b.replay.string(),
                 "': does not exist or is not a file");
  }
  APPL_CHECK(!args.Has("resume") || args.Has("replay"), "--resume: continues a --replay FILE with the live model; "
             "give --replay");
  APPL_CHECK(b.agent == "embedded" || b.agent == "llm", "--agent '", b.agent, "': expected embedded or llm");
  const char* llm_flags[] = {"llm-model",       "llm-base-url",    "llm-key-file",     "llm-temperature", "llm-max-tokens",
                             "llm-timeout",     "llm-max-retries", "llm-max-requests", "llm-price"};
  if (b.agent != "llm") {
    for (const char* f : llm_flags)
      APPL_CHECK(!args.Has(f), "--", f, ": only ", use.llm_condition, " (", use.no_model_note, ")");
    return b;
  }
  agent::LlmOptions& o = b.llm;
  auto env = [](const char* name) {
    const char* v = std::getenv(name);
    return v == nullptr ? std::string() : std::string(v);
  };
  if (args.Has("llm-model"))
    o.model = args.Get("llm-model");
  else if (b.replay.empty())
    o.model = env("APPL_LLM_MODEL");  // a replay (or resume) takes the recorded model
  APPL_CHECK(!o.model.empty() || !b.replay.empty(),
             "--llm-model: required ", use.llm_condition, " (or set APPL_LLM_MODEL, or give --replay ",
             replay_is_run_dir ? "DIR" : "FILE", ")");
  o.base_url = args.Get("llm-base-url");
  if (!args.Has("llm-base-url") && !env("APPL_LLM_BASE_URL").empty()) o.base_url = env("APPL_LLM_BASE_URL");
  o.resume = args.Has("resume");
  if (b.replay.empty() || o.resume)
    o.api_key = agent::ReadApiKey(args.Has("llm-key-file") ? args.Get("llm-key-file") : "");
  o.temperature = args.GetDouble("llm-temperature");
  APPL_CHECK(o.temperature >= 0 && o.temperature <= 2, "--llm-temperature ", o.temperature,
             ": expected a number in [0, 2]");
  const int64_t max_tokens = args.GetInt("llm-max-tokens");
  APPL_CHECK(max_tokens >= 1 && max_tokens <= 1000000, "--llm-max-tokens ", max_tokens,
             ": expected an integer in [1, 1000000]");
  o.max_tokens = static_cast<int>(max_tokens);
  o.request_timeout_s = args.GetDouble("llm-timeout");
  APPL_CHECK(o.request_timeout_s > 0 && o.request_timeout_s <= 3600, "--llm-timeout ", o.request_timeout_s,
             ": expected seconds in (0, 3600]");
  const int64_t retries = args.GetInt("llm-max-retries");
  APPL_CHECK(retries >= 0 && retries <= 20, "--llm-max-retries ", retries, ": expected an integer in [0, 20]");
  o.max_retries = static_cast<int>(retries);
  const int64_t requests = args.GetInt("llm-max-requests");
  APPL_CHECK(requests >= 1 && requests <= 100000, "--llm-max-requests ", requests,
             ": expected an integer in [1, 100000]");
  o.max_requests = static_cast<int>(requests);
  const std::vector<std::string> price = Split(args.Get("llm-price"), ',');
  APPL_CHECK(price.size() == 2, "--llm-price '", args.Get("llm-price"),
             "': expected IN,OUT (USD per million input and output tokens)");
  o.usd_per_mtok_input = ParseDouble(price[0], "--llm-price IN");
  o.usd_per_mtok_output = ParseDouble(price[1], "--llm-price OUT");
  APPL_CHECK(o.usd_per_mtok_input >= 0 && o.usd_per_mtok_output >= 0, "--llm-price '", args.Get("llm-price"),
             "': expected prices >= 0");
  if (replay_is_run_dir) {
    // The caller resolves one transcript per session in the directory and validates then.
    agent::DesignerBackendOptions check = b;
    check.replay.clear();
    if (check.llm.model.empty()) check.llm.model = "(recorded)";
    check.Validate();
  } else {
    b.Validate();
  }
  return b;
}

std::string Pad(std::string s, size_t width) {
  if (s.size() < width) s.resize(width, ' ');
  return s;
}

namespace {

// The case named `id` among `cases` (the task's, or those of `cases_file`).
tasks::panda::CaseSpec FindCaseIn(const std::vector<tasks::panda::CaseSpec>& cases,
                                  const tasks::panda::LongHorizonTask& task, const std::string& id,
                                  const std::string& cases_file) {
  std::vector<std::string> ids;
  for (const auto& c : cases) {
    if (c.task != task.name()) continue;
    if (c.id == id) return c;
    ids.push_back(c.id);
  }
  throw Error("--case " + id + ": no case of that id for " + task.name() +
              (cases_file.empty() ? "" : " in " + cases_file) + " (cases: " + Join(ids, ", ") + ")");
}

std::vector<tasks::panda::CaseSpec> CasesOrFile(const tasks::panda::LongHorizonTask& task,
                                                const std::string& cases_file) {
  return cases_file.empty() ? tasks::panda::GenerateCases(task) : tasks::panda::ReadCaseFile(cases_file);
}

}  // namespace

tasks::panda::CaseSpec FindCase(const tasks::panda::LongHorizonTask& task, const std::string& id,
                                const std::string& cases_file) {
  return FindCaseIn(CasesOrFile(task, cases_file), task, id, cases_file);
}

void CheckSuiteFlag(const std::string& suite) {
  APPL_CHECK(suite == "all" || suite == "motion" || suite == "task" || suite == "composition", "--suite ", suite,
             ": must be motion, task, composition or all");
}

std::vector<tasks::panda::CaseSpec> SelectCases(const tasks::panda::LongHorizonTask& task,
                                                const std::vector<std::string>& ids, const std::string& suite,
                                                const std::string& cases_file) {
  if (!suite.empty()) CheckSuiteFlag(suite);
  const auto all = CasesOrFile(task, cases_file);
  std::vector<tasks::panda::CaseSpec> out;
  for (const auto& id : ids) out.push_back(FindCaseIn(all, task, id, cases_file));
  if (!suite.empty())
    for (const auto& c : all)
      if (c.task == task.name() && (suite == "all" || c.suite == suite)) out.push_back(c);
  return out;
}

nlohmann::json ReadJsonFile(const std::string& flag, const std::string& path) {
  APPL_CHECK(std::filesystem::is_regular_file(path), "--", flag, " ", path, ": does not exist or is not a file");
  try {
    return nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("--" + flag + " " + path + ": not JSON (" + e.what() + ")");
  }
}

}  // namespace appl::cli
