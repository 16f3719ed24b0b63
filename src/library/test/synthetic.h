// Hand-made demonstration episodes for the library tests: every row of observations,
// commands, metrics and predicates written by the test, so event times are known exactly.
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "appl/data/demos.h"
#include "appl/tasks/spec.h"

namespace appl::library::testing {

class SyntheticEpisode {
 public:
  SyntheticEpisode(const tasks::TaskSpec& spec, int steps, int index = 0) : spec_(spec) {
    ep_.index = index;
    ep_.layout_id = "demo/" + std::to_string(index);
    Init(ep_.obs, steps, spec.schema.dim());
    Init(ep_.actions, steps, spec.action_schema->dim());
    Init(ep_.commands, steps, spec.command_schema->dim());
    Init(ep_.metrics, steps, static_cast<int>(spec.metrics.size()));
    Init(ep_.predicates, steps, static_cast<int>(spec.predicates.size()));
    Gripper(0, steps, -1);
    for (const auto& f : spec.schema.fields())
      if (f.kind == FieldKind::kQuat)
        for (int t = 0; t < steps; ++t) ep_.obs.values[t * ep_.obs.cols + spec.schema.OffsetOf(f.name)] = 1;
  }

  /// The gripper command over [from, to).
  SyntheticEpisode& Gripper(int from, int to, double g) {
    const int col = spec_.command_schema->OffsetOf("gripper");
    for (int t = from; t < to; ++t) ep_.commands.values[t * ep_.commands.cols + col] = g;
    return *this;
  }
  /// A predicate true over [from, to).
  SyntheticEpisode& Predicate(const std::string& name, int from, int to) {
    const int p = spec_.PredicateIndex(name);
    for (int t = from; t < to; ++t) ep_.predicates.values[t * ep_.predicates.cols + p] = 1;
    return *this;
  }
  /// A point field moving linearly from `a` (row from) to `b` (row to), held at `a` before
  /// and at `b` after.
  SyntheticEpisode& Move(const std::string& field, int from, int to, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    const int off = spec_.schema.OffsetOf(field);
    for (int t = 0; t < steps(); ++t) {
      const double s = t >= to ? 1.0 : t <= from ? 0.0 : static_cast<double>(t - from) / (to - from);
      const Eigen::Vector3d p = a + s * (b - a);
      for (int i = 0; i < 3; ++i) ep_.obs.values[t * ep_.obs.cols + off + i] = p[i];
    }
    return *this;
  }
  /// A quaternion field turning by `angle` about x from row `from` to row `to`
  /// (unturned before, held after).
  SyntheticEpisode& Turn(const std::string& field, int from, int to, double angle) {
    const int off = spec_.schema.OffsetOf(field);
    for (int t = 0; t < steps(); ++t) {
      const double s = t >= to ? 1.0 : t <= from ? 0.0 : static_cast<double>(t - from) / (to - from);
      const Eigen::Quaterniond q(Eigen::AngleAxisd(s * angle, Eigen::Vector3d::UnitX()));
      const double v[4] = {q.w(), q.x(), q.y(), q.z()};
      for (int i = 0; i < 4; ++i) ep_.obs.values[t * ep_.obs.cols + off + i] = v[i];
    }
    return *this;
  }
  /// A one-dimensional field (and the metric of the same name, if any) ramping from `a`
  /// to `b` over [from, to) (held
  /// before and after).
  SyntheticEpisode& Ramp(const std::string& field, int from, int to, double a, double b) {
    const int off = spec_.schema.OffsetOf(field);
    int metric = -1;
    for (size_t m = 0; m < spec_.metrics.size(); ++m)
      if (spec_.metrics[m].name == field) metric = static_cast<int>(m);
    for (int t = 0; t < steps(); ++t) {
      const double s = t >= to ? 1.0 : t <= from ? 0.0 : static_cast<double>(t - from) / (to - from);
      ep_.obs.values[t * ep_.obs.cols + off] = a + s * (b - a);
      if (metric >= 0) ep_.metrics.values[t * ep_.metrics.cols + metric] = a + s * (b - a);
    }
    return *this;
  }

  int steps() const { return static_cast<int>(ep_.obs.rows); }
  const data::DemoEpisode& episode() const { return ep_; }
  data::DemoEpisode& episode() { return ep_; }

 private:
  static void Init(data::h5::Matrix& m, int rows, int cols) {
    m.rows = rows;
    m.cols = cols;
    m.values.assign(static_cast<size_t>(rows) * cols, 0.0);
  }

  const tasks::TaskSpec& spec_;
  data::DemoEpisode ep_;
};

}  // namespace appl::library::testing
