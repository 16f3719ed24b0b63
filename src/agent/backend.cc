// The designer backends behind one call: RunDesigner picks the embedded or the LLM
// designer and reports both in the same summary.
#include "appl/agent/backend.h"

#include <fstream>

#include "appl/agent/designer.h"
#include "appl/core/error.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

void DesignerBackendOptions::Validate() const {
  APPL_CHECK(agent == "embedded" || agent == "llm", "--agent '", agent, "': expected embedded or llm");
  APPL_CHECK(replay.empty() || agent == "llm", "--replay '", replay.string(), "': replays an llm session (--agent llm)");
  if (agent != "llm") return;
  APPL_CHECK(!llm.model.empty() || !replay.empty(),
             "--llm-model: required with --agent llm (or set APPL_LLM_MODEL, or --replay a transcript)");
  llm.Validate();
  if (!replay.empty()) {
    std::error_code ec;
    APPL_CHECK(fs::is_regular_file(replay, ec), "--replay '", replay.string(), "': does not exist or is not a file");
  }
}

std::string DesignerBackendOptions::SessionDesignerName() const {
  if (agent != "llm") return agent;
  const std::string model = !llm.model.empty() ? llm.model : RecordedModel(replay);
  return "llm:" + model;
}

std::string RecordedModel(const fs::path& transcript) {
  std::ifstream in(transcript);
  APPL_CHECK(in.is_open(), "--replay '", transcript.string(), "': cannot be read");
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    try {
      const json j = json::parse(line);
      if (j.value("kind", "") == "header") return j.value("model", "");
    } catch (const json::exception&) {
      return "";
    }
  }
  return "";
}

json DesignerSummary::ToJson() const {
  return {{"agent", agent},
          {"model", model},
          {"stop_reason", stop_reason},
          {"stop_detail", stop_detail},
          {"phase", phase},
          {"refusals", refusals},
          {"refused", refused},
          {"requests", requests},
          {"retries", retries},
          {"replayed", replayed},
          {"input_tokens", input_tokens},
          {"output_tokens", output_tokens},
          {"usd", usd},
          {"families", families},
          {"llm_transcript", llm_transcript.string()}};
}

DesignerSummary RunDesigner(DesignSession& session, const DesignerBackendOptions& options) {
  options.Validate();
  DesignerSummary s;
  s.agent = options.agent;
  if (options.agent == "embedded") {
    const DesignerRun run = EmbeddedDesigner().Run(session);
    s.refusals = run.refusals;
    s.refused = run.refused;
    for (const auto& p : run.proposals) s.families[p.candidate] = p.family;
    s.phase = session.phase();
    s.stop_reason = s.phase == "complete" ? "complete" : "incomplete";
    return s;
  }
  const LlmRun run = LlmDesigner(options.llm, options.replay).Run(session);
  s.model = options.llm.model.empty() ? RecordedModel(options.replay) : options.llm.model;
  s.stop_reason = run.stop_reason;
  s.stop_detail = run.stop_detail;
  s.phase = run.phase;
  s.refusals = run.refusals + run.rejected;
  s.refused = run.refused;
  s.requests = run.requests;
  s.retries = run.retries;
  s.replayed = run.replayed;
  s.input_tokens = run.prompt_tokens;
  s.output_tokens = run.completion_tokens;
  s.usd = run.usd;
  s.llm_transcript = run.transcript;
  return s;
}

}  // namespace appl::agent
