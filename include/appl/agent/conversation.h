// One tool-calling conversation with a chat model, the loop both language-model agents
// run: the Exp. 1 designer (llm.h, LlmDesigner) and the Exp. 2 runtime agent
// (runtime/llm_agent.h).  Each turn it assembles the context (AssembleContext: the system
// prompt, the facts, what `context` adds — a notebook, the state — and the last K turns),
// asks the model, and answers every tool call of the reply:
//
//   - arguments that are not JSON, or not an object, are rejected here, with the tool's
//     schema, and never reach the agent's tools;
//   - every other call goes to `call`, which answers it (ok or refused, with a rule);
//   - a refused or rejected call that repeats an earlier failing call exactly is marked
//     in its answer, and the `max_repeated_failures`-th repetition ends the conversation;
//   - a reply that calls no tool is answered with `nudge`, and `max_idle_replies` of them
//     in a row end it;
//   - the request budget and an unreachable model end it as stop reasons, not errors.
//
// Calls written as JSON in a reply's text (servers without native tool calls) count only
// when they name a tool; their results go back as one user message.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/llm.h"

namespace appl::agent {

/// How a conversation's tool call was answered.
struct CallAnswer {
  nlohmann::json result;  ///< {"ok": true, "value": ...} or {"ok": false, "error": {...}}
  std::string rule;       ///< the refusal's rule ("" when ok)
  bool reached_tools = true;  ///< false: answered before reaching the agent's tools (a rejection)
};

struct Conversation {
  std::string system_prompt;
  std::string facts;                              ///< the second message of every request
  nlohmann::json tools;  ///< Chat Completions function tools (their schemas check the calls)
  /// Text after the facts in every request (a notebook, the current state); may be "".
  std::function<std::string()> context;
  /// True when the conversation is over (checked before each request).
  std::function<bool()> done;
  /// The user message after a reply without a tool call (`length_cut`: the reply was cut
  /// at max_tokens).
  std::function<std::string(bool length_cut)> nudge;
  /// Answers a call whose arguments are a JSON object.  `cost` is the reply's tokens for
  /// the first call of a reply that `charged` accepts, zero otherwise.
  std::function<CallAnswer(const ChatToolCall& call, const CallCost& cost)> call;
  /// Whether a call of this tool is charged the reply's tokens (default: every tool).
  std::function<bool(const std::string& tool)> charged;
};

/// What a conversation did.
struct ConversationStats {
  std::string stop_reason;  ///< "" (done), "request-budget", "llm-unavailable", "idle", "repeated-failures"
  std::string stop_detail;
  int tool_calls = 0;   ///< calls that reached the agent's tools
  int refusals = 0;     ///< of those, refused
  int rejected = 0;     ///< calls refused before reaching them (bad JSON, ...) or by `call` with reached_tools false
  int repeated = 0;     ///< failing calls identical to an earlier failing call
  std::vector<std::string> refused;  ///< "<tool>: <rule>" of each refusal and rejection
};

/// Runs the conversation until `done`, a stop reason, or an exception other than
/// LlmBudgetExhausted and LlmUnavailable (LlmReplayDivergence is never caught).
ConversationStats RunConversation(ChatClient& client, const Conversation& conversation);

/// Tools as a Toolbox describes them ([{name, description, schema}]) in the Chat
/// Completions form ([{type: function, function: {name, description, parameters}}]).
nlohmann::json FunctionTools(const nlohmann::json& described);

/// A failure answer in the tools' wire form.
nlohmann::json RejectionJson(const std::string& field, const std::string& value, const std::string& rule,
                             const std::string& message);

/// `text` cut to `max_chars` with a note saying how long it was.
std::string CutToolResult(const std::string& text, size_t max_chars);

}  // namespace appl::agent
