// The tool-calling loop shared by the language-model agents (conversation.h).
#include "appl/agent/conversation.h"

namespace appl::agent {
using nlohmann::json;

json RejectionJson(const std::string& field, const std::string& value, const std::string& rule,
                   const std::string& message) {
  return {{"ok", false}, {"error", {{"field", field}, {"value", value}, {"rule", rule}, {"message", message}}}};
}

json FunctionTools(const json& described) {
  json tools = json::array();
  for (const auto& t : described)
    tools.push_back({{"type", "function"},
                     {"function",
                      {{"name", t.at("name")}, {"description", t.at("description")}, {"parameters", t.at("schema")}}}});
  return tools;
}

std::string CutToolResult(const std::string& text, size_t max_chars) {
  if (text.size() <= max_chars) return text;
  return text.substr(0, max_chars) + "\n[cut: this result has " + std::to_string(text.size()) +
         " characters and only the first " + std::to_string(max_chars) +
         " are shown; ask for fewer rows or fields]";
}

ConversationStats RunConversation(ChatClient& client, const Conversation& c) {
  const LlmOptions& opt = client.options();
  std::map<std::string, json> schemas;  // tool name -> argument schema
  for (const auto& t : c.tools) schemas[t.at("function").at("name").get<std::string>()] = t.at("function").at("parameters");
  ConversationStats stats;
  std::vector<ChatTurn> turns;
  std::map<std::string, int> failures;  // tool + arguments + rule -> times seen
  int idle = 0;
  bool stop = false;

  while (!stop && !c.done()) {
    const std::vector<json> messages = AssembleContext(c.system_prompt, c.facts, c.context ? c.context() : "",
                                                       turns, opt.context_turns, opt.max_context_chars);
    ChatReply reply;
    try {
      reply = client.Complete(messages, c.tools);
    } catch (const LlmBudgetExhausted& e) {
      stats.stop_reason = "request-budget";
      stats.stop_detail = e.what();
      break;
    } catch (const LlmUnavailable& e) {
      stats.stop_reason = "llm-unavailable";
      stats.stop_detail = e.what();
      break;
    }

    ChatTurn turn;
    if (reply.embedded_calls) {
      // JSON in prose is a call only if it names a tool: a model that shows an example
      // object in its text has not called anything.
      std::vector<ChatToolCall> named;
      for (auto& call : reply.tool_calls)
        if (schemas.count(call.name)) named.push_back(std::move(call));
      reply.tool_calls = std::move(named);
      reply.embedded_calls = !reply.tool_calls.empty();
    }
    if (reply.tool_calls.empty()) {
      turn.assistant = {{"role", "assistant"}, {"content", reply.content}};
      if (++idle >= opt.max_idle_replies) {
        stats.stop_reason = "idle";
        stats.stop_detail = std::to_string(idle) + " replies in a row called no tool";
        break;
      }
      turn.replies.push_back({{"role", "user"}, {"content", c.nudge(reply.finish_reason == "length")}});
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
      for (const auto& call : reply.tool_calls)
        calls.push_back({{"id", call.id},
                         {"type", "function"},
                         {"function", {{"name", call.name}, {"arguments", call.arguments_text}}}});
      turn.assistant = {{"role", "assistant"},
                        {"content", reply.content.empty() ? json(nullptr) : json(reply.content)},
                        {"tool_calls", calls}};
    }

    bool cost_given = false;
    std::string embedded_results;
    for (const auto& call : reply.tool_calls) {
      CallAnswer answer;
      const bool known = schemas.count(call.name) > 0;
      if (!call.arguments) {
        answer = {RejectionJson("arguments", call.arguments_text.substr(0, 300), "malformed-json",
                                "the arguments are not valid JSON (" + call.parse_error +
                                    "); send one JSON object that matches the tool's schema"),
                  "malformed-json", false};
      } else if (!call.arguments->is_object()) {
        answer = {RejectionJson("arguments", call.arguments_text.substr(0, 300), "arguments-not-object",
                                std::string("the arguments must be a JSON object, got ") +
                                    call.arguments->type_name()),
                  "arguments-not-object", false};
      } else {
        CallCost cost;
        if (!cost_given && (!c.charged || c.charged(call.name))) {  // a reply's tokens go to its first charged call
          cost.input_tokens = reply.prompt_tokens;
          cost.output_tokens = reply.completion_tokens;
          cost.usd = opt.Usd(reply.prompt_tokens, reply.completion_tokens);
          cost_given = true;
        }
        answer = c.call(call, cost);
      }
      if (answer.reached_tools) {
        ++stats.tool_calls;
        if (!answer.rule.empty()) ++stats.refusals;
      } else if (!answer.rule.empty()) {
        ++stats.rejected;
      }
      json& result = answer.result;
      const std::string& rule = answer.rule;
      if (!rule.empty()) {
        stats.refused.push_back(call.name + ": " + rule);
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
          ++stats.repeated;
          result["repeated"] = seen;
          result["notice"] = "this exact call has now failed " + std::to_string(seen) +
                             " times with the same error; repeating it will not help: change the arguments or do "
                             "something else";
          if (seen >= opt.max_repeated_failures) {
            stop = true;
            stats.stop_reason = "repeated-failures";
            stats.stop_detail = call.name + " failed " + std::to_string(seen) + " times with rule " + rule;
          }
        }
      }
      const std::string content = CutToolResult(result.dump(), opt.max_tool_result_chars);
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
  return stats;
}

}  // namespace appl::agent
