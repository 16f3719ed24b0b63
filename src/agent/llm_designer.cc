// The LLM designer: a conversation (conversation.h) that shows the model the session's
// tools and its own notebook tool, passes every other call it makes to
// DesignSession::Call, and answers it with the result.

#include "appl/agent/conversation.h"
#include "appl/agent/llm.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json NotebookSchema() {
  return {{"type", "object"},
          {"properties",
           {{"text", {{"type", "string"}, {"minLength", 1}, {"maxLength", 8000}}},
            {"mode", {{"type", "string"}, {"enum", {"append", "replace"}}}}}},
          {"required", {"text"}},
          {"additionalProperties", false}};
}

constexpr size_t kNotebookMax = 16000;

// The session's tools and the notebook tool, as Chat Completions function tools.
json ToolsForModel(json described) {
  described.push_back({{"name", kNotebookTool},
                       {"description",
                        "Adds to (mode append, the default) or replaces (mode replace) your notebook, which is sent "
                        "with every request even when older turns are dropped; it does not change the session."},
                       {"schema", NotebookSchema()}});
  return FunctionTools(described);
}

std::string Facts(const DesignSession& session) {
  const SessionOptions& o = session.options();
  return "Design session for task '" + o.task + "' with N = " + std::to_string(o.n) +
         " demonstrations (D_" + std::to_string(o.n) + ", listed by read_bundle).\nLimits: read_demo_steps returns at "
         "most " + std::to_string(o.max_rows_per_call) + " rows per call; each candidate slot allows " +
         std::to_string(o.max_checks_per_candidate) +
         " interface checks in all.\nStart with read_bundle. Use only the tools; the session ends when q4 is recorded.";
}

std::string NextStep(SessionPhase phase) {
  switch (phase) {
    case SessionPhase::kInitial:
      return "write, check and submit A1, A2 and A3 in that order (or freeze a slot with submit_invalid)";
    case SessionPhase::kAwaitingFeedback: return "call get_dev_feedback";
    case SessionPhase::kRevision:
      return "record q3 with record_selection (the rule's choice), then write, check and submit A4 with parents";
    case SessionPhase::kAwaitingA4Feedback: return "call get_dev_feedback again to add A4";
    case SessionPhase::kFinal: return "record q4 with record_selection (the rule's choice)";
    case SessionPhase::kComplete: break;
  }
  return "nothing: the session is complete";
}

}  // namespace

LlmDesigner::LlmDesigner(LlmOptions options, fs::path replay) : opt_(std::move(options)), replay_(std::move(replay)) {}

LlmRun LlmDesigner::Run(DesignSession& session) {
  const SessionOptions& so = session.options();
  const json described = session.DescribeTools();
  const json tools = ToolsForModel(described);

  LlmRun run;
  run.transcript = so.out_dir / "llm.jsonl";
  const json header = {{"role", "designer"},
                       {"prompt", "prompts/designer.md"},
                       {"prompt_sha256", DesignerPromptSha256()},
                       {"tools_sha256", Sha256Hex(tools.dump())},
                       {"task", so.task},
                       {"n", so.n},
                       {"session_designer", so.designer}};
  ChatClient client(opt_, run.transcript, header, replay_);
  const LlmOptions& opt = client.options();
  if (client.replaying()) {
    // Said plainly rather than as a difference in /messages/0/content.
    const std::string recorded = client.replay_header().value("prompt_sha256", std::string());
    if (recorded != header.at("prompt_sha256").get<std::string>())
      throw LlmReplayDivergence("--replay '" + replay_.string() + "': recorded with the designer prompt sha256 " +
                                recorded + ", but this binary's prompts/designer.md has sha256 " +
                                header.at("prompt_sha256").get<std::string>());
  }

  std::string notebook;
  Conversation conv;
  conv.system_prompt = DesignerPrompt();
  conv.facts = Facts(session);
  conv.tools = tools;
  conv.context = [&] {
    return notebook + "\n\n## Session state\nphase: " + session.phase() + "; next: " + NextStep(session.current_phase());
  };
  conv.done = [&] { return session.current_phase() == SessionPhase::kComplete; };
  conv.nudge = [&](bool length_cut) {
    std::string nudge = "No tool was called";
    if (length_cut) nudge += " (your reply was cut at max_tokens; be shorter)";
    return nudge + ". The session is in phase '" + session.phase() + "'; next: " + NextStep(session.current_phase()) +
           ". Act by calling a tool.";
  };
  conv.charged = [](const std::string& tool) { return tool != kNotebookTool; };
  conv.call = [&](const ChatToolCall& call, const CallCost& cost) -> CallAnswer {
    if (call.name == kNotebookTool) {  // the notebook is the designer's, not the session's
      if (auto err = ValidateAgainstSchema(NotebookSchema(), *call.arguments))
        return {ToolResult::Fail(*err).ToJson(), err->rule, false};
      const std::string text = call.arguments->at("text").get<std::string>();
      if (call.arguments->value("mode", std::string("append")) == "replace")
        notebook = text;
      else
        notebook += (notebook.empty() ? "" : "\n") + text;
      if (notebook.size() > kNotebookMax) notebook = notebook.substr(notebook.size() - kNotebookMax);
      ++run.notebook_writes;
      return {json{{"ok", true}, {"value", {{"notebook_chars", notebook.size()}}}}, "", false};
    }
    const ToolResult r = session.Call(call.name, *call.arguments, cost);
    return {r.ToJson(), r.ok ? "" : r.error.rule, true};
  };
  const ConversationStats stats = RunConversation(client, conv);
  run.stop_reason = stats.stop_reason;
  run.stop_detail = stats.stop_detail;
  run.tool_calls = stats.tool_calls;
  run.refusals = stats.refusals;
  run.rejected = stats.rejected;
  run.repeated = stats.repeated;
  run.refused = stats.refused;

  run.phase = session.phase();
  if (run.phase == "complete") run.stop_reason = "complete";
  run.requests = client.requests();
  run.attempts = client.attempts();
  run.retries = client.retries();
  run.replayed = client.replayed();
  run.prompt_tokens = client.prompt_tokens();
  run.completion_tokens = client.completion_tokens();
  run.usd = opt.Usd(run.prompt_tokens, run.completion_tokens);
  client.Append({{"kind", "end"},
                 {"stop_reason", run.stop_reason},
                 {"stop_detail", run.stop_detail},
                 {"phase", run.phase},
                 {"requests", run.requests},
                 {"tool_calls", run.tool_calls},
                 {"refusals", run.refusals},
                 {"rejected", run.rejected},
                 {"repeated", run.repeated},
                 {"prompt_tokens", run.prompt_tokens},
                 {"completion_tokens", run.completion_tokens},
                 {"usd", run.usd}});
  return run;
}

}  // namespace appl::agent
