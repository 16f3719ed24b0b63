// Helpers for tests that hand-make simulator states (not used by the product).
#pragma once

#include <string>
#include <vector>

#include "appl/sim/state.h"
#include "appl/tasks/single_skill.h"

namespace appl::tasks::testing {

/// Overwrites the qpos of joint `joint` (all its coordinates) and restores the state, so
/// observation and metrics reflect the new configuration.  Velocities are zeroed.
inline void SetJointQpos(Env& env, const std::string& joint, const std::vector<double>& values) {
  std::vector<double> s = env.GetState();
  const int adr = env.model().JointQposAdr(joint);
  for (size_t i = 0; i < values.size(); ++i) s[1 + adr + i] = values[i];
  const int nq = env.m()->nq;
  for (int i = 0; i < env.m()->nv; ++i) s[1 + nq + i] = 0.0;
  env.SetState(s);
}

/// Steps with a zero-motion action holding gripper command `g`.
inline void Hold(SingleSkillEnv& env, int steps, double g = -1.0) {
  for (int i = 0; i < steps; ++i) env.Step({0, 0, 0, g});
}

}  // namespace appl::tasks::testing
