#include "appl/sim/state.h"

#include <cmath>
#include <cstring>

#include "appl/core/error.h"

namespace appl::sim {

std::vector<StateSegment> StateLayout(const mjModel* m) {
  std::vector<StateSegment> out;
  int off = 0;
  auto add = [&](const char* name, int size) {
    out.push_back({name, off, size});
    off += size;
  };
  add("time", 1);
  add("qpos", m->nq);
  add("qvel", m->nv);
  add("act", m->na);
  add("mocap_pos", 3 * m->nmocap);
  add("mocap_quat", 4 * m->nmocap);
  add("ctrl", m->nu);
  add("qacc_warmstart", m->nv);
  add("qfrc_applied", m->nv);
  add("xfrc_applied", 6 * m->nbody);
  return out;
}

int StateSize(const mjModel* m) {
  return 1 + 3 * m->nv + m->nq + m->na + 7 * m->nmocap + m->nu + 6 * m->nbody;
}

void GetState(const mjModel* m, const mjData* d, double* out) {
  double* p = out;
  auto put = [&](const double* src, int n) {
    if (n > 0) std::memcpy(p, src, sizeof(double) * n);
    p += n;
  };
  *p++ = d->time;
  put(d->qpos, m->nq);
  put(d->qvel, m->nv);
  put(d->act, m->na);
  put(d->mocap_pos, 3 * m->nmocap);
  put(d->mocap_quat, 4 * m->nmocap);
  put(d->ctrl, m->nu);
  put(d->qacc_warmstart, m->nv);
  put(d->qfrc_applied, m->nv);
  put(d->xfrc_applied, 6 * m->nbody);
}

std::vector<double> GetState(const mjModel* m, const mjData* d) {
  std::vector<double> s(StateSize(m));
  GetState(m, d, s.data());
  return s;
}

void SetState(const mjModel* m, mjData* d, const double* state) {
  const double* p = state;
  auto take = [&](double* dst, int n) {
    if (n > 0) std::memcpy(dst, p, sizeof(double) * n);
    p += n;
  };
  d->time = *p++;
  take(d->qpos, m->nq);
  take(d->qvel, m->nv);
  take(d->act, m->na);
  take(d->mocap_pos, 3 * m->nmocap);
  take(d->mocap_quat, 4 * m->nmocap);
  take(d->ctrl, m->nu);
  take(d->qacc_warmstart, m->nv);
  take(d->qfrc_applied, m->nv);
  take(d->xfrc_applied, 6 * m->nbody);
  mj_kinematics(m, d);
}

void SetState(const mjModel* m, mjData* d, const std::vector<double>& state) {
  APPL_CHECK(static_cast<int>(state.size()) == StateSize(m), "simulator state has ",
             state.size(), " values; this model needs ", StateSize(m));
  SetState(m, d, state.data());
}

double MaxAbsDiff(const std::vector<double>& a, const std::vector<double>& b) {
  APPL_DEMAND(a.size() == b.size(), "state sizes differ: ", a.size(), " vs ", b.size());
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double diff = std::fabs(a[i] - b[i]);
    if (std::isnan(diff)) return INFINITY;
    worst = std::max(worst, diff);
  }
  return worst;
}

}  // namespace appl::sim
