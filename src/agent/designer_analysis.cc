// The embedded designer's analysis of D_N (docs/agent.md, "The embedded designer"): which
// object moves, which one the hand approaches, whether the approach is regular in the
// object's frame, couplings between objects, grasps, and how strongly each program family
// is supported.
#include <algorithm>
#include <cmath>
#include <set>

#include "appl/core/error.h"
#include "designer_memory.h"

namespace appl::agent {
using nlohmann::json;

namespace {
using Knowledge = DesignerMemory;

Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double Norm(const Vec3& a) { return std::sqrt(Dot(a, a)); }
// World vector v in the axes of a frame rotated by yaw (cos, sin) about z: R^T v.
Vec3 InYaw(const Vec3& v, double c, double s) {
  const double n = std::hypot(c, s);
  if (n > 0) c /= n, s /= n;
  return {c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]};
}

double Mean(const std::vector<double>& x) {
  double s = 0;
  for (double v : x) s += v;
  return x.empty() ? 0 : s / static_cast<double>(x.size());
}
double Std(const std::vector<double>& x) {
  const double m = Mean(x);
  double s = 0;
  for (double v : x) s += (v - m) * (v - m);
  return x.empty() ? 0 : std::sqrt(s / static_cast<double>(x.size()));
}
double Corr(const std::vector<double>& x, const std::vector<double>& y) {
  const double mx = Mean(x), my = Mean(y);
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0;
}

// ---- the analysis --------------------------------------------------------------------

// The condition the designer calls "engaged", evaluated on a row exactly as the program's
// let will be: the hand within r of the approached object, or the moved object displaced
// by more than 1 cm since the first row.
bool Engaged(const DemoRows& d, int t, const DemoAnalysis& a) {
  const Vec3 hand = d.P("hand_pos", t);
  if (Norm(Sub(hand, d.P(a.approached, t))) < a.contact_radius) return true;
  return Norm(Sub(d.P(a.moved, t), d.P(a.moved, 0))) > 0.01;
}

}  // namespace

void Analyse(Knowledge& k) {
  DemoAnalysis& a = k.a;
  a.task = k.bundle.at("task").at("name");
  const auto& demos = k.demos;
  const double n = static_cast<double>(demos.size());

  // Objects: world point fields other than the hand, the goal and the one-step-earlier
  // copies, that are not identically zero (the unused second-object slot).
  for (const auto& f : k.fields) {
    if (f.kind != "point" || f.frame != "world" || f.name == "hand_pos" || f.name == "goal_pos" ||
        f.name.rfind("prev_", 0) == 0)
      continue;
    bool nonzero = false;
    for (const auto& d : demos)
      for (const auto& r : d.obs.at(f.name))
        for (double v : r) nonzero = nonzero || v != 0;
    if (nonzero) a.objects.push_back(f.name);
  }
  for (const auto& f : k.fields)
    if (f.kind == "yaw" && a.yaw_field.empty()) a.yaw_field = f.name;
  APPL_CHECK(!a.objects.empty(), "embedded designer: the schema of ", a.task, " has no object point field");

  // Which object moves, how close the hand comes to each, and when it first gets there.
  for (const auto& o : a.objects) {
    double disp = 0, mind = 0, when = 0;
    for (const auto& d : demos) {
      disp += Norm(Sub(d.P(o, d.steps - 1), d.P(o, 0)));
      std::vector<double> dist(static_cast<size_t>(d.steps));
      for (int t = 0; t < d.steps; ++t) dist[t] = Norm(Sub(d.P("hand_pos", t), d.P(o, t)));
      const double m = *std::min_element(dist.begin(), dist.end());
      int first = 0;
      while (dist[first] > m + 0.01) ++first;
      mind += m;
      when += d.steps > 1 ? static_cast<double>(first) / (d.steps - 1) : 0;
    }
    a.displacement[o] = disp / n;
    a.min_hand_dist[o] = mind / n;
    a.approach_time[o] = when / n;
  }
  a.moved = a.objects.front();
  for (const auto& o : a.objects)
    if (a.displacement[o] > a.displacement[a.moved] + 1e-9) a.moved = o;
  // Approached: among the objects the hand comes within 5 cm of, the earliest; when it
  // reaches none that close, the closest.
  std::string closest = a.objects.front();
  for (const auto& o : a.objects)
    if (a.min_hand_dist[o] < a.min_hand_dist[closest] - 1e-9) closest = o;
  a.approached.clear();
  for (const auto& o : a.objects) {
    if (a.min_hand_dist[o] >= 0.05) continue;
    if (a.approached.empty() || a.approach_time[o] < a.approach_time[a.approached] - 1e-9) a.approached = o;
  }
  if (a.approached.empty()) a.approached = closest;

  // The yaw frame is anchored at the object that moves least (the mechanism's body).
  if (!a.yaw_field.empty()) {
    a.yaw_origin = a.objects.front();
    for (const auto& o : a.objects)
      if (a.displacement[o] < a.displacement[a.yaw_origin] - 1e-9) a.yaw_origin = o;
    // Task vectors: the moved object's displacement and the goal relative to the
    // approached object at the start.  Their spread across demonstrations in world axes
    // and in the yaw frame says which axes the motion is regular in.
    std::array<std::vector<double>, 6> world, frame;
    for (const auto& d : demos) {
      const auto& y = d.obs.at(a.yaw_field).front();
      const Vec3 v1 = Sub(d.P(a.moved, d.steps - 1), d.P(a.moved, 0));
      const Vec3 v2 = Sub(d.P("goal_pos", 0), d.P(a.approached, 0));
      const Vec3 f1 = InYaw(v1, y[0], y[1]), f2 = InYaw(v2, y[0], y[1]);
      for (int c = 0; c < 3; ++c) {
        world[c].push_back(v1[c]), world[3 + c].push_back(v2[c]);
        frame[c].push_back(f1[c]), frame[3 + c].push_back(f2[c]);
      }
    }
    for (int c = 0; c < 6; ++c) a.spread_world += Std(world[c]), a.spread_frame += Std(frame[c]);
    a.frame_regular = a.spread_world > 1e-3 && a.spread_frame < 0.67 * a.spread_world;
  }

  // Initial positions that co-vary across D_N, and whether their offset is constant (one
  // rigid body or one mechanism) or not (independent factors that happen to co-vary).
  std::vector<std::string> movable = a.objects;
  movable.push_back("goal_pos");
  for (size_t i = 0; i < movable.size(); ++i)
    for (size_t j = i + 1; j < movable.size(); ++j) {
      const std::string &p = movable[i], &q = movable[j];
      std::array<std::vector<double>, 3> xp, xq, off;
      for (const auto& d : demos) {
        const Vec3 vp = d.P(p, 0), vq = d.P(q, 0);
        Vec3 o = Sub(vq, vp);
        if (a.frame_regular) {
          const auto& y = d.obs.at(a.yaw_field).front();
          o = InYaw(o, y[0], y[1]);
        }
        for (int c = 0; c < 3; ++c) xp[c].push_back(vp[c]), xq[c].push_back(vq[c]), off[c].push_back(o[c]);
      }
      double best = 0, own = INFINITY;
      for (int c = 0; c < 3; ++c) {
        if (Std(xp[c]) > 1e-4) own = std::min(own, Std(xp[c]));
        if (Std(xq[c]) > 1e-4) own = std::min(own, Std(xq[c]));
      }
      for (int c1 = 0; c1 < 3; ++c1)
        for (int c2 = 0; c2 < 3; ++c2)
          if (Std(xp[c1]) > 1e-4 && Std(xq[c2]) > 1e-4) {
            const double r = Corr(xp[c1], xq[c2]);
            if (std::abs(r) > std::abs(best) + 1e-12) best = r;
          }
      if (std::abs(best) < 0.8) continue;
      DemoAnalysis::Pair pair;
      pair.a = p, pair.b = q, pair.corr = best;
      for (int c = 0; c < 3; ++c) pair.offset_spread += Std(off[c]);
      // Coupled: the offset varies far less than either position does.
      pair.coupled = pair.offset_spread < std::max(0.001, 0.1 * own);
      a.pairs.push_back(pair);
    }

  // Grasping, engagement and the proportional relation of the actions.
  for (const auto& d : demos) {
    int closing = 0;
    for (const auto& act : d.actions) closing += act[3] > 0;
    a.grasps = a.grasps || closing > d.steps / 20;
  }
  double reach = 0;
  for (const auto& d : demos) {
    double m = INFINITY;
    for (int t = 0; t < d.steps; ++t) m = std::min(m, Norm(Sub(d.P("hand_pos", t), d.P(a.approached, t))));
    reach = std::max(reach, m);
  }
  a.contact_radius = std::clamp(std::round((1.5 * reach + 0.005) * 1000) / 1000, 0.02, 0.08);
  a.engaged_fraction = 1;
  double sab = 0, sbb = 0, saa = 0, tab = 0, tbb = 0, taa = 0;
  std::vector<std::pair<Vec3, Vec3>> approach_rows, transport_rows;
  for (const auto& d : demos) {
    int engaged = 0;
    for (int t = 0; t < d.steps; ++t) {
      const Vec3 act = {d.actions[t][0], d.actions[t][1], d.actions[t][2]};
      if (Engaged(d, t, a)) {
        ++engaged;
        const Vec3 b = Sub(d.P("goal_pos", t), d.P(a.moved, t));
        tab += Dot(act, b), tbb += Dot(b, b), taa += Dot(act, act);
        transport_rows.push_back({act, b});
      } else {
        const Vec3 b = Sub(d.P(a.approached, t), d.P("hand_pos", t));
        sab += Dot(act, b), sbb += Dot(b, b), saa += Dot(act, act);
        approach_rows.push_back({act, b});
      }
    }
    a.engaged_fraction = std::min(a.engaged_fraction, static_cast<double>(engaged) / d.steps);
  }
  auto r2 = [](const std::vector<std::pair<Vec3, Vec3>>& rows, double g, double aa) {
    double sse = 0;
    for (const auto& [act, b] : rows) {
      const Vec3 e = {act[0] - g * b[0], act[1] - g * b[1], act[2] - g * b[2]};
      sse += Dot(e, e);
    }
    return aa > 0 ? 1 - sse / aa : 0;
  };
  a.gain_approach = sbb > 0 ? sab / sbb : 0;
  a.gain_transport = tbb > 0 ? tab / tbb : 0;
  a.r2_approach = r2(approach_rows, a.gain_approach, saa);
  a.r2_transport = r2(transport_rows, a.gain_transport, taa);

  // Support per family.
  bool goal_spurious = false, any_spurious = false;
  for (const auto& p : a.pairs)
    if (!p.coupled) {
      any_spurious = true;
      goal_spurious = goal_spurious || p.a == "goal_pos" || p.b == "goal_pos";
    }
  a.family_support["task-frame"] =
      a.frame_regular ? 1 + std::min(a.spread_world / std::max(a.spread_frame, 1e-6), 10.0) / 10 : 0.3;
  a.family_support["object-relative"] = 0.8 + (a.moved == a.approached ? 0.1 : 0);
  a.family_support["residual-codec"] = 1.2 * std::max(0.0, std::max(a.r2_approach, a.r2_transport));
  a.family_support["phase-gating"] = 0.4 + (goal_spurious ? 0.3 : any_spurious ? 0.1 : 0) + (a.grasps ? 0.2 : 0) -
                                     (a.engaged_fraction < 0.05 ? 0.3 : 0);
}

json DemoAnalysis::ToJson() const {
  json p = json::array();
  for (const auto& x : pairs)
    p.push_back({{"a", x.a}, {"b", x.b}, {"corr", x.corr}, {"offset_spread", x.offset_spread}, {"coupled", x.coupled}});
  return {{"task", task},
          {"objects", objects},
          {"moved", moved},
          {"approached", approached},
          {"displacement", displacement},
          {"min_hand_dist", min_hand_dist},
          {"approach_time", approach_time},
          {"yaw_field", yaw_field},
          {"yaw_origin", yaw_origin},
          {"spread_world", spread_world},
          {"spread_frame", spread_frame},
          {"frame_regular", frame_regular},
          {"pairs", p},
          {"grasps", grasps},
          {"contact_radius", contact_radius},
          {"engaged_fraction", engaged_fraction},
          {"gain_approach", gain_approach},
          {"r2_approach", r2_approach},
          {"gain_transport", gain_transport},
          {"r2_transport", r2_transport},
          {"family_support", family_support}};
}


}  // namespace appl::agent
