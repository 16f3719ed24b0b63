// The design session's tool handlers and the protocol state they keep (private to the
// agent module; the public face is DesignSession in session.h).
#pragma once

#include <array>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/session.h"
#include "appl/data/demos.h"
#include "appl/policy/dataset.h"
#include "appl/prior/program.h"
#include "appl/tasks/single_skill.h"

namespace appl::agent {

/// What a session is about, loaded once and never changed: the task, D_N and the baselines.
struct SessionData {
  const tasks::SingleSkillTask* task = nullptr;
  policy::TrainingSet data;
  std::vector<data::DemoEpisode> demos;             ///< the first n episodes only
  nlohmann::json baselines = nlohmann::json::object();  ///< B0, B1 programs
  std::map<std::string, std::string> baseline_sha;  ///< SHA-256 of their files' bytes

  /// Loads what `o` names (o.Validate() first).
  static SessionData Load(const SessionOptions& o);
};

/// One candidate slot.
struct CandidateState {
  std::string id;
  std::string status = "empty";  // empty | draft | submitted | invalid
  int version = 0;
  nlohmann::json prior, design;
  std::string prior_text, design_text, prior_sha, design_sha;
  bool compiled = false;
  std::optional<prior::Program> program;
  nlohmann::json diagnostics = nlohmann::json::array();
  std::vector<std::string> undeclared;  // fields the program reads that the design omits
  nlohmann::json checks = nlohmann::json::array();  // every check of this slot
  std::string invalid_reason;

  bool frozen() const { return status == "submitted" || status == "invalid"; }
  int checks_used() const { return static_cast<int>(checks.size()); }
  bool current_check_ok() const;  ///< the newest check passed on the current version
};

/// The handlers of every tool, over the state they read and change.  A handler either
/// returns its result or throws ToolRefusal before changing anything.
class SessionTools {
 public:
  SessionTools(const SessionOptions& options, const SessionData& data);
  SessionTools(const SessionTools&) = delete;
  SessionTools& operator=(const SessionTools&) = delete;

  /// Adds every tool to `toolbox`, bound to this object.
  void Register(Toolbox& toolbox);

  ProtocolProgress Progress() const;
  SessionSummary Summary() const;
  /// One more call went to the transcript (session_status reports the count).
  void CountCall() { ++calls_; }
  int calls() const { return calls_; }

 private:
  // Reading (session_tools.cc).
  nlohmann::json ReadBundle(const nlohmann::json& args);
  nlohmann::json ReadDemoSteps(const nlohmann::json& args);
  const data::DemoEpisode& RequireDemo(const std::string& field, const std::string& id) const;
  void CheckEvidence(const nlohmann::json& refs) const;
  // Candidates (session_tools.cc).
  void CheckWritable(const std::string& id, const std::string& field) const;
  nlohmann::json WriteCandidate(const nlohmann::json& args);
  CandidateState& RequireDraft(const std::string& id, const std::string& what);
  nlohmann::json CheckCandidate(const nlohmann::json& args);
  void CheckOrder(const std::string& id) const;
  nlohmann::json Freeze(CandidateState& c, const std::string& status, const std::string& reason);
  nlohmann::json Submit(const nlohmann::json& args);
  nlohmann::json SubmitInvalid(const nlohmann::json& args);
  // Feedback and selection (session_feedback.cc).
  ModelFeedback Evaluate(const std::string& id, const nlohmann::json& program, const std::string& sha) const;
  std::vector<SelectionEntry> Entries(const std::map<std::string, ModelFeedback>& fb, int count) const;
  nlohmann::json GetDevFeedback(const nlohmann::json& args);
  nlohmann::json RecordSelection(const nlohmann::json& args);

  const SessionOptions& opt_;
  const SessionData& data_;
  std::array<CandidateState, 4> cand_;
  bool bundle_read_ = false;
  std::set<std::string> demos_read_;
  std::map<std::string, ModelFeedback> feedback_;  // id -> development result, as delivered
  int feedback_calls_ = 0;
  bool a4_feedback_ = false;  // feedback delivered after A4 was frozen
  std::map<std::string, SelectionRecord> selections_;  // q3, q4
  int calls_ = 0;
};

}  // namespace appl::agent
