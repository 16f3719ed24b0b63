#include "appl/library/segmenter.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <map>
#include <set>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "pieces.h"

namespace appl::library {
namespace {

using nlohmann::json;

bool Pred(const data::DemoEpisode& ep, int row, int q) { return ep.predicates.Row(row)[q] > 0.5; }

// Four decimals, and never -0 ("-0.0" in JSON reads like a sign that is not there).
double Round4(double x) { return std::round(x * 1e4) / 1e4 + 0.0; }

// The first row in [lo, hi) from which every predicate of `qs` holds through hi - 1
// (lo when `qs` is empty; hi - 1 when they hold only there).
int FirstHoldingThrough(const data::DemoEpisode& ep, const std::vector<int>& qs, int lo, int hi) {
  int t = hi - 1;
  while (t > lo) {
    bool all = true;
    for (int q : qs) all = all && Pred(ep, t - 1, q);
    if (!all) break;
    --t;
  }
  return t;
}

// The cues at one row per demo.
Cues CuesAt(const tasks::TaskSpec& spec, const std::vector<data::DemoEpisode>& eps, const std::vector<int>& rows) {
  Cues c;
  for (size_t q = 0; q < spec.predicates.size(); ++q) {
    int n_true = 0;
    for (size_t d = 0; d < eps.size(); ++d) n_true += Pred(eps[d], rows[d], static_cast<int>(q)) ? 1 : 0;
    if (n_true == static_cast<int>(eps.size())) c.holds.push_back(spec.predicates[q].name);
    else if (n_true > 0) c.varies.push_back(spec.predicates[q].name);
  }
  for (size_t m = 0; m < spec.metrics.size(); ++m) {
    double lo = INFINITY, hi = -INFINITY;
    for (size_t d = 0; d < eps.size(); ++d) {
      const double v = eps[d].metrics.Row(rows[d])[m];
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    c.metrics[spec.metrics[m].name] = {Round4(lo), Round4(hi)};
  }
  return c;
}

// Every prefix of a field name that ends before an underscore ("a" and "a_b" of
// "a_b_pos"): the places a predicate may name as a destination.
std::set<std::string> Places(const ObservationSchema& schema) {
  std::set<std::string> out;
  for (const auto& f : schema.fields())
    for (size_t i = f.name.find('_'); i != std::string::npos; i = f.name.find('_', i + 1)) out.insert(f.name.substr(0, i));
  return out;
}

const char* const kRelations[] = {"in", "on", "at", "into", "onto", "over", "to", "under"};

// The skill's name from its object and the predicates it achieves (docs/library.md).
std::string SkillName(const tasks::TaskSpec& spec, const std::string& object, const std::vector<int>& achieved,
                      const std::vector<double>& rise, const std::set<std::string>& places, const std::string& kind) {
  int best = -1, best_class = 4;
  std::string best_name;
  for (size_t i = 0; i < achieved.size(); ++i) {
    const std::string& p = spec.predicates[achieved[i]].name;
    int cls = 3;
    std::string name = p;
    if (!object.empty() && p.rfind(object + "_", 0) == 0) {
      cls = 2;
      const std::string rest = p.substr(object.size() + 1);
      for (const char* rel : kRelations) {
        const std::string r = std::string(rel) + "_";
        if (rest.rfind(r, 0) == 0 && places.count(rest.substr(r.size())) > 0) {
          cls = 1;
          name = object + "_to_" + rest.substr(r.size());
        }
      }
    }
    if (cls < best_class || (cls == best_class && rise[i] > rise[best])) {
      best = static_cast<int>(i);
      best_class = cls;
      best_name = name;
    }
  }
  if (best >= 0) return best_name;
  return object.empty() ? std::string("skill") : object + "_" + kind;
}

}  // namespace

void SegmenterOptions::Validate() const {
  APPL_CHECK(overlap_fraction > 0 && overlap_fraction < 1, "segmenter option overlap_fraction: expected a value in (0, 1), got ",
             overlap_fraction);
  APPL_CHECK(min_overlap_steps >= 1, "segmenter option min_overlap_steps: expected >= 1, got ", min_overlap_steps);
  APPL_CHECK(reorientation_angle > 0, "segmenter option reorientation_angle: expected > 0 rad, got ", reorientation_angle);
  APPL_CHECK(reorientation_merge_steps >= 0, "segmenter option reorientation_merge_steps: expected >= 0, got ",
             reorientation_merge_steps);
  APPL_CHECK(min_skill_steps >= 2, "segmenter option min_skill_steps: expected >= 2, got ", min_skill_steps);
  APPL_CHECK(events.translation_speed > 0 && events.rotation_speed > 0 && events.linear_rate > 0 && events.angular_rate > 0,
             "event thresholds must be > 0 (translation ", events.translation_speed, " m/s, rotation ",
             events.rotation_speed, " rad/s, linear ", events.linear_rate, " m/s, angular ", events.angular_rate, " rad/s)");
}

json SegmenterOptions::ToJson() const {
  return {{"events", events.ToJson()},
          {"overlap_fraction", overlap_fraction},
          {"min_overlap_steps", min_overlap_steps},
          {"reorientation_angle_rad", reorientation_angle},
          {"reorientation_merge_steps", reorientation_merge_steps},
          {"min_skill_steps", min_skill_steps}};
}

Segmentation SegmentEpisodes(const tasks::TaskSpec& spec, const std::vector<data::DemoEpisode>& eps,
                             const SegmenterOptions& opt, std::vector<DemoEvents>* events_out) {
  opt.Validate();
  APPL_CHECK(!eps.empty(), "task '", spec.name, "': no demonstrations to segment");
  const TaskSignals sig(spec);
  const int n_demos = static_cast<int>(eps.size());
  std::vector<DemoEvents> events;
  std::vector<std::vector<Piece>> pieces;
  for (const auto& ep : eps) {
    events.push_back(ExtractEvents(sig, ep, opt.events));
    pieces.push_back(PiecesOf(sig, events.back(), opt));
  }
  const std::vector<std::string> tmpl = AlignToTemplate(sig, pieces, eps);
  const int n_skills = static_cast<int>(tmpl.size());

  // Handoffs, boundary by boundary: each needs the entry rows the previous one fixed.
  std::vector<std::vector<int>> start(n_demos, std::vector<int>(n_skills + 1, 0));
  for (int d = 0; d < n_demos; ++d) start[d][n_skills] = eps[d].steps();
  for (int b = 0; b + 1 < n_skills; ++b) {
    for (int d = 1; d < n_demos; ++d)
      APPL_CHECK(pieces[d][b].end_in_grasp == pieces[0][b].end_in_grasp, "demo_", eps[d].index,
                 ": the handoff after skill ", b + 1, (pieces[d][b].end_in_grasp ? " lies inside" : " follows"),
                 " a grasp, in demo_", eps[0].index, " it ", (pieces[0][b].end_in_grasp ? "lies inside" : "follows"),
                 " one; the embedded segmenter needs demonstrations that agree");
    if (pieces[0][b].end_in_grasp) {
      for (int d = 0; d < n_demos; ++d) start[d][b + 1] = pieces[d][b].fixed_end;
    } else {
      std::vector<int> criterion;
      for (int q = 0; q < static_cast<int>(spec.predicates.size()); ++q) {
        if (sig.ObjectOfPredicate(q) >= 0) continue;
        bool achieved = true;
        for (int d = 0; d < n_demos && achieved; ++d)
          achieved = !Pred(eps[d], start[d][b], q) && Pred(eps[d], pieces[d][b].hi - 1, q);
        if (achieved) criterion.push_back(q);
      }
      for (int d = 0; d < n_demos; ++d)
        start[d][b + 1] = FirstHoldingThrough(eps[d], criterion, pieces[d][b].lo, pieces[d][b].hi) + 1;
    }
    for (int d = 0; d < n_demos; ++d)
      APPL_CHECK(start[d][b + 1] > start[d][b] && start[d][b + 1] < eps[d].steps(), "demo_", eps[d].index,
                 ": the handoff after skill ", b + 1, " falls at step ", start[d][b + 1], ", outside (", start[d][b],
                 ", ", eps[d].steps(), "); the demonstrations are too short for their events");
  }

  Segmentation seg;
  seg.task = spec.name;
  seg.backend = "embedded";
  seg.control_hz = spec.control_hz;
  seg.settings = opt.ToJson();
  for (int d = 0; d < n_demos; ++d) {
    DemoSegmentation ds;
    ds.index = eps[d].index;
    ds.layout_id = eps[d].layout_id;
    ds.steps = eps[d].steps();
    for (int k = 0; k < n_skills; ++k) {
      SkillRange r;
      r.core_start = start[d][k];
      r.core_stop = start[d][k + 1];
      r.start = r.core_start;
      r.stop = r.core_stop;
      if (k > 0) r.start -= OverlapInto(start[d][k] - start[d][k - 1], opt);
      if (k + 1 < n_skills) r.stop += OverlapInto(start[d][k + 2] - start[d][k + 1], opt);
      ds.ranges.push_back(r);
    }
    seg.demos.push_back(ds);
  }

  // Skills: cues measured at every demo's entry and exit rows, then names and texts.
  const std::set<std::string> places = Places(spec.schema);
  std::set<std::string> used;
  for (int k = 0; k < n_skills; ++k) {
    SkillEntry s;
    const Piece& p0 = pieces[0][k];
    s.grasped = p0.object >= 0 ? sig.objects[p0.object].name : "";
    std::vector<int> entry(n_demos), exit(n_demos);
    for (int d = 0; d < n_demos; ++d) {
      entry[d] = start[d][k];
      exit[d] = start[d][k + 1] - 1;
    }
    s.entry = CuesAt(spec, eps, entry);
    s.exit = CuesAt(spec, eps, exit);
    std::vector<int> achieved;
    for (int q = 0; q < static_cast<int>(spec.predicates.size()); ++q) {
      bool a = true;
      for (int d = 0; d < n_demos && a; ++d) a = !Pred(eps[d], entry[d], q) && Pred(eps[d], exit[d], q);
      if (a) achieved.push_back(q);
    }
    std::vector<int> naming;
    std::vector<double> rise;
    int lo = INT_MAX, hi = 0;
    for (int d = 0; d < n_demos; ++d) {
      const int t = FirstHoldingThrough(eps[d], achieved, entry[d], exit[d] + 1) - entry[d];
      lo = std::min(lo, t);
      hi = std::max(hi, t);
    }
    s.criterion_steps = {lo, hi};
    for (int q : achieved) {
      s.criterion.push_back(spec.predicates[q].name);
      if (spec.predicates[q].name == "success" || sig.ObjectOfPredicate(q) >= 0) continue;
      double mean = 0;
      for (int d = 0; d < n_demos; ++d) mean += FirstHoldingThrough(eps[d], {q}, entry[d], exit[d] + 1) - entry[d];
      naming.push_back(q);
      rise.push_back(mean / n_demos);
    }
    std::string name = SkillName(spec, s.grasped, naming, rise, places, PieceKindWord(p0.flags));
    if (used.count(name) > 0) {
      int i = 2;
      while (used.count(name + "_" + std::to_string(i)) > 0) ++i;
      name += "_" + std::to_string(i);
    }
    used.insert(name);
    s.name = name;
    seg.skills.push_back(std::move(s));
  }
  for (int k = 0; k < n_skills; ++k) DescribeSkill(sig, eps, events, pieces, seg, k, opt);
  if (events_out != nullptr) *events_out = std::move(events);
  return seg;
}

Segmentation SegmentDemoFile(const std::string& demos_path, const std::string& task, const SegmenterOptions& options,
                             std::vector<DemoEvents>* events) {
  const data::DemoReader reader(demos_path);
  APPL_CHECK(task.empty() || reader.info().task == task, "--demos: '", demos_path, "' holds demonstrations of task '",
             reader.info().task, "', not of '", task, "'");
  APPL_CHECK(!reader.info().predicate_names.empty(), "--demos: '", demos_path,
             "' stores no per-step predicates (written before they were stored); the segmenter needs them: record it "
             "again with appl demos");
  std::vector<data::DemoEpisode> eps;
  for (int k = 0; k < reader.info().num_demos; ++k) eps.push_back(reader.Read(k));
  Segmentation seg = SegmentEpisodes(reader.task().spec(), eps, options, events);
  seg.demos_sha256 = FileSha256(demos_path);
  seg.demos_created_by = reader.info().created_by;
  return seg;
}

SubmissionContext ContextOfDemoFile(const std::string& demos_path) {
  const data::DemoReader reader(demos_path);
  SubmissionContext c;
  c.spec = &reader.task().spec();
  c.demos_sha256 = FileSha256(demos_path);
  for (int k = 0; k < reader.info().num_demos; ++k) c.demo_steps.push_back(reader.Read(k).steps());
  return c;
}

json SegmentToDirectory(const std::string& demos_path, const std::string& task, const SegmenterOptions& options,
                        const std::filesystem::path& dir) {
  std::vector<DemoEvents> events;
  const Segmentation seg = SegmentDemoFile(demos_path, task, options, &events);
  json ev = json::array();
  for (const auto& e : events) ev.push_back(e.ToJson());
  const json sub = seg.ToJson();
  std::filesystem::create_directories(dir);
  WriteSegmentation(dir / "segmentation.json", sub, ContextOfDemoFile(demos_path));
  WriteFileAtomic(dir / "events.json", json({{"task", seg.task},
                                             {"demos_sha256", seg.demos_sha256},
                                             {"settings", options.events.ToJson()},
                                             {"demos", ev}})
                                           .dump(1) +
                                       "\n");
  return sub;
}

}  // namespace appl::library
