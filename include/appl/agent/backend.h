// Choosing who designs in a session: the embedded deterministic designer (the offline
// default) or the language-model designer (live, or replayed from a recorded llm.jsonl).
// Commands that run design sessions (appl design, appl exp1) build a
// DesignerBackendOptions from their flags and call RunDesigner; both backends act only
// through the session's tools, so the session's rules apply unchanged.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/llm.h"
#include "appl/agent/session.h"

namespace appl::agent {

struct DesignerBackendOptions {
  std::string agent = "embedded";    ///< "embedded" or "llm"
  LlmOptions llm;                    ///< used when agent == "llm"
  std::filesystem::path replay;      ///< llm only: answer from this llm.jsonl instead of the model

  /// Throws appl::Error naming the option at fault (an unknown agent, a replay without
  /// llm, llm options out of range, a missing model outside replay).
  void Validate() const;
  /// What the session records as its designer: "embedded" or "llm:<model>" (for a
  /// replay without a model, the recorded transcript's model).
  std::string SessionDesignerName() const;
};

/// What either backend did, in common terms.
struct DesignerSummary {
  std::string agent;                 ///< "embedded" or "llm"
  std::string model;                 ///< llm only
  std::string stop_reason;           ///< "complete", or why the llm designer stopped early
  std::string stop_detail;
  std::string phase;                 ///< the session's phase at the end
  int refusals = 0;                  ///< calls the session refused (plus llm calls rejected before it)
  std::vector<std::string> refused;  ///< "<tool>: <rule>"
  int requests = 0, retries = 0;     ///< model requests and HTTP retries (0 for embedded)
  int replayed = 0;                  ///< of the requests, those answered from a recording
  int64_t input_tokens = 0, output_tokens = 0;
  double usd = 0;                    ///< at the llm options' prices
  std::map<std::string, std::string> families;  ///< embedded only: candidate -> family
  std::filesystem::path llm_transcript;         ///< llm only: <out_dir>/llm.jsonl
  nlohmann::json ToJson() const;
};

/// The model named in a recorded llm.jsonl header ("" when there is none).  Throws
/// appl::Error when the file cannot be read.
std::string RecordedModel(const std::filesystem::path& transcript);

/// Runs the chosen designer on `session` (whose evaluator provides the feedback).
/// Throws what the backend throws for unrecoverable problems (the embedded designer on a
/// required step it cannot recover from, LlmReplayDivergence on replay divergence);
/// an llm designer that stops early returns normally with its stop reason.
DesignerSummary RunDesigner(DesignSession& session, const DesignerBackendOptions& options);

}  // namespace appl::agent
