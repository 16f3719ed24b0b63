// The design session's phase machine (see session_phase.h).
#include "appl/agent/session_phase.h"

#include "appl/agent/session.h"
#include "appl/agent/tools.h"

namespace appl::agent {

const char* PhaseName(SessionPhase phase) {
  switch (phase) {
    case SessionPhase::kInitial: return "initial";
    case SessionPhase::kAwaitingFeedback: return "awaiting-feedback";
    case SessionPhase::kRevision: return "revision";
    case SessionPhase::kAwaitingA4Feedback: return "awaiting-a4-feedback";
    case SessionPhase::kFinal: return "final";
    case SessionPhase::kComplete: return "complete";
  }
  return "?";
}

SessionPhase ProtocolProgress::phase() const {
  if (q4) return SessionPhase::kComplete;
  if (frozen[3]) return a4_feedback ? SessionPhase::kFinal : SessionPhase::kAwaitingA4Feedback;
  if (feedback_read()) return SessionPhase::kRevision;
  if (initial_frozen()) return SessionPhase::kAwaitingFeedback;
  return SessionPhase::kInitial;
}

void ProtocolProgress::RequireOpen(const std::string& field, const std::string& value, const std::string& what) const {
  if (phase() == SessionPhase::kComplete) throw ToolRefusal(field, value, "session-complete", "q4 is recorded: " + what);
}

void ProtocolProgress::RequireFourthCandidateAllowed(const std::string& field, const std::string& id) const {
  if (!initial_frozen())
    throw ToolRefusal(field, id, "fourth-candidate-before-feedback",
                      "A1, A2 and A3 must all be submitted, and their development feedback read, before a fourth "
                      "candidate");
  if (!feedback_read())
    throw ToolRefusal(field, id, "feedback-not-read",
                      "A4 is designed from the development feedback: call get_dev_feedback first");
  if (!q3) throw ToolRefusal(field, id, "q3-not-recorded", "record_selection for q3 comes before A4");
}

void ProtocolProgress::RequireSubmissionOrder(int k) const {
  for (int j = 0; j < k; ++j)
    if (!frozen[j])
      throw ToolRefusal("/candidate", kCandidateIds[k], "submission-order",
                        std::string(kCandidateIds[j]) +
                            " must be submitted first: the ids fix the order of the initial proposals");
}

void ProtocolProgress::RequireFeedbackAllowed() const {
  if (phase() == SessionPhase::kInitial)
    throw ToolRefusal("phase", PhaseName(phase()), "feedback-before-initial-submissions",
                      "development feedback exists only after A1, A2 and A3 are all submitted (valid or invalid)");
}

void ProtocolProgress::RequireSelectionAllowed(const std::string& slot) const {
  if (slot == "q3" ? q3 : q4)
    throw ToolRefusal("/slot", slot, "selection-recorded", slot + " is already recorded; selections are final");
  if (slot == "q3") {
    if (!feedback_read())
      throw ToolRefusal("/slot", slot, "feedback-not-read",
                        "q3 is selected from the development feedback of A1-A3: get_dev_feedback first");
    return;
  }
  if (!q3) throw ToolRefusal("/slot", slot, "q3-not-recorded", "q3 is recorded before q4");
  if (!frozen[3])
    throw ToolRefusal("/slot", slot, "a4-not-submitted", "q4 selects among A1-A4: submit (or submit_invalid) A4 first");
  if (!a4_feedback)
    throw ToolRefusal("/slot", slot, "feedback-not-read", "q4 needs A4's development feedback: get_dev_feedback first");
}

}  // namespace appl::agent
