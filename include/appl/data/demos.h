// Demonstration datasets: HDF5 files in the robomimic layout (readable by robomimic and
// diffusion_policy as they are) with APPL's own attributes for exact replay, for both
// suites.  The layout is documented in docs/formats.md; in short:
//
//   /data                      attrs: total, env_args (JSON), appl_format, appl_version,
//                                     suite, task, schema (JSON), state_layout (JSON),
//                                     metric_names (JSON), predicate_names (JSON),
//                                     action_names (JSON), created_by
//   /data/demo_<k>             attrs: num_samples, layout (JSON), layout_id, seed,
//                                     success_step, scene_sha256 (single-skill also: split,
//                                     cell, index, factors)
//     obs/<field>              (N, dim)  one dataset per schema field
//     actions                  (N, A)    the policy's action space, as realized
//                                        (Env::last_realized): the native 4-D command
//                                        (single-skill), the reached TCP pose and gripper,
//                                        10-D (long-horizon)
//     joint_commands           (N, 8)    where actions are not the native commands
//                                        (long-horizon): the native joint targets and
//                                        gripper command the simulator received
//     tcp_targets              (N, 10)   with joint_commands: the controller's own
//                                        actions (the planner's TCP targets)
//     states                   (N, S)    simulator state before each action
//     final_state              (S,)      state after the last action
//     metrics                  (N, M)    task metrics after each action
//     predicates               (N, P)    task predicates after each action (1/0; files
//                                        written before predicates were stored lack it
//                                        and /data.predicate_names)
//     rewards                  (N,)      1 at the success step, else 0
//     dones                    (N,)      1 at the last step, else 0
//   /mask/D2, D5, D10, D20     robomimic filter keys naming the nested demo sets
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "appl/core/schema.h"
#include "appl/data/hdf5.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/panda/task.h"
#include "appl/tasks/single_skill.h"
#include "appl/tasks/task.h"

namespace appl::data {

/// Format identifier and version written to /data attrs.
inline constexpr const char* kDemoFormat = "appl-demos";
inline constexpr int kDemoFormatVersion = 2;
inline constexpr const char* kSingleSkillSuite = "single-skill";
inline constexpr const char* kLongHorizonSuite = "long-horizon";

/// File-level description of a demonstration file.
struct DemoFileInfo {
  std::string path;
  std::string suite;  ///< kSingleSkillSuite or kLongHorizonSuite
  std::string task;
  int version = 0;
  ObservationSchema schema;
  std::vector<std::string> metric_names;
  std::vector<std::string> predicate_names;  ///< empty for files without /predicates
  std::vector<std::string> action_names;
  int num_demos = 0;
  int64_t total_samples = 0;
  std::string created_by;
  std::vector<std::string> masks;  ///< filter keys present under /mask
};

/// Datasets of an episode beside `actions` where the suite's actions are not its native
/// commands (see the file layout above).
inline constexpr const char* kCommandsDataset = "joint_commands";
inline constexpr const char* kTargetsDataset = "tcp_targets";

/// One stored episode, read back.
struct DemoEpisode {
  int index = 0;
  std::string layout_id;   ///< "demo/LL/00" or "demo/03"
  nlohmann::json layout;   ///< the layout as stored (Env::layout_json; Task::MakeEnv reads it)
  std::string scene_sha256;
  int success_step = -1;
  h5::Matrix obs;      ///< (N, D), assembled from obs/<field> in schema order
  h5::Matrix actions;  ///< (N, A)
  /// (N, C): the native commands the simulator received, in command-schema order
  /// (joint_commands where stored, else the actions themselves).
  h5::Matrix commands;
  h5::Matrix states;   ///< (N, S)
  std::vector<double> final_state;
  h5::Matrix metrics;  ///< (N, M)
  h5::Matrix predicates;  ///< (N, P), 1/0 (0 × 0 for files without predicates)
  std::map<std::string, h5::Matrix> extra;  ///< joint_commands, tcp_targets (long-horizon)
  int steps() const { return static_cast<int>(actions.rows); }
};

/// Writes successful episodes of one task atomically (temp file + rename); they must be
/// recorded with states (RunOptions::record_states).  Throws appl::Error — and leaves no
/// file — when an episode is unsuccessful, lacks per-step rows, or does not belong to the
/// task.
void WriteDemos(const std::filesystem::path& path, const tasks::Task& task,
                const std::vector<tasks::EpisodeRecord>& episodes, const std::string& created_by);

/// A demonstration file opened for reading; validates the format on open.
class DemoReader {
 public:
  /// Throws appl::Error naming the file and the problem: missing, not HDF5/truncated,
  /// not an APPL demonstration file, unsupported version, unknown task, or a schema that
  /// differs from this build's schema of the task.
  explicit DemoReader(const std::filesystem::path& path);

  const DemoFileInfo& info() const { return info_; }
  bool long_horizon() const { return task_->suite() == tasks::Suite::kLongHorizon; }
  /// The file's task.
  const tasks::Task& task() const { return *task_; }
  /// The task of a single-skill / long-horizon file (appl::Error for the other suite).
  const tasks::SingleSkillTask& single_skill_task() const;
  const tasks::panda::LongHorizonTask& long_horizon_task() const;
  /// Reads episode `k` (0-based); throws appl::Error when out of range or unreadable.
  DemoEpisode Read(int k) const;

 private:
  h5::File file_;
  DemoFileInfo info_;
  const tasks::Task* task_ = nullptr;
};

}  // namespace appl::data
