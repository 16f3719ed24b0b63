// The embedded prior designer for skill policies (issue 14, item 3): from a skill's
// segmentation entry and its training segments it writes about three prior programs from
// different families, each compiled against the task's schemas and passed through the
// interface check before it is trained.  It reads field kinds, frames and the data, never
// task names:
//
//   A1 tcp-relative       the state history plus the TCP–object relation; the TCP target
//                         predicted relative to the TCP at the chunk's row (a correction
//                         of where the arm is, not a place in the world)
//   A2 object-frame       only relations to the skill's object (TCP, destination, how far
//                         the object has moved since the call); the TCP target in the
//                         object's frame; translation augmentation of every world point,
//                         aimed at a displaced object
//   A3 destination-frame  the object's frame until the object is engaged, the
//                         destination's after; with no destination, the object frame with
//                         an engagement (phase) input instead
//
// The skill's object is the grasped object's point field (`<grasped>_pos`) or else the
// world point that moves most over the segments; its destination the world point where
// the object comes to rest at the segments' ends (median distance under 3 cm), if any.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/library/segmentation.h"
#include "appl/policy/dataset.h"
#include "appl/policy/recipe.h"

namespace appl::library {

/// Bumped whenever the designer writes different programs for the same inputs (the
/// library build keys its cache on it).
inline constexpr int kPriorDesignerVersion = 1;

/// What the designer read from a skill's segments.
struct SkillAnatomy {
  std::string tcp;          ///< the TCP's observation field (the action's point field)
  std::string object;       ///< the skill's object's world point field
  std::string destination;  ///< where the object comes to rest, or "" if nowhere
  double destination_distance = 0;  ///< median over segments, metres
};

struct DesignedPrior {
  std::string id;      ///< "A1", "A2", "A3": the policy is named <skill>.<id>
  std::string family;  ///< "tcp-relative", "object-frame", "destination-frame"
  nlohmann::json program;
  std::string rationale;  ///< one paragraph: what the prior assumes and why
};

/// Reads the skill's anatomy from its segments.  Throws appl::Error when the action has no
/// world point field or no world point moves.
/// `skill` is the skill's entry of segmentation.json (its "name" and "grasped" are read).
SkillAnatomy ReadAnatomy(const nlohmann::json& skill, const policy::TrainingSet& segments);

/// The designer's priors for `skill`, in order A1, A2, A3, each compiled against the
/// segments' schemas and passing policy::CheckInterface with `recipe`.  Throws appl::Error
/// naming the prior and the failed check when one does not pass (a designer bug).
std::vector<DesignedPrior> DesignSkillPriors(const std::string& task, const nlohmann::json& skill,
                                             const policy::TrainingSet& segments, const policy::Recipe& recipe);

}  // namespace appl::library
