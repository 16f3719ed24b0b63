// The design session's protocol as a phase machine (docs/agent.md, "Phases").  The phase
// is never stored: it follows from what the session has recorded so far (which slots are
// frozen, whether feedback was delivered, which selections are recorded), so it cannot
// disagree with the session's state.  The guards here are the protocol's ordering rules;
// each refuses a call by throwing ToolRefusal with the rule id the session documents.
#pragma once

#include <array>
#include <string>

namespace appl::agent {

enum class SessionPhase {
  kInitial,             ///< A1-A3 are written, checked and frozen in order
  kAwaitingFeedback,    ///< A1-A3 frozen; get_dev_feedback next
  kRevision,            ///< feedback read: record q3, then write A4
  kAwaitingA4Feedback,  ///< A4 frozen; get_dev_feedback again
  kFinal,               ///< A4's feedback read: record q4
  kComplete,            ///< q4 recorded; nothing more can be written
};

/// "initial", "awaiting-feedback", "revision", "awaiting-a4-feedback", "final", "complete".
const char* PhaseName(SessionPhase phase);

/// What the phase follows from.
struct ProtocolProgress {
  std::array<bool, 4> frozen{};  ///< A1..A4 submitted or submitted invalid
  int feedback_calls = 0;        ///< get_dev_feedback deliveries
  bool a4_feedback = false;      ///< a delivery made after A4 was frozen
  bool q3 = false, q4 = false;   ///< selections recorded

  bool initial_frozen() const { return frozen[0] && frozen[1] && frozen[2]; }
  bool feedback_read() const { return feedback_calls > 0; }
  SessionPhase phase() const;

  // Guards: each throws ToolRefusal naming `field` and the rule when the call is out of order.
  /// Writes and checks: nothing after q4 (rule session-complete; `what` ends the message).
  void RequireOpen(const std::string& field, const std::string& value, const std::string& what) const;
  /// A4 only after A1-A3 are frozen, their feedback read and q3 recorded.
  void RequireFourthCandidateAllowed(const std::string& field, const std::string& id) const;
  /// Submission order of A1-A3: every earlier slot frozen first (k = 0..2).
  void RequireSubmissionOrder(int k) const;
  /// get_dev_feedback: only once A1-A3 are frozen.
  void RequireFeedbackAllowed() const;
  /// record_selection of `slot` ("q3" or "q4"): not twice, and in protocol order.
  void RequireSelectionAllowed(const std::string& slot) const;
};

}  // namespace appl::agent
