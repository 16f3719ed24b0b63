// The design session's transcript and its replay (see session_transcript.h, session.h).
#include "session_transcript.h"

#include "appl/core/error.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

SessionTranscript::SessionTranscript(fs::path path) : path_(std::move(path)) {
  out_.open(path_, std::ios::out | std::ios::app);
  APPL_CHECK(out_.is_open(), "session out_dir ", path_.parent_path().string(), ": cannot create ",
             path_.filename().string());
}

void SessionTranscript::Append(const json& line) {
  out_ << line.dump() << "\n";
  out_.flush();
  APPL_CHECK(out_.good(), "transcript ", path_.string(), ": write failed");
}

void SessionTranscript::WriteHeader(const SessionOptions& o, const std::string& data_sha256,
                                    const std::vector<std::string>& tools) {
  Append({{"kind", "session"},
          {"format", "appl-design-transcript"},
          {"version", 1},
          {"task", o.task},
          {"n", o.n},
          {"designer", o.designer},
          {"data_sha256", data_sha256},
          {"check_recipe", o.check_recipe.ToJson()},
          {"tools", tools}});
}

void SessionTranscript::WriteCall(int seq, const std::string& tool, const json& args, const ToolResult& result,
                                  SessionPhase before, SessionPhase after, double wall_s, const CallCost& cost) {
  Append({{"kind", "call"},
          {"seq", seq},
          {"tool", tool},
          {"args", args},
          {"result", result.ToJson()},
          {"phase_before", PhaseName(before)},
          {"phase_after", PhaseName(after)},
          {"wall_s", wall_s},
          {"cost", cost.ToJson()}});
}

ReplayReport ReplayTranscript(const fs::path& transcript, DesignSession& fresh) {
  std::ifstream in(transcript);
  APPL_CHECK(in.is_open(), "transcript ", transcript.string(), ": cannot be read");
  ReplayReport report;
  std::string line;
  int line_no = 0;
  const SessionSummary state = fresh.Summary();
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const json::exception& e) {
      throw Error("transcript " + transcript.string() + ":" + std::to_string(line_no) + ": not JSON (" + e.what() + ")");
    }
    const std::string kind = j.value("kind", "");
    if (kind == "session") {
      APPL_CHECK(j.value("task", "") == state.task && j.value("n", 0) == state.n, "transcript ", transcript.string(),
                 ": recorded for ", j.value("task", ""), " n=", j.value("n", 0), ", replayed into ", state.task,
                 " n=", state.n);
      APPL_CHECK(j.value("data_sha256", "") == state.data_sha256, "transcript ", transcript.string(), ": data_sha256 ",
                 j.value("data_sha256", ""), " differs from the session's ", state.data_sha256);
      continue;
    }
    APPL_CHECK(kind == "call", "transcript ", transcript.string(), ":", line_no, ": kind '", kind,
               "' (expected session or call)");
    const ToolResult r =
        fresh.Call(j.at("tool").get<std::string>(), j.at("args"), CallCost::FromJson(j.value("cost", json::object())));
    ++report.calls;
    const json replayed = r.ToJson();
    if (replayed != j.at("result"))
      report.mismatches.push_back({j.value("seq", 0), j.at("tool").get<std::string>(), j.at("result"), replayed});
  }
  return report;
}

}  // namespace appl::agent
