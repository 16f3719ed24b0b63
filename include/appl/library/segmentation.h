// The segmentation submission (segmentation.json, docs/formats.md): a task's skills with
// their cues and handoffs and, per demonstration, each skill's responsibility ("core") and
// action-supervised ("range") step intervals.  Every backend — the embedded segmenter
// today, a language model later — submits this document, and the same checker accepts or
// rejects it: every trajectory covered, ranges in bounds and ordered, names unique and
// lower_snake_case, overlap at every handoff without swallowing a neighbour, every demo
// holding every skill.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/tasks/spec.h"

namespace appl::library {

inline constexpr const char* kSegmentationFormat = "appl-segmentation";
inline constexpr int kSegmentationVersion = 1;

/// What the demonstrations show at a skill's entry or exit.
struct Cues {
  std::vector<std::string> holds;   ///< predicates true in every demo
  std::vector<std::string> varies;  ///< predicates true in some demos only
  /// Metric name -> [min, max] over the demos.
  std::map<std::string, std::pair<double, double>> metrics;
};

/// One skill of the library.
struct SkillEntry {
  std::string name;         ///< lower_snake_case, unique within the task
  std::string description;  ///< what the skill does, in words
  std::string grasped;      ///< the object held during the skill ("" if none)
  Cues entry;
  Cues exit;
  /// Exit criterion: the predicates false at entry and true at exit in every demo.
  std::vector<std::string> criterion;
  /// Steps from the skill's first step until the criterion first holds: [min, max].
  std::pair<int, int> criterion_steps{0, 0};
  std::string handoff;        ///< how control passes to the successor, in words
  std::string handoff_event;  ///< "release", "reorientation_onset", ... or "end" (the last skill)
};

/// A skill's steps in one demonstration, half-open [start, stop): `core` is the part it
/// is responsible for (the cores of a demo tile it), `range` the rows it is trained on
/// (the core plus the shared steps of its neighbours).
struct SkillRange {
  int core_start = 0, core_stop = 0;
  int start = 0, stop = 0;
};

struct DemoSegmentation {
  int index = 0;
  std::string layout_id;
  int steps = 0;
  std::vector<SkillRange> ranges;  ///< one per skill, in skill order
};

struct Segmentation {
  std::string task;
  std::string backend;           ///< "embedded", ...
  std::string demos_sha256;      ///< SHA-256 of the demonstration file's bytes
  std::string demos_created_by;  ///< the file's created_by attribute
  double control_hz = 0;
  nlohmann::json settings = nlohmann::json::object();  ///< the backend's thresholds
  std::vector<SkillEntry> skills;
  std::vector<DemoSegmentation> demos;

  /// The document (summary included, computed from the ranges).
  nlohmann::json ToJson() const;
};

/// What a submission is checked against: the task and the demonstration file.
struct SubmissionContext {
  const tasks::TaskSpec* spec = nullptr;
  std::string demos_sha256;
  std::vector<int> demo_steps;  ///< per demo, in file order
};

/// One failed rule: the JSON path of the field, its value (JSON text) and the rule.
struct Violation {
  std::string field;
  std::string value;
  std::string rule;
  /// "<field> = <value>: <rule>".
  std::string ToString() const;
};

/// Every rule the submission breaks (empty when it is valid).  The "summary" key is
/// derived data and not checked.
std::vector<Violation> CheckSegmentation(const nlohmann::json& submission, const SubmissionContext& context);
/// Throws appl::Error listing every violation (one per line, prefixed by `source`).
void RequireValidSegmentation(const nlohmann::json& submission, const SubmissionContext& context,
                              const std::string& source);

/// Per skill, over the demos: core durations, supervised rows (range lengths) and shared
/// rows (range rows that lie in a neighbour's core); per handoff the shared steps and,
/// per demo, the shared rows [successor's range start, predecessor's range stop).
/// Requires a valid submission.
nlohmann::json SummarizeSegmentation(const nlohmann::json& submission);
/// The summary as a fixed-width text table.
std::string SummaryTable(const nlohmann::json& submission);

/// Checks `submission` (appl::Error when invalid) and writes it, with its summary
/// recomputed, to `path` atomically.
void WriteSegmentation(const std::filesystem::path& path, nlohmann::json submission,
                       const SubmissionContext& context);

/// SHA-256 of a file's bytes (the demos file hash a submission names).
std::string FileSha256(const std::filesystem::path& path);

}  // namespace appl::library
