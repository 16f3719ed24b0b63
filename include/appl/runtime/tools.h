// The runtime agent's tools: one episode's session over an executor (exec/executor.h) and
// a catalogue (catalogue.h).  Whatever composes the library — the embedded composer
// (composer.h) or a language model — acts only through these requests:
//
//   catalogue      the skills and their policies with verification summaries
//   read_contract  one policy's interface: d (PRIOR.md), h (HANDOFF cues), s (SUPPORT.json)
//                  with the applicability check computed at the current state, v
//                  (verification), its usage note and argument schema
//   observe        the episode now: state, metrics, predicates, goal (Executor::Observe)
//   call_policy    one policy call (exec/call.h), answered with the executor's CallOutcome
//   notebook       append a note and/or read the episode's notes
//   finish         end the episode's session with a reason
//
// Every request counts toward a cap (128 by default); later ones are refused with rule
// "request-limit", and every request after `finish` with "session-finished".  A bad
// request (unknown tool, arguments against the tool's schema, a call the executor
// refuses) is answered with a ToolError naming field, value and rule and changes nothing
// but the request count and the transcript.  Request never throws.
//
// The transcript holds one JSON object per request, in order (docs/runtime.md):
//   {"turn": 1, "tool": "observe", "args": {...}, "result": {"ok": true, "value": ...}}
#pragma once

#include <algorithm>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/tools.h"
#include "appl/exec/executor.h"
#include "appl/runtime/catalogue.h"

namespace appl::runtime {

struct SessionOptions {
  int max_requests = 128;     ///< requests per episode, >= 1
  int max_notes = 256;        ///< notebook entries per episode, >= 1
  int max_note_chars = 2000;  ///< characters per note, >= 1
  /// Throws appl::Error naming the option, the value and the allowed range.
  void Validate() const;
};

/// One request and its answer.
struct TranscriptEntry {
  int turn = 0;  ///< 1, 2, ...
  std::string tool;
  nlohmann::json args;
  agent::ToolResult result;

  nlohmann::json ToJson() const;
  /// Throws appl::Error naming the missing or mistyped key.
  static TranscriptEntry FromJson(const nlohmann::json& j);
};

/// JSON lines, one entry per line / read back (throws appl::Error naming the line).
std::string TranscriptToJsonl(const std::vector<TranscriptEntry>& entries);
std::vector<TranscriptEntry> TranscriptFromJsonl(const std::string& text);

class RuntimeSession {
 public:
  /// `executor` and `catalogue` must outlive the session; the catalogue is validated
  /// against the executor's task (Catalogue::Validate).  Throws appl::Error for a bad
  /// catalogue or options.
  RuntimeSession(exec::Executor& executor, const Catalogue& catalogue, SessionOptions options = {});
  ~RuntimeSession();
  RuntimeSession(const RuntimeSession&) = delete;
  RuntimeSession& operator=(const RuntimeSession&) = delete;

  /// Answers one request and records it in the transcript.  Never throws.
  agent::ToolResult Request(const std::string& tool, const nlohmann::json& args);

  /// The tools with their descriptions and argument schemas (what an agent is shown).
  nlohmann::json DescribeTools() const;
  const std::vector<TranscriptEntry>& transcript() const { return transcript_; }
  const std::vector<std::string>& notes() const { return notes_; }
  int requests() const { return static_cast<int>(transcript_.size()); }
  int requests_left() const { return std::max(0, options_.max_requests - requests()); }
  bool finished() const { return finished_; }
  const std::string& finish_reason() const { return finish_reason_; }
  const exec::Executor& executor() const { return executor_; }
  const Catalogue& catalogue() const { return catalogue_; }
  const SessionOptions& options() const { return options_; }

 private:
  void Register();
  nlohmann::json ReadContract(const nlohmann::json& args) const;
  /// The policy's applicability check at the episode's current state for a call with
  /// `args` (null when the catalogue shows no support for it; {"error"} for arguments the
  /// policy refuses).
  nlohmann::json Applicability(const CataloguePolicy& policy,
                               const nlohmann::json& args = nlohmann::json::object()) const;
  nlohmann::json Observe(const nlohmann::json& args) const;
  nlohmann::json CallPolicy(const nlohmann::json& args);
  nlohmann::json Notebook(const nlohmann::json& args);
  nlohmann::json Finish(const nlohmann::json& args);

  exec::Executor& executor_;
  const Catalogue& catalogue_;
  SessionOptions options_;
  agent::Toolbox tools_;
  std::vector<TranscriptEntry> transcript_;
  std::vector<std::string> notes_;
  bool finished_ = false;
  std::string finish_reason_;
};

}  // namespace appl::runtime
