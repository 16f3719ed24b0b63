// The language-model backend of the design session (docs/agent.md, "The LLM designer"):
// a Chat Completions client for any OpenAI-compatible endpoint (hosted APIs, vLLM,
// Ollama's /v1, llama.cpp's server) with tool calling, and the designer that drives a
// DesignSession with it.
//
//   LlmOptions       endpoint, model, key, sampling, timeouts, retries, budgets
//   ParseChatReply   the tolerant reader of one response body (arguments as a string or
//                    an object, missing call ids, finish_reason variants, tool calls
//                    embedded in the content as JSON when a server has no native ones)
//   ChatClient       one conversation's requests: HTTP over libcurl with bounded retries
//                    (exponential backoff with seeded jitter on 429, 5xx, timeouts), a
//                    request budget, and a JSONL transcript of every request and
//                    response (the key never appears in it); or, in replay mode, the
//                    answers of a recorded transcript, matched by the SHA-256 of the
//                    canonical request body, failing loudly on divergence
//   AssembleContext  what is sent each turn: the system prompt, the session facts, the
//                    notebook and the last K turns, never separating an assistant's tool
//                    calls from their results
//   LlmDesigner      runs a whole session: every tool call goes through
//                    DesignSession::Call, so the session's rules apply unchanged
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/session.h"
#include "appl/core/error.h"

namespace appl::agent {

/// How the client reaches the model and how much it may ask of it.
struct LlmOptions {
  std::string base_url = "https://api.openai.com/v1";  ///< "<base_url>/chat/completions" is posted to
  std::string model;                                   ///< required (or taken from a replayed transcript)
  std::string api_key;                                 ///< empty: no Authorization header (local servers)
  double temperature = 0;
  int max_tokens = 4096;                               ///< per response
  double connect_timeout_s = 10;
  double request_timeout_s = 120;                      ///< per HTTP attempt
  int max_retries = 4;                                 ///< further attempts after a retryable failure
  double backoff_initial_s = 1;                        ///< first retry waits about this long
  double backoff_max_s = 30;                           ///< no wait is longer
  uint64_t jitter_seed = 0;                            ///< the backoff jitter is a function of this seed
  int max_requests = 200;                              ///< requests per session (the budget)
  int context_turns = 16;                              ///< K: the last K turns are sent in full
  size_t max_context_chars = 400000;                   ///< older turns are dropped beyond this size
  size_t max_tool_result_chars = 60000;                ///< longer tool results are cut, with a note
  int max_repeated_failures = 4;                       ///< the same failing call this often ends the session
  int max_idle_replies = 3;                            ///< consecutive replies without a tool call before stopping
  /// With a replay: once the recorded requests are used up, or at a recorded failure,
  /// go on with the live model (resuming an interrupted session) instead of failing.
  bool resume = false;
  /// Prices in USD per million tokens, for the `usd` of each call's cost (0: not priced).
  double usd_per_mtok_input = 0, usd_per_mtok_output = 0;
  /// Waits between attempts; the default sleeps.  Tests inject one that records.
  std::function<void(double seconds)> sleep;

  /// Throws appl::Error naming the option at fault.
  void Validate() const;
  /// The cost of these tokens at the prices above, in USD.
  double Usd(int64_t input_tokens, int64_t output_tokens) const {
    return (static_cast<double>(input_tokens) * usd_per_mtok_input +
            static_cast<double>(output_tokens) * usd_per_mtok_output) /
           1e6;
  }
};

/// Reads the key: `key_file` when given (whitespace trimmed), else APPL_LLM_API_KEY, else
/// OPENAI_API_KEY, else "".  Throws appl::Error naming the file when it cannot be read or
/// is empty.  The key itself never appears in a message.
std::string ReadApiKey(const std::filesystem::path& key_file);

/// One tool call of an assistant message, normalized.
struct ChatToolCall {
  std::string id;                 ///< the server's id, or a synthesized "call_<request>_<k>"
  std::string name;
  std::string arguments_text;     ///< as received (a string, or the object's dump())
  std::optional<nlohmann::json> arguments;  ///< parsed; empty when the text is not JSON
  std::string parse_error;        ///< why `arguments` is empty
  bool id_synthesized = false;
  bool arguments_were_object = false;
};

/// One assistant reply, normalized.
struct ChatReply {
  std::string content;               ///< text ("" when none)
  std::vector<ChatToolCall> tool_calls;
  std::string finish_reason;         ///< as sent ("" when absent)
  bool embedded_calls = false;       ///< the calls were read from JSON in `content`
  int64_t prompt_tokens = 0, completion_tokens = 0;
  nlohmann::json raw_message;        ///< choices[0].message as received
};

/// Parses a Chat Completions response body.  `request_index` seeds the ids synthesized
/// for calls without one.  Throws appl::Error when the body has no choices[0].message.
ChatReply ParseChatReply(const nlohmann::json& body, int request_index);

/// Tool calls written as JSON in a message's text: inside <tool_call>...</tool_call>
/// tags, after a [TOOL_CALLS] marker, in a ```json fenced block, or the whole text,
/// holding {"name", "arguments"} (or "parameters"), a list of them, or
/// {"tool_calls": [...]}.  Empty when there are none.
std::vector<ChatToolCall> ExtractEmbeddedToolCalls(const std::string& content, int request_index);

/// The SHA-256 of a request body's canonical text (sorted keys, no whitespace).
std::string RequestSha256(const nlohmann::json& body);

/// Failures the designer turns into a stop reason rather than an exception.
class LlmBudgetExhausted : public Error {
 public:
  using Error::Error;
};
class LlmUnavailable : public Error {  ///< retries spent, or a status that is not retryable
 public:
  using Error::Error;
};
/// A replayed session asked something the transcript did not record.  Never caught.
class LlmReplayDivergence : public Error {
 public:
  using Error::Error;
};

/// One HTTP attempt, as seen by the retry loop.
struct HttpAttempt {
  long status = 0;            ///< 0 when no response arrived
  std::string body;
  bool timed_out = false;
  std::string transport_error;  ///< libcurl's text for a failure without a response
  double retry_after_s = -1;    ///< the Retry-After header, when present
  double wall_s = 0;
};

/// Posts `body` to `url` with libcurl (HTTP/1.1 or HTTPS).  Never throws for network
/// failures: they come back in the attempt.
HttpAttempt HttpPostJson(const std::string& url, const std::string& api_key, const std::string& body,
                         double connect_timeout_s, double request_timeout_s);

/// The conversation's requests: live (HTTP) or replayed (a recorded transcript).
class ChatClient {
 public:
  /// `transcript` is created (appended to) and receives a header line with `header`
  /// merged into {"kind": "header", "format": "appl-llm-transcript", "version": 1, ...}.
  /// With `replay` non-empty no request leaves the process: each is answered from that
  /// transcript (with options.resume, requests beyond it, or at a recorded failure, go
  /// to the live model).  Throws appl::Error for bad options or an unreadable replay file.
  ChatClient(LlmOptions options, std::filesystem::path transcript, nlohmann::json header,
             std::filesystem::path replay = {});
  ~ChatClient();
  ChatClient(const ChatClient&) = delete;
  ChatClient& operator=(const ChatClient&) = delete;

  /// Sends {model, messages, tools, tool_choice: "auto", temperature, max_tokens}.
  /// Throws LlmBudgetExhausted when the budget is spent (nothing is sent), LlmUnavailable
  /// when every attempt failed or the status is not retryable, LlmReplayDivergence when a
  /// replayed request differs from the recorded one (naming the request index and the
  /// first differing field).
  ChatReply Complete(const nlohmann::json& messages, const nlohmann::json& tools);

  int requests() const { return requests_; }        ///< logical requests answered or failed
  int attempts() const { return attempts_; }        ///< HTTP attempts (0 in replay)
  int replayed() const { return replayed_; }        ///< requests answered from the recording
  int retries() const { return retries_; }
  int64_t prompt_tokens() const { return prompt_tokens_; }
  int64_t completion_tokens() const { return completion_tokens_; }
  std::vector<double> waits() const { return waits_; }  ///< every backoff wait, in order
  bool replaying() const { return !replay_path_.empty(); }
  /// The replayed transcript's header line (null when live).
  const nlohmann::json& replay_header() const { return replay_header_; }
  const LlmOptions& options() const { return opt_; }
  /// The model the requests name (the option, or the replayed transcript's).
  const std::string& model() const { return opt_.model; }
  /// Appends one more line (e.g. the designer's closing summary); the key is removed.
  void Append(nlohmann::json line);

 private:
  double Backoff(int retry, double retry_after_s);

  LlmOptions opt_;
  std::filesystem::path transcript_path_;
  std::ofstream transcript_;
  std::vector<nlohmann::json> replay_;  // recorded exchanges, in order
  nlohmann::json replay_header_;
  std::filesystem::path replay_path_;
  std::mt19937_64 rng_;
  int requests_ = 0, attempts_ = 0, retries_ = 0, replayed_ = 0;
  int64_t prompt_tokens_ = 0, completion_tokens_ = 0;
  std::vector<double> waits_;
};

/// One exchange of the conversation: the assistant's message and what answered it (one
/// "tool" message per call id, or a user message for embedded calls and nudges).
struct ChatTurn {
  nlohmann::json assistant;
  std::vector<nlohmann::json> replies;
  size_t Chars() const;
};

/// The messages of one request: [system, facts, notebook?, the last K turns that fit in
/// max_chars (at least the newest)].  A turn is kept or dropped whole, so a tool call is
/// never separated from its result.  `dropped` receives the number of turns left out.
std::vector<nlohmann::json> AssembleContext(const std::string& system_prompt, const std::string& facts,
                                            const std::string& notebook, const std::vector<ChatTurn>& turns,
                                            int k, size_t max_chars, int* dropped = nullptr);

/// The Exp. 1 designer prompt (prompts/designer.md, embedded at build time) and its SHA-256.
const std::string& DesignerPrompt();
std::string DesignerPromptSha256();

/// What an LLM-driven session did.
struct LlmRun {
  std::string stop_reason;   ///< "complete", "request-budget", "llm-unavailable", "idle", "repeated-failures"
  std::string stop_detail;   ///< the error text for llm-unavailable
  std::string phase;         ///< the session's phase at the end
  int requests = 0, attempts = 0, retries = 0;
  int replayed = 0;          ///< requests answered from a recorded transcript
  int64_t prompt_tokens = 0, completion_tokens = 0;
  double usd = 0;            ///< the tokens at the options' prices
  int tool_calls = 0;        ///< calls passed to the session
  int refusals = 0;          ///< of those, refused by the session
  int rejected = 0;          ///< calls answered by the client without reaching the session (bad JSON, ...)
  int repeated = 0;          ///< failing calls identical to an earlier failing call
  int notebook_writes = 0;
  std::vector<std::string> refused;  ///< "<tool>: <rule>" of each refusal and rejection
  std::filesystem::path transcript;  ///< llm.jsonl
};

class LlmDesigner {
 public:
  /// `replay`: a recorded llm.jsonl to answer from instead of the model.
  explicit LlmDesigner(LlmOptions options, std::filesystem::path replay = {});

  /// Runs the session until q4 is recorded, the request budget is spent, the model stops
  /// calling tools, the same failing call repeats too often, or the model cannot be
  /// reached.  Writes <out_dir>/llm.jsonl.  Throws only LlmReplayDivergence (and
  /// appl::Error for bad options); every other failure is a stop reason.
  LlmRun Run(DesignSession& session);

 private:
  LlmOptions opt_;
  std::filesystem::path replay_;
};

/// The one tool of the designer that is not the session's: it edits the notebook that
/// is sent with every request.  Its calls never reach the session.
inline constexpr const char* kNotebookTool = "write_notes";

}  // namespace appl::agent
