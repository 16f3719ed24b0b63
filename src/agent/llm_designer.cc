// The LLM designer: a conversation loop that shows the model the session's tools, passes
// every call it makes to DesignSession::Call, and answers it with the result.  Arguments
// that are not JSON, or not an object, are answered with an error and the tool's schema
// without reaching the session; identical failing calls are counted and reported back.
#include <map>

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
json ToolsForModel(const json& described) {
  json tools = json::array();
  auto add = [&](const std::string& name, const std::string& description, const json& schema) {
    tools.push_back({{"type", "function"},
                     {"function", {{"name", name}, {"description", description}, {"parameters", schema}}}});
  };
  for (const auto& t : described)
    add(t.at("name").get<std::string>(), t.at("description").get<std::string>(), t.at("schema"));
  add(kNotebookTool,
      "Adds to (mode append, the default) or replaces (mode replace) your notebook, which is sent with every "
      "request even when older turns are dropped; it does not change the session.",
      NotebookSchema());
  return tools;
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

std::string Cut(const std::string& text, size_t max_chars) {
  if (text.size() <= max_chars) return text;
  return text.substr(0, max_chars) + "\n[cut: this result has " + std::to_string(text.size()) +
         " characters and only the first " + std::to_string(max_chars) +
         " are shown; ask for fewer rows or fields]";
}

json Rejection(const std::string& field, const std::string& value, const std::string& rule, const std::string& message) {
  return {{"ok", false}, {"error", {{"field", field}, {"value", value}, {"rule", rule}, {"message", message}}}};
}

}  // namespace

LlmDesigner::LlmDesigner(LlmOptions options, fs::path replay) : opt_(std::move(options)), replay_(std::move(replay)) {}

LlmRun LlmDesigner::Run(DesignSession& session) {
  const SessionOptions& so = session.options();
  const json described = session.DescribeTools();
  const json tools = ToolsForModel(described);
  std::map<std::string, json> schemas;
  for (const auto& t : described) schemas[t.at("name").get<std::string>()] = t.at("schema");
  schemas[kNotebookTool] = NotebookSchema();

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

  const std::string facts = Facts(session);
  std::vector<ChatTurn> turns;
  std::string notebook;
  std::map<std::string, int> failures;  // tool + arguments + rule -> times seen
  int idle = 0;
  bool stop = false;

  while (!stop && session.current_phase() != SessionPhase::kComplete) {
    const std::string state = "\n\n## Session state\nphase: " + session.phase() + "; next: " + NextStep(session.current_phase());
    const std::vector<json> messages =
        AssembleContext(DesignerPrompt(), facts, notebook + state, turns, opt.context_turns, opt.max_context_chars);
    ChatReply reply;
    try {
      reply = client.Complete(messages, tools);
    } catch (const LlmBudgetExhausted& e) {
      run.stop_reason = "request-budget";
      run.stop_detail = e.what();
      break;
    } catch (const LlmUnavailable& e) {
      run.stop_reason = "llm-unavailable";
      run.stop_detail = e.what();
      break;
    }

    ChatTurn turn;
    if (reply.embedded_calls) {
      // JSON in prose is a call only if it names a tool: a model that shows a program
      // input ({"name": "rel", "expr": ...}) in its text has not called anything.
      std::vector<ChatToolCall> named;
      for (auto& c : reply.tool_calls)
        if (schemas.count(c.name)) named.push_back(std::move(c));
      reply.tool_calls = std::move(named);
      reply.embedded_calls = !reply.tool_calls.empty();
    }
    if (reply.tool_calls.empty()) {
      turn.assistant = {{"role", "assistant"}, {"content", reply.content}};
      if (++idle >= opt.max_idle_replies) {
        run.stop_reason = "idle";
        run.stop_detail = std::to_string(idle) + " replies in a row called no tool";
        break;
      }
      std::string nudge = "No tool was called";
      if (reply.finish_reason == "length") nudge += " (your reply was cut at max_tokens; be shorter)";
      nudge += ". The session is in phase '" + session.phase() + "'; next: " + NextStep(session.current_phase()) +
               ". Act by calling a tool.";
      turn.replies.push_back({{"role", "user"}, {"content", nudge}});
      turns.push_back(std::move(turn));
      continue;
    }
    idle = 0;

    // The assistant message as it goes back to the server: native calls keep (or get)
    // their ids and string arguments; calls read from the text stay text.
    if (reply.embedded_calls) {
      turn.assistant = {{"role", "assistant"}, {"content", reply.content}};
    } else {
      json calls = json::array();
      for (const auto& c : reply.tool_calls)
        calls.push_back({{"id", c.id},
                         {"type", "function"},
                         {"function", {{"name", c.name}, {"arguments", c.arguments_text}}}});
      turn.assistant = {{"role", "assistant"},
                        {"content", reply.content.empty() ? json(nullptr) : json(reply.content)},
                        {"tool_calls", calls}};
    }

    bool cost_given = false;
    std::string embedded_results;
    for (const auto& call : reply.tool_calls) {
      json result;
      std::string rule;
      const bool known = schemas.count(call.name) > 0;
      if (!call.arguments) {
        rule = "malformed-json";
        result = Rejection("arguments", call.arguments_text.substr(0, 300), rule,
                           "the arguments are not valid JSON (" + call.parse_error +
                               "); send one JSON object that matches the tool's schema");
        ++run.rejected;
      } else if (!call.arguments->is_object()) {
        rule = "arguments-not-object";
        result = Rejection("arguments", call.arguments_text.substr(0, 300), rule,
                           std::string("the arguments must be a JSON object, got ") + call.arguments->type_name());
        ++run.rejected;
      } else if (call.name == kNotebookTool) {
        if (auto err = ValidateAgainstSchema(NotebookSchema(), *call.arguments)) {
          rule = err->rule;
          result = ToolResult::Fail(*err).ToJson();
          ++run.rejected;
        } else {
          const std::string text = call.arguments->at("text").get<std::string>();
          if (call.arguments->value("mode", std::string("append")) == "replace")
            notebook = text;
          else
            notebook += (notebook.empty() ? "" : "\n") + text;
          if (notebook.size() > kNotebookMax) notebook = notebook.substr(notebook.size() - kNotebookMax);
          ++run.notebook_writes;
          result = {{"ok", true}, {"value", {{"notebook_chars", notebook.size()}}}};
        }
      } else {
        CallCost cost;
        if (!cost_given) {  // a reply's tokens are charged to its first session call
          cost.input_tokens = reply.prompt_tokens;
          cost.output_tokens = reply.completion_tokens;
          cost.usd = (static_cast<double>(reply.prompt_tokens) * opt.usd_per_mtok_input +
                      static_cast<double>(reply.completion_tokens) * opt.usd_per_mtok_output) /
                     1e6;
          cost_given = true;
        }
        const ToolResult r = session.Call(call.name, *call.arguments, cost);
        ++run.tool_calls;
        result = r.ToJson();
        if (!r.ok) {
          rule = r.error.rule;
          ++run.refusals;
        }
      }
      if (!rule.empty()) {
        run.refused.push_back(call.name + ": " + rule);
        // What the model needs to repair the call: the schema, or the list of tools.
        if (known && (rule.rfind("schema", 0) == 0 || rule == "malformed-json" || rule == "arguments-not-object"))
          result["schema"] = schemas.at(call.name);
        if (!known) {
          json names = json::array();
          for (const auto& [name, s] : schemas) names.push_back(name);
          result["tools"] = names;
        }
        const std::string key =
            call.name + "\n" + (call.arguments ? call.arguments->dump() : call.arguments_text) + "\n" + rule;
        const int seen = ++failures[key];
        if (seen > 1) {
          ++run.repeated;
          result["repeated"] = seen;
          result["notice"] = "this exact call has now failed " + std::to_string(seen) +
                             " times with the same error; repeating it will not help: change the arguments or do "
                             "something else";
          if (seen >= opt.max_repeated_failures) {
            stop = true;
            run.stop_reason = "repeated-failures";
            run.stop_detail = call.name + " failed " + std::to_string(seen) + " times with rule " + rule;
          }
        }
      }
      const std::string content = Cut(result.dump(), opt.max_tool_result_chars);
      if (reply.embedded_calls)
        embedded_results += "\n\n### " + call.name + " (" + call.id + ")\n" + content;
      else
        turn.replies.push_back({{"role", "tool"}, {"tool_call_id", call.id}, {"content", content}});
    }
    if (reply.embedded_calls)
      turn.replies.push_back(
          {{"role", "user"}, {"content", "Results of the tool calls in your last message, in order:" + embedded_results}});
    turns.push_back(std::move(turn));
  }

  run.phase = session.phase();
  if (run.phase == "complete") run.stop_reason = "complete";
  run.requests = client.requests();
  run.attempts = client.attempts();
  run.retries = client.retries();
  run.replayed = client.replayed();
  run.prompt_tokens = client.prompt_tokens();
  run.completion_tokens = client.completion_tokens();
  run.usd = (static_cast<double>(run.prompt_tokens) * opt.usd_per_mtok_input +
             static_cast<double>(run.completion_tokens) * opt.usd_per_mtok_output) /
            1e6;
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
