// The design session's transcript: transcript.jsonl, one JSON object per line, flushed
// after each line (private to the agent module; the format is in docs/agent.md).
#pragma once

#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "appl/agent/session.h"

namespace appl::agent {

class SessionTranscript {
 public:
  /// Opens `path` for appending; throws appl::Error when it cannot be created.
  explicit SessionTranscript(std::filesystem::path path);

  /// The first line: {kind: session, format, version, task, n, designer, data_sha256,
  /// check_recipe, tools}.
  void WriteHeader(const SessionOptions& options, const std::string& data_sha256, const std::vector<std::string>& tools);
  /// One call, accepted or refused.
  void WriteCall(int seq, const std::string& tool, const nlohmann::json& args, const ToolResult& result,
                 SessionPhase before, SessionPhase after, double wall_s, const CallCost& cost);
  const std::filesystem::path& path() const { return path_; }

 private:
  void Append(const nlohmann::json& line);
  std::filesystem::path path_;
  std::ofstream out_;
};

}  // namespace appl::agent
