// The language-model runtime agent (docs/runtime.md, "The LLM runtime agent"): a chat
// model behind an OpenAI-compatible endpoint composes the library through the same
// runtime tools as the embedded composer (tools.h), so the episode's rules — the request
// cap, the executor's refusals, `finish` — apply unchanged.
//
// Each request carries the system prompt (prompts/runtime.md, embedded at build time),
// the episode's facts (the task, the case's instruction, the goal predicates, the
// limits), the episode's notebook (the session's own `notebook` tool) with the requests
// and steps used so far, and the last `context_turns` turns (six by default); nothing
// is carried from one episode to the next.  Every request and response goes to an
// llm.jsonl transcript (agent::ChatClient); replaying it answers every request from the
// recording, offline, and reproduces the episode exactly (the simulation and the
// policies are deterministic), failing loudly where the requests diverge.
//
// The conversation ends when the agent calls `finish`, when the episode's requests are
// used up, or for one of the conversation's stop reasons (agent/conversation.h: idle
// replies, repeated failing calls, the model's request budget, an unreachable model);
// the agent then finishes the session itself, naming the reason.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/llm.h"
#include "appl/runtime/composer.h"
#include "appl/runtime/tools.h"

namespace appl::runtime {

/// The runtime agent's prompt (prompts/runtime.md) and its SHA-256.
const std::string& RuntimePrompt();
std::string RuntimePromptSha256();

struct LlmAgentOptions {
  agent::LlmOptions llm;             ///< the endpoint, model and budgets (llm.context_turns is replaced)
  int context_turns = 6;             ///< turns sent in full, >= 1
  std::filesystem::path transcript;  ///< the llm.jsonl to write (required)
  std::filesystem::path replay;      ///< a recorded llm.jsonl to answer from instead of the model
  /// Throws appl::Error naming the option at fault.
  void Validate() const;
};

/// What the agent did in one episode.
struct LlmAgentRun {
  ComposerResult result;    ///< in the embedded composer's terms (SummarizeSession)
  std::string stop_reason;  ///< "finish" (the agent finished), "request-limit", or a conversation stop reason
  std::string stop_detail;
  std::string model;
  int model_requests = 0, attempts = 0, retries = 0, replayed = 0;
  int64_t prompt_tokens = 0, completion_tokens = 0;
  double usd = 0;
  int tool_calls = 0, refusals = 0, rejected = 0, repeated = 0;
  std::vector<std::string> refused;  ///< "<tool>: <rule>"
  nlohmann::json ToJson() const;
};

/// Runs the LLM runtime agent on `session` toward its executor's goal.  `task` and
/// `instruction` (the case's one-sentence description) go into the facts.  Throws
/// appl::Error for bad options and agent::LlmReplayDivergence when a replay diverges;
/// every other failure ends the episode with a stop reason.  A session already
/// finished returns at once.
LlmAgentRun ComposeWithLlm(RuntimeSession& session, const std::string& task, const std::string& instruction,
                           const LlmAgentOptions& options);

/// Any agent's episode in the embedded composer's terms, read from the session's
/// transcript: the calls the executor ran (`called`, in order), switches (a skill's call
/// naming another policy than its previous call), regressions (a goal predicate that
/// held after a call and not after a later one), the goal and the steps.
ComposerResult SummarizeSession(const RuntimeSession& session);

}  // namespace appl::runtime
