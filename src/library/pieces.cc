#include "pieces.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::library {
namespace {

std::string Signature(const TaskSignals& sig, const Piece& p) {
  return (p.object >= 0 ? sig.objects[p.object].name : std::string("-")) + ":" + PieceKindWord(p.flags);
}

std::vector<std::string> Signatures(const TaskSignals& sig, const std::vector<Piece>& ps) {
  std::vector<std::string> out;
  for (const auto& p : ps) out.push_back(Signature(sig, p));
  return out;
}

// Pieces j and j + 1 as one (the boundary between them dropped).
void MergeWithNext(std::vector<Piece>& ps, size_t j) {
  Piece m = ps[j + 1];
  m.flags |= ps[j].flags;
  ps[j] = m;
  ps.erase(ps.begin() + static_cast<std::ptrdiff_t>(j) + 1);
}

}  // namespace

std::string PieceKindWord(int flags) {
  if (flags & kPieceReorient) return "reorient";
  const bool grasp = flags & kPieceGrasp, release = flags & kPieceRelease;
  if (grasp && release) return "transfer";
  if (grasp) return "pick";
  if (release) return "place";
  return "carry";
}

std::vector<Cycle> FindCycles(const TaskSignals& sig, const DemoEvents& ev) {
  std::vector<Cycle> out;
  const int n = ev.steps;
  for (int c = 0; c < n;) {
    if (!ev.closing[c]) {
      ++c;
      continue;
    }
    int o = c;
    while (o < n && ev.closing[o]) ++o;
    // The object held for most of the closing interval (the first on a tie); none: the
    // gripper closed on nothing.
    int best = -1, best_count = 0;
    for (size_t i = 0; i < sig.objects.size(); ++i) {
      int count = 0;
      for (int t = c; t < o; ++t) count += ev.grasped[i][t];
      if (count > best_count) {
        best = static_cast<int>(i);
        best_count = count;
      }
    }
    if (best >= 0) {
      Cycle cy;
      cy.object = best;
      cy.close = c;
      cy.open = o;
      cy.grasp_on = c;
      while (!ev.grasped[best][cy.grasp_on]) ++cy.grasp_on;
      cy.grasp_off = cy.grasp_on;
      while (cy.grasp_off < n && ev.grasped[best][cy.grasp_off]) ++cy.grasp_off;
      out.push_back(cy);
    }
    c = o;
  }
  return out;
}

std::vector<std::pair<int, int>> ReorientationPhases(const TaskSignals& sig, const DemoEvents& ev, int object, int from,
                                                     int to, const SegmenterOptions& opt) {
  std::vector<std::pair<int, int>> out;
  if (sig.objects[object].quat_offset < 0 || to - from < 2) return out;
  const std::vector<double>& rate = ev.object_turn_rate[object];
  std::vector<uint8_t> raw(to - from);
  for (int t = from; t < to; ++t) raw[t - from] = rate[t] > opt.events.rotation_speed ? 1 : 0;
  const std::vector<uint8_t> on = Debounce(raw, opt.events.onset_steps, opt.events.offset_steps);
  std::vector<std::pair<int, int>> runs;
  for (int t = 0; t < static_cast<int>(on.size());) {
    if (!on[t]) {
      ++t;
      continue;
    }
    int e = t;
    while (e < static_cast<int>(on.size()) && on[e]) ++e;
    if (!runs.empty() && from + t - runs.back().second <= opt.reorientation_merge_steps) runs.back().second = from + e;
    else runs.push_back({from + t, from + e});
    t = e;
  }
  for (const auto& [s, e] : runs) {
    double angle = 0;
    for (int t = s; t < e; ++t) angle += rate[t] / sig.spec.control_hz;
    if (angle >= opt.reorientation_angle) out.push_back({s, e});
  }
  return out;
}

std::vector<Piece> PiecesOf(const TaskSignals& sig, const DemoEvents& ev, const SegmenterOptions& opt) {
  const std::vector<Cycle> cycles = FindCycles(sig, ev);
  std::vector<Piece> out;
  Piece cur;  // the first piece starts at step 0, with the approach to the first grasp
  for (size_t i = 0; i < cycles.size(); ++i) {
    const Cycle& cy = cycles[i];
    cur.object = cy.object;
    cur.flags |= kPieceGrasp;
    int last = cy.grasp_on;  // the latest boundary inside this cycle (or its grasp)
    // Ends the current piece at `step` inside the grasp and starts the next one there.
    const auto split = [&](int step) {
      cur.end_in_grasp = true;
      cur.fixed_end = step;
      out.push_back(cur);
      cur = Piece();
      cur.object = cy.object;
      last = step;
    };
    for (const auto& [r0, r1] : ReorientationPhases(sig, ev, cy.object, cy.grasp_on, cy.grasp_off, opt)) {
      if (r0 - last >= opt.min_skill_steps) split(r0);
      cur.flags |= kPieceReorient;
      if (cy.grasp_off - r1 >= opt.min_skill_steps && r1 - last >= opt.min_skill_steps) split(r1);
    }
    if (cy.grasp_off >= ev.steps) break;  // held to the end: later cycles cannot exist
    cur.flags |= kPieceRelease;
    if (i + 1 == cycles.size()) break;
    cur.end_in_grasp = false;
    cur.hi = cycles[i + 1].close;
    cur.lo = std::min(cy.grasp_off, cur.hi - 1);
    out.push_back(cur);
    cur = Piece();
  }
  cur.end_in_grasp = false;
  out.push_back(cur);
  return out;
}

std::vector<std::string> AlignToTemplate(const TaskSignals& sig, std::vector<std::vector<Piece>>& pieces,
                                         const std::vector<data::DemoEpisode>& eps) {
  // The most common sequence; a tie goes to the sequence of the lowest demo index.
  std::map<std::vector<std::string>, std::pair<int, int>> counts;  // -> (count, -first demo)
  for (size_t d = 0; d < pieces.size(); ++d) {
    auto& c = counts.try_emplace(Signatures(sig, pieces[d]), 0, -static_cast<int>(d)).first->second;
    ++c.first;
  }
  std::vector<std::string> tmpl;
  std::pair<int, int> best{0, 0};
  for (const auto& [seq, c] : counts)
    if (c > best) {
      best = c;
      tmpl = seq;
    }
  for (size_t d = 0; d < pieces.size(); ++d) {
    const std::vector<std::string> original = Signatures(sig, pieces[d]);
    std::vector<Piece>& ps = pieces[d];
    // A regrasp of the same object: merge neighbouring pieces of one object where the
    // demo first departs from the template.
    while (Signatures(sig, ps) != tmpl && ps.size() > tmpl.size()) {
      const std::vector<std::string> s = Signatures(sig, ps);
      size_t j = 0;
      while (j < tmpl.size() && s[j] == tmpl[j]) ++j;
      if (j + 1 < ps.size() && ps[j].object == ps[j + 1].object) MergeWithNext(ps, j);
      else if (j > 0 && j < ps.size() && ps[j - 1].object == ps[j].object) MergeWithNext(ps, j - 1);
      else break;
    }
    APPL_CHECK(Signatures(sig, ps) == tmpl, "demo_", eps[d].index, " (", eps[d].layout_id, "): its pieces (",
               Join(original, ", "), ") differ from those ", best.first, " of ", pieces.size(),
               " demonstrations agree on (", Join(tmpl, ", "),
               "); the embedded segmenter gives every demo the same skill sequence and needs demonstrations that "
               "agree");
  }
  return tmpl;
}

int OverlapInto(int neighbour_core, const SegmenterOptions& opt) {
  const int want = std::max(opt.min_overlap_steps, static_cast<int>(std::lround(opt.overlap_fraction * neighbour_core)));
  return std::max(0, std::min(neighbour_core - 1, want));
}

}  // namespace appl::library
