// Exact simulator state.  A state vector holds everything mj_step reads that is not part
// of the model, so restoring a saved state and stepping reproduces the original
// trajectory bit for bit.  Layout (all doubles, in this order):
//
//   time (1) | qpos (nq) | qvel (nv) | act (na) | mocap_pos (3·nmocap) |
//   mocap_quat (4·nmocap) | ctrl (nu) | qacc_warmstart (nv) | qfrc_applied (nv) |
//   xfrc_applied (6·nbody)
//
// qacc_warmstart is included because the constraint solver starts from it: without it a
// restored state steps to a slightly different (not bit-equal) next state.
#pragma once

#include <string>
#include <vector>

#include <mujoco/mujoco.h>

namespace appl::sim {

/// One contiguous piece of the state vector.
struct StateSegment {
  std::string name;  ///< "time", "qpos", ...
  int offset = 0;
  int size = 0;
};

/// The segments of the state vector for model `m`, in order.
std::vector<StateSegment> StateLayout(const mjModel* m);

/// Length of the state vector for model `m`.
int StateSize(const mjModel* m);

/// Copies the state of `d` into `out` (StateSize(m) doubles).
void GetState(const mjModel* m, const mjData* d, double* out);
std::vector<double> GetState(const mjModel* m, const mjData* d);

/// Restores a state written by GetState and recomputes positions (mj_kinematics), which
/// does not change any stepping input.  Throws appl::Error when the size is wrong.
void SetState(const mjModel* m, mjData* d, const std::vector<double>& state);
void SetState(const mjModel* m, mjData* d, const double* state);

/// Largest absolute element-wise difference between two states of equal length.
double MaxAbsDiff(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace appl::sim
