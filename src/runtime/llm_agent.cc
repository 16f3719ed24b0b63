// The LLM runtime agent (llm_agent.h): one conversation (agent/conversation.h) per
// episode over the runtime session's tools.
#include "appl/runtime/llm_agent.h"

#include <map>
#include <optional>
#include <set>

#include "appl/agent/conversation.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/strings.h"

namespace appl::runtime {
namespace fs = std::filesystem;
using nlohmann::json;

void LlmAgentOptions::Validate() const {
  APPL_CHECK(context_turns >= 1, "LLM runtime agent: context_turns = ", context_turns, ": must be >= 1");
  APPL_CHECK(!transcript.empty(), "LLM runtime agent: no transcript path (where its llm.jsonl goes)");
  APPL_CHECK(!llm.model.empty() || !replay.empty(), "LLM runtime agent: no model (give one, or a replay)");
  llm.Validate();
}

json LlmAgentRun::ToJson() const {
  return {{"stop_reason", stop_reason},   {"stop_detail", stop_detail},
          {"model", model},               {"model_requests", model_requests},
          {"attempts", attempts},         {"retries", retries},
          {"replayed", replayed},         {"prompt_tokens", prompt_tokens},
          {"completion_tokens", completion_tokens}, {"usd", usd},
          {"tool_calls", tool_calls},     {"refusals", refusals},
          {"rejected", rejected},         {"repeated", repeated},
          {"refused", refused}};
}

ComposerResult SummarizeSession(const RuntimeSession& session) {
  ComposerResult r;
  const exec::Executor& ex = session.executor();
  const std::set<std::string> goal(ex.goal().begin(), ex.goal().end());
  std::map<std::string, std::string> last_policy;  // skill -> the policy of its last call
  std::set<std::string> held;                      // goal predicates that held after some call
  for (const auto& e : session.transcript()) {
    if (e.tool == "finish" && e.result.ok) r.finish_reason = e.result.value.value("reason", std::string());
    if (e.tool != "call_policy" || !e.result.ok) continue;
    const std::string policy = e.args.value("policy", std::string());
    ++r.calls;
    r.called.push_back(policy);
    const auto [skill, p] = session.catalogue().FindPolicy(policy);
    if (skill != nullptr) {
      auto it = last_policy.find(skill->name);
      if (it != last_policy.end() && it->second != policy) ++r.switches;
      last_policy[skill->name] = policy;
    }
    const json& predicates = e.result.value.at("state").at("predicates");
    for (const auto& name : goal) {
      const bool holds = predicates.contains(name) && predicates.at(name).get<bool>();
      if (holds)
        held.insert(name);
      else if (held.erase(name) > 0)
        ++r.regressions;
    }
  }
  r.goal_reached = ex.goal_reached();
  r.episode_steps = ex.steps();
  return r;
}

namespace {

std::string Facts(const RuntimeSession& session, const std::string& task, const std::string& instruction) {
  const exec::Executor& ex = session.executor();
  return "Episode of task '" + task + "'.\nInstruction: " + instruction +
         "\nGoal: these predicates must all hold at once: " + Join(ex.goal(), ", ") +
         ".\nLimits: " + std::to_string(session.options().max_requests) +
         " tool requests in this episode (every call counts, refused ones too); a policy call lasts 1 to " +
         std::to_string(ex.options().max_call_steps) + " control steps; the episode ends after " +
         std::to_string(ex.options().episode_cap) +
         " control steps or at the goal.\nStart with catalogue and observe. Act only through the tools; call finish "
         "when the goal holds or nothing is left to try.";
}

std::string Context(const RuntimeSession& session) {
  // AssembleContext puts this under its "## Notebook" heading.
  std::string text;
  if (session.notes().empty())
    text += "(empty: write your plan and what each call achieved with the notebook tool; older turns are dropped "
            "from the conversation, the notebook is not)\n";
  for (const auto& note : session.notes()) text += "- " + note + "\n";
  const exec::Executor& ex = session.executor();
  text += "\n## Episode so far\nrequests used: " + std::to_string(session.requests()) + " of " +
          std::to_string(session.options().max_requests) + "; control steps: " + std::to_string(ex.steps()) + " of " +
          std::to_string(ex.options().episode_cap) + "; policy calls: " + std::to_string(ex.calls()) +
          "; goal holds: " + (ex.goal_holds() ? "yes" : "no");
  return text;
}

}  // namespace

LlmAgentRun ComposeWithLlm(RuntimeSession& session, const std::string& task, const std::string& instruction,
                           const LlmAgentOptions& options) {
  options.Validate();
  LlmAgentRun run;
  if (session.finished()) {
    run.result = SummarizeSession(session);
    run.stop_reason = "finish";
    return run;
  }
  const json tools = agent::FunctionTools(session.DescribeTools());
  agent::LlmOptions llm = options.llm;
  llm.context_turns = options.context_turns;
  const json header = {{"role", "runtime"},
                       {"prompt", "prompts/runtime.md"},
                       {"prompt_sha256", RuntimePromptSha256()},
                       {"tools_sha256", Sha256Hex(tools.dump())},
                       {"task", task},
                       {"instruction", instruction},
                       {"goal", session.executor().goal()}};
  // Written beside its place and renamed there at the end: a half-written transcript
  // never appears under the final name, and an earlier one is replaced whole.
  if (!options.transcript.parent_path().empty()) fs::create_directories(options.transcript.parent_path());
  const fs::path partial = options.transcript.string() + ".partial";
  fs::remove(partial);
  std::optional<agent::ChatClient> holder;
  holder.emplace(llm, partial, header, options.replay);
  agent::ChatClient& client = *holder;
  if (client.replaying()) {
    const std::string recorded = client.replay_header().value("prompt_sha256", std::string());
    if (recorded != RuntimePromptSha256())
      throw agent::LlmReplayDivergence("replay '" + options.replay.string() +
                                       "': recorded with the runtime prompt sha256 " + recorded +
                                       ", but this binary's prompts/runtime.md has sha256 " + RuntimePromptSha256());
  }

  agent::Conversation conv;
  conv.system_prompt = RuntimePrompt();
  conv.facts = Facts(session, task, instruction);
  conv.tools = tools;
  conv.context = [&] { return Context(session); };
  conv.done = [&] { return session.finished() || session.requests_left() == 0; };
  conv.nudge = [&](bool length_cut) {
    std::string text = "No tool was called";
    if (length_cut) text += " (your reply was cut at max_tokens; be shorter)";
    return text + ". " + std::to_string(session.requests_left()) +
           " requests are left in this episode; act by calling a tool (finish when you are done).";
  };
  conv.call = [&](const agent::ChatToolCall& call, const agent::CallCost&) -> agent::CallAnswer {
    const agent::ToolResult r = session.Request(call.name, *call.arguments);
    return {r.ToJson(), r.ok ? "" : r.error.rule, true};
  };
  const agent::ConversationStats stats = agent::RunConversation(client, conv);

  if (session.finished()) {
    run.stop_reason = "finish";
  } else if (session.requests_left() == 0) {
    run.stop_reason = "request-limit";
    run.stop_detail = "the episode's " + std::to_string(session.options().max_requests) + " requests are used up";
  } else {
    run.stop_reason = stats.stop_reason;
    run.stop_detail = stats.stop_detail;
    session.Request("finish", {{"reason", "the agent stopped (" + stats.stop_reason + "): " + stats.stop_detail}});
  }
  run.result = SummarizeSession(session);
  if (run.result.finish_reason.empty()) run.result.finish_reason = run.stop_reason;
  run.model = client.model();
  run.model_requests = client.requests();
  run.attempts = client.attempts();
  run.retries = client.retries();
  run.replayed = client.replayed();
  run.prompt_tokens = client.prompt_tokens();
  run.completion_tokens = client.completion_tokens();
  run.usd = llm.Usd(run.prompt_tokens, run.completion_tokens);
  run.tool_calls = stats.tool_calls;
  run.refusals = stats.refusals;
  run.rejected = stats.rejected;
  run.repeated = stats.repeated;
  run.refused = stats.refused;
  client.Append({{"kind", "end"},
                 {"stop_reason", run.stop_reason},
                 {"stop_detail", run.stop_detail},
                 {"goal_reached", run.result.goal_reached},
                 {"goal_step", session.executor().goal_step()},
                 {"episode_steps", run.result.episode_steps},
                 {"calls", run.result.calls},
                 {"requests", run.model_requests},
                 {"tool_calls", run.tool_calls},
                 {"refusals", run.refusals},
                 {"prompt_tokens", run.prompt_tokens},
                 {"completion_tokens", run.completion_tokens},
                 {"usd", run.usd}});
  holder.reset();  // closes the file
  fs::rename(partial, options.transcript);
  return run;
}

}  // namespace appl::runtime
