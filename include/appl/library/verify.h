// Verifying a skill policy from the demonstrated entry states (issue 14, item 5): for every
// demonstration of the segmentation, the episode is replayed with its stored native
// commands (Env::StepCommand, bit-exact, so the env's episode memory — its observation
// history and the task's counters — is the demonstrated one) up to the step where the
// skill's core starts; the policy then acts for ceil(duration_factor × core length) steps
// with the demonstration's arguments, and the skill's exit criterion is scored on the
// final state.  A criterion that held at some step but not at the end is a transient pass:
// recorded, never counted.  Every run records its end-state metrics and predicates.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/data/demos.h"
#include "appl/exec/policy.h"

namespace appl {
class ProgressBar;
}

namespace appl::library {

inline constexpr const char* kVerificationFormat = "appl-verification";
inline constexpr int kVerificationVersion = 1;

struct VerifyOptions {
  double duration_factor = 1.5;  ///< steps the policy gets, as a multiple of the core's length
  int n_demos = -1;              ///< the first n demonstrations of the segmentation; -1 = all
  ProgressBar* progress = nullptr;  ///< advanced once per run (optional)
  /// When set, every run writes `trace-demoNN.csv` there: per step the policy's action,
  /// the action the env realized, whether the IK realized it exactly, the demonstration's
  /// action at the same step after entry (empty past its end), the metrics and the
  /// predicates that hold (docs/formats.md, "Verification traces").
  std::filesystem::path trace_dir;
};

/// One verification episode.
struct VerificationRun {
  int demo = 0;
  std::string layout_id;
  int entry_step = 0;        ///< the core's first step: the policy acts from this state
  int core_steps = 0;        ///< the demonstrated core's length
  int budget = 0;            ///< steps the policy was given
  int steps = 0;             ///< steps it took (budget, unless it failed with an error)
  bool entry_exact = false;  ///< the replayed entry state equals the stored one bit for bit
  bool passed = false;       ///< the criterion holds at the final state (and no error)
  int first_hold = -1;       ///< steps after entry at which the criterion first held, or -1
  bool transient = false;    ///< held at some step, not at the end
  std::string error;         ///< why the policy stopped early ("" when it ran its budget)
  std::map<std::string, double> end_metrics;
  std::vector<std::string> end_predicates;  ///< the predicates true at the end
};

struct Verification {
  std::string task;
  std::string skill;
  std::string policy;
  /// The verified package's identity (PackageIdentity, library.h; "" when the policy is
  /// no package): a library reuses a verification only for the package it verified.
  std::string package_sha256;
  nlohmann::json args = nlohmann::json::object();
  std::vector<std::string> criterion;
  VerifyOptions options;
  std::vector<VerificationRun> runs;

  int passed() const;
  int transient() const;
  int inexact_entries() const;
  int errors() const;
  nlohmann::json ToJson() const;
  /// "5/12 passed (1 transient)" and one line per run.
  std::string Table() const;
};

/// Runs the verification of `policy` as skill `skill` of `segmentation` (a valid
/// submission for the reader's file) with `args` for every run.  Throws appl::Error for an
/// unknown skill, arguments the policy refuses, or a demonstration whose stored commands
/// cannot be replayed.
Verification VerifySkill(const data::DemoReader& reader, const nlohmann::json& segmentation,
                         const std::string& skill, const exec::CallablePolicy& policy, const nlohmann::json& args,
                         const VerifyOptions& options);

/// Reads a VERIFICATION.json document back (appl::Error naming the field when it is not
/// one this build writes).
Verification VerificationFromJson(const nlohmann::json& doc);

/// Writes the verification (VERIFICATION.json) atomically.
void WriteVerification(const std::filesystem::path& path, const Verification& v);

}  // namespace appl::library
