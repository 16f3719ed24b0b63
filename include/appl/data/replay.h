// Replaying stored demonstrations: re-simulate the stored actions from the stored initial
// state and measure how far the re-simulation departs from the stored states.
#pragma once

#include <memory>
#include <string>

#include "appl/data/demos.h"
#include "appl/tasks/panda/ik.h"

namespace appl::data {

struct ReplayResult {
  int episode = 0;
  int steps = 0;
  bool scene_matches = true;      ///< the rebuilt scene's SHA-256 equals the stored one
  double initial_state_dev = 0;   ///< |rebuilt initial state − stored states[0]|_inf
  double max_state_dev = 0;       ///< max over steps of |state − stored state|_inf
  double max_obs_dev = 0;         ///< max over steps of |observation − stored obs|_inf
  int first_deviating_step = -1;  ///< first step whose state differs, or -1
  int success_step = -1;          ///< first success in the re-simulation
  int stored_success_step = -1;
  /// Bit-exact: same scene, zero deviations, same success step.
  bool exact() const {
    return scene_matches && initial_state_dev == 0 && max_state_dev == 0 && max_obs_dev == 0 &&
           success_step == stored_success_step;
  }
};

/// Rebuilds the episode's scene from its layout (Task::MakeEnv), restores the stored
/// initial state and applies the stored native commands one by one (Env::StepCommand:
/// the single-skill actions, the long-horizon joint commands; no IK involved), so the
/// re-simulation must match bit for bit.
ReplayResult Replay(const tasks::Task& task, const DemoEpisode& episode);
/// The same with the file's task.
ReplayResult Replay(const DemoReader& reader, const DemoEpisode& episode);

/// The episode's env after its first `step` stored native commands (Env::StepCommand from
/// the layout's reset state), so its state, its counters and its observation memory are the
/// demonstrated ones at that step (a skill's entry state, library/verify.h).  Throws
/// appl::Error when `step` lies outside [0, steps].
std::unique_ptr<tasks::Env> ReplayToStep(const tasks::Task& task, const DemoEpisode& episode, int step);

/// A long-horizon episode replayed through the shared IK, as a policy acts: the TCP pose
/// each stored joint command reached (dataset `actions`) is the target of the step, and
/// the IK solves it from the measured joints, biased toward the nearest posture of
/// `postures`.  The joints differ slightly from the stored ones, so the episode is not
/// bit-exact; what must hold is success.  After the stored steps the last pose is held
/// for up to `extra_steps` more steps.
struct IkReplayResult {
  int episode = 0;
  int steps = 0;                 ///< stored steps
  int success_step = -1;         ///< first success in the IK replay, or -1
  int stored_success_step = -1;
  double max_joint_dev = 0;      ///< rad: max over stored steps of |IK command − stored command|_inf
  int ik_not_converged = 0;      ///< steps whose IK solve missed its tolerance
  int warnings = 0;              ///< simulator warnings during the replay
  bool success() const { return success_step >= 0; }
};
IkReplayResult ReplayThroughIk(const tasks::panda::LongHorizonTask& task, const DemoEpisode& episode,
                               const tasks::panda::PostureSet& postures, int extra_steps = 100);
/// The posture set built from the stored joint commands of `episodes` (every
/// `stride`-th step), as a policy trained on them would use.
tasks::panda::PostureSet DemoPostures(const std::vector<DemoEpisode>& episodes, int stride = 1);

}  // namespace appl::data
