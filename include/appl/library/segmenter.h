// The embedded (deterministic, offline) segmentation backend: from a task's
// demonstrations to a Segmentation (segmentation.h) by grouping events (events.h) into
// skills by responsibility.  The rules, in docs/library.md:
//   * one skill per grasp-manipulate-release cycle (a closing interval of the gripper
//     command in which an object's grasp predicate holds), split where the held object is
//     turned (a reorientation phase: turning above the rotation threshold, runs closer
//     than `reorientation_merge_steps` joined, at least `reorientation_angle` in all);
//   * the demos' sequences of (object, piece kind) must agree; the most common sequence
//     is the template (a demo with an extra regrasp of the same object is merged to it);
//   * a handoff after a release is the first step from which the predicates the skill
//     achieved in every demo (false at its entry, true before the next grasp) hold, not
//     before the grasp predicate turned off; inside a grasp it is the reorientation's
//     onset or offset;
//   * each range adds `overlap_fraction` of each neighbour's core (at least
//     `min_overlap_steps`, always less than the whole neighbour);
//   * names come from the held object and the predicate it achieves.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/data/demos.h"
#include "appl/library/events.h"
#include "appl/library/segmentation.h"
#include "appl/tasks/spec.h"

namespace appl::library {

struct SegmenterOptions {
  EventOptions events;
  double overlap_fraction = 0.25;
  int min_overlap_steps = 5;
  double reorientation_angle = 0.5;    ///< rad of accumulated turning of the held object
  int reorientation_merge_steps = 80;  ///< turning runs at most this many steps apart are one phase
  int min_skill_steps = 10;            ///< a split closer than this to a grasp or release is dropped
  /// Validates (appl::Error naming the option, its value and the range).
  void Validate() const;
  nlohmann::json ToJson() const;
};

/// The embedded segmentation of `episodes` (all demonstrations of one file, in order).
/// Fills everything but demos_sha256 and demos_created_by.  Throws appl::Error naming the
/// demo when the demonstrations do not agree on a skill sequence, or when an episode
/// lacks per-step predicates.  When `events` is given it receives every demo's events.
Segmentation SegmentEpisodes(const tasks::TaskSpec& spec, const std::vector<data::DemoEpisode>& episodes,
                             const SegmenterOptions& options = {}, std::vector<DemoEvents>* events = nullptr);

/// Reads every demonstration of `demos_path` and segments them; fills the file's hash and
/// created_by.  Throws appl::Error when the file's task is not `task` (if not empty).
Segmentation SegmentDemoFile(const std::string& demos_path, const std::string& task,
                             const SegmenterOptions& options = {}, std::vector<DemoEvents>* events = nullptr);

/// The context a segmentation of `demos_path` is checked against.
SubmissionContext ContextOfDemoFile(const std::string& demos_path);

/// The segmentation session into a directory: segments `demos_path`, writes
/// DIR/segmentation.json (checked, atomic) and DIR/events.json, and returns the
/// submission (appl library segment, appl library build).
nlohmann::json SegmentToDirectory(const std::string& demos_path, const std::string& task,
                                  const SegmenterOptions& options, const std::filesystem::path& dir);

}  // namespace appl::library
