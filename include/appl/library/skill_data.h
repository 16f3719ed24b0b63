// A skill's training data: from a segmentation (checked against the demonstration file it
// segments), per demonstration the rows of the skill's supervised range [start, stop),
// each led by up to `context_rows` rows from before the range — the observations a policy
// called at the range's first step holds as its history (Env::RecentObservations,
// PolicyController::Reset).  Rows keep their demonstrated actions; no window of the
// sampler executes one of a context row (policy::Episode::context).
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "appl/data/demos.h"
#include "appl/policy/dataset.h"

namespace appl::library {

struct SkillDataOptions {
  /// Rows before each range's start that lead its episode (fewer where the range starts
  /// closer to the demonstration's start).  n_obs_steps − 1 gives the policy's history.
  int context_rows = 1;
  /// Use the first `n_demos` demonstrations of the segmentation; -1 = all of them.
  int n_demos = -1;
};

/// The skill's segment training set.  `segmentation` must be a valid submission for the
/// reader's file (the caller checks it; see LoadSkillTrainingSet).  Throws appl::Error
/// naming the skill and the known ones when the segmentation has no such skill, and for
/// options out of range.  The set's source names the file and the skill; demo_indices are
/// the demonstrations used.
policy::TrainingSet SkillTrainingSet(const data::DemoReader& reader, const nlohmann::json& segmentation,
                                     const std::string& skill, const SkillDataOptions& options);

/// Reads `segmentation_path` (a segmentation.json), checks it against `demos`
/// (RequireValidSegmentation) and builds the skill's training set.
policy::TrainingSet LoadSkillTrainingSet(const std::filesystem::path& demos,
                                         const std::filesystem::path& segmentation_path, const std::string& skill,
                                         const SkillDataOptions& options);

/// The roles skill `k` of a segmentation binds in every one of its segments: {"grasped":
/// object} when the skill grasps one (policy::Episode::roles; a program's object arguments
/// with train_from bind from them in training and in verification).
nlohmann::json SkillRoles(const nlohmann::json& segmentation, int k);

/// The words a caller says to ask for a skill: its name with '_' as spaces
/// ("red_to_pad" → "red to pad").
std::string InstructionOfSkill(const std::string& skill_name);
/// InstructionOfSkill of the segmentation's skill `k`.
std::string SkillInstruction(const nlohmann::json& segmentation, int k);

/// Every skill's segments in one set (skill by skill, in demonstrated order), each episode's
/// roles holding its skill's instruction beside the grasped object: the training data of
/// the language-conditioned multi-task stand-in.
policy::TrainingSet AllSkillsTrainingSet(const data::DemoReader& reader, const nlohmann::json& segmentation,
                                         const SkillDataOptions& options);

/// The stand-in's prior program: the plain state history (B0) of `n_obs_steps` rows and
/// the argument `instruction` (an instruction argument over every skill's instruction,
/// bound in training to each segment's skill), native actions.
nlohmann::json StandInProgram(const std::string& task, const nlohmann::json& segmentation, int n_obs_steps);

/// Reads `segmentation_path` and checks it against the demonstration file `demos`
/// (RequireValidSegmentation): what LoadSkillTrainingSet trains from.
nlohmann::json ReadCheckedSegmentation(const std::filesystem::path& demos,
                                       const std::filesystem::path& segmentation_path);

/// Reads a segmentation.json (appl::Error naming the file for unreadable or invalid JSON;
/// the rules are checked separately).
nlohmann::json ReadSegmentationFile(const std::filesystem::path& path);

/// The index of `skill` in the segmentation's skills; appl::Error listing the names when
/// there is none.
int SkillIndex(const nlohmann::json& segmentation, const std::string& skill);

}  // namespace appl::library
