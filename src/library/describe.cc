// The embedded segmenter's texts: a skill's description and its handoff, written from the
// measured ranges, cues and events (no task is named here).
#include <algorithm>
#include <cmath>

#include "appl/core/strings.h"
#include "pieces.h"

namespace appl::library {
namespace {

int Median(std::vector<int> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double MedianD(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Fixed-point text that never shows "-0.000".
std::string Fixed(double x, int digits) {
  const double unit = std::pow(10.0, -digits);
  return FormatFixed(std::abs(x) < unit / 2 ? 0.0 : x, digits);
}

std::string RangeText(const std::vector<int>& v) {
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return *lo == *hi ? std::to_string(*lo) : std::to_string(*lo) + "–" + std::to_string(*hi);
}

std::string Quoted(const std::vector<std::string>& names) {
  std::vector<std::string> q;
  for (const auto& n : names) q.push_back("`" + n + "`");
  if (q.size() <= 1) return q.empty() ? "" : q[0];
  const std::string last = q.back();
  q.pop_back();
  return Join(q, ", ") + " and " + last;
}

// Fields with a motion (or articulation) onset inside the skill's core in at least half
// of the demos.
std::vector<std::string> MovedFields(const TaskSignals& sig, const std::vector<DemoEvents>& events,
                                     const Segmentation& seg, int k, bool articulations) {
  std::vector<std::string> out;
  const EventKind kind = articulations ? EventKind::kArticulationOnset : EventKind::kMotionOnset;
  for (const auto& m : sig.moving) {
    if ((m.kind == FieldKind::kScalar) != articulations || m.kind == FieldKind::kQuat) continue;
    size_t hits = 0;
    for (size_t d = 0; d < events.size(); ++d) {
      const SkillRange& r = seg.demos[d].ranges[k];
      for (const auto& e : events[d].events)
        if (e.kind == kind && e.subject == m.field && e.step >= r.core_start && e.step < r.core_stop) {
          ++hits;
          break;
        }
    }
    if (2 * hits >= events.size()) out.push_back(m.field);
  }
  return out;
}

std::string ListFields(const std::vector<std::string>& names) {
  constexpr size_t kMax = 4;
  std::vector<std::string> shown(names.begin(), names.begin() + std::min(names.size(), kMax));
  if (names.size() <= kMax) return Quoted(shown);
  for (auto& n : shown) n = "`" + n + "`";
  return Join(shown, ", ") + " and " + std::to_string(names.size() - kMax) + " more";
}

}  // namespace

void DescribeSkill(const TaskSignals& sig, const std::vector<data::DemoEpisode>& eps, const std::vector<DemoEvents>& events,
                   const std::vector<std::vector<Piece>>& pieces, Segmentation& seg, int k, const SegmenterOptions& opt) {
  SkillEntry& s = seg.skills[k];
  const Piece& p = pieces[0][k];
  const int n_skills = static_cast<int>(seg.skills.size());
  const std::string obj = s.grasped.empty() ? "" : "`" + s.grasped + "`";
  std::vector<int> core;
  for (const auto& d : seg.demos) core.push_back(d.ranges[k].core_stop - d.ranges[k].core_start);

  // What it does.
  std::string what;
  const bool holds_at_entry = !s.grasped.empty() &&
                              std::count(s.entry.holds.begin(), s.entry.holds.end(), s.grasped + "_grasped") > 0;
  if (p.object < 0) what = "Moves without grasping anything";
  else if (holds_at_entry) what = "Holding " + obj + ", ";
  else what = "Approaches and grasps " + obj + ", then ";
  if (p.object >= 0) {
    if (p.flags & kPieceReorient) {
      std::vector<double> turned;
      for (size_t d = 0; d < eps.size(); ++d) {
        double a = 0;
        const SkillRange& r = seg.demos[d].ranges[k];
        for (int t = r.core_start; t < r.core_stop; ++t) a += events[d].object_turn_rate[p.object][t] / sig.spec.control_hz;
        turned.push_back(a);
      }
      what += "turns it in the hand (" + Fixed(MedianD(turned) * 180 / M_PI, 0) + "° of turning, median)";
    } else {
      what += "moves it";
    }
    if (p.flags & kPieceRelease) what += " and releases it";
  }
  what += ".";
  const std::vector<std::string> moved = MovedFields(sig, events, seg, k, false);
  if (!moved.empty()) what += " Moves " + ListFields(moved) + ".";
  for (const auto& f : MovedFields(sig, events, seg, k, true)) {
    const int off = sig.spec.schema.OffsetOf(f);
    std::vector<double> a, b;
    for (size_t d = 0; d < eps.size(); ++d) {
      const SkillRange& r = seg.demos[d].ranges[k];
      a.push_back(eps[d].obs.Row(r.core_start)[off]);
      b.push_back(eps[d].obs.Row(r.core_stop - 1)[off]);
    }
    what += " `" + f + "` goes from " + Fixed(MedianD(a), 3) + " to " + Fixed(MedianD(b), 3) + " " +
            sig.spec.schema.Field(f).unit + " (median).";
  }
  if (s.criterion.empty()) what += " Achieves no predicate that is false at its entry in every demonstration.";
  else what += " Achieves " + Quoted(s.criterion) + " in every demonstration.";
  what += " Core " + std::to_string(Median(core)) + " steps (median, " + RangeText(core) + ").";
  s.description = what;

  // How it hands over.
  if (k + 1 == n_skills) {
    s.handoff_event = "end";
    s.handoff = "Last skill: the demonstrations end in it" +
                (s.exit.holds.empty() ? std::string(".") : ", with " + Quoted(s.exit.holds) + " holding.");
    return;
  }
  const std::string& next = seg.skills[k + 1].name;
  std::vector<int> at, before, after;
  for (const auto& d : seg.demos) {
    const SkillRange &x = d.ranges[k], &y = d.ranges[k + 1];
    at.push_back(y.core_start);
    before.push_back(y.core_start - y.start);
    after.push_back(x.stop - x.core_stop);
  }
  std::string h = "Hands over to `" + next + "` ";
  if (!p.end_in_grasp) {
    s.handoff_event = "release";
    h += "after releasing " + obj + ", at the first step from which " +
         (s.criterion.empty() ? std::string("the grasp predicate is off")
                              : Quoted(s.criterion) + (s.criterion.size() == 1 ? " holds" : " hold") +
                                    " until the next grasp");
  } else if (pieces[0][k + 1].flags & kPieceReorient) {
    s.handoff_event = "reorientation_onset";
    h += "while holding " + obj + ", when it starts turning (above " + FormatDouble(opt.events.rotation_speed) +
         " rad/s for " + std::to_string(opt.events.onset_steps) + " steps)";
  } else {
    s.handoff_event = "reorientation_offset";
    h += "while holding " + obj + ", when it has stopped turning (below " + FormatDouble(opt.events.rotation_speed) +
         " rad/s for " + std::to_string(opt.events.offset_steps) + " steps)";
  }
  h += " (step " + RangeText(at) + "). `" + next + "` is trained from " + RangeText(before) +
       " steps before the handoff, this skill until " + RangeText(after) + " steps after it.";
  s.handoff = h;
}

}  // namespace appl::library
