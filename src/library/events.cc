#include "appl/library/events.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "appl/core/error.h"

namespace appl::library {
namespace {

constexpr std::string_view kGraspSuffix = "_grasped";
// Names a gripper command field goes by in the suites' command schemas.
constexpr const char* kGripperNames[] = {"gripper", "grip"};

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() > suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

// Per step t: distance between the rows t and t+1 of a field times the control rate
// (the last step repeats the one before it).
std::vector<double> Rates(const data::h5::Matrix& obs, int offset, FieldKind kind, double hz) {
  const int n = static_cast<int>(obs.rows);
  std::vector<double> out(n, 0.0);
  for (int t = 0; t + 1 < n; ++t) {
    const double* a = obs.Row(t) + offset;
    const double* b = obs.Row(t + 1) + offset;
    double d = 0;
    if (kind == FieldKind::kQuat) {
      double dot = 0;
      for (int i = 0; i < 4; ++i) dot += a[i] * b[i];
      d = 2 * std::acos(std::min(1.0, std::abs(dot)));
    } else if (kind == FieldKind::kPoint) {
      for (int i = 0; i < 3; ++i) d += (b[i] - a[i]) * (b[i] - a[i]);
      d = std::sqrt(d);
    } else {
      d = std::abs(b[0] - a[0]);
    }
    out[t] = d * hz;
  }
  if (n >= 2) out[n - 1] = out[n - 2];
  return out;
}

std::vector<uint8_t> Above(const std::vector<double>& v, double threshold) {
  std::vector<uint8_t> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) out[i] = v[i] > threshold ? 1 : 0;
  return out;
}

// Appends an on/off event at every change of a debounced signal.
void AddEdges(const std::vector<uint8_t>& s, EventKind on, EventKind off, const std::string& subject,
              std::vector<Event>& out) {
  for (size_t t = 1; t < s.size(); ++t)
    if (s[t] != s[t - 1]) out.push_back({static_cast<int>(t), s[t] ? on : off, subject});
}

}  // namespace

std::string_view EventKindName(EventKind kind) {
  switch (kind) {
    case EventKind::kGripperClose: return "gripper_close";
    case EventKind::kGripperOpen: return "gripper_open";
    case EventKind::kGraspOn: return "grasp_on";
    case EventKind::kGraspOff: return "grasp_off";
    case EventKind::kMotionOnset: return "motion_onset";
    case EventKind::kMotionOffset: return "motion_offset";
    case EventKind::kRotationOnset: return "rotation_onset";
    case EventKind::kRotationOffset: return "rotation_offset";
    case EventKind::kArticulationOnset: return "articulation_onset";
    case EventKind::kArticulationOffset: return "articulation_offset";
    case EventKind::kPredicateOn: return "predicate_on";
    case EventKind::kPredicateOff: return "predicate_off";
  }
  return "?";
}

nlohmann::json Event::ToJson() const {
  return {{"step", step}, {"kind", std::string(EventKindName(kind))}, {"subject", subject}};
}

nlohmann::json EventOptions::ToJson() const {
  return {{"translation_speed_m_per_s", translation_speed}, {"rotation_speed_rad_per_s", rotation_speed},
          {"linear_rate_m_per_s", linear_rate},             {"angular_rate_rad_per_s", angular_rate},
          {"onset_steps", onset_steps},                     {"offset_steps", offset_steps},
          {"predicate_steps", predicate_steps}};
}

nlohmann::json DemoEvents::ToJson() const {
  nlohmann::json ev = nlohmann::json::array();
  for (const auto& e : events) ev.push_back(e.ToJson());
  return {{"demo", demo}, {"steps", steps}, {"events", ev}};
}

std::vector<uint8_t> Debounce(const std::vector<uint8_t>& raw, int on_steps, int off_steps) {
  std::vector<uint8_t> out(raw.size());
  if (raw.empty()) return out;
  uint8_t state = raw[0] ? 1 : 0;
  size_t t = 0;
  while (t < raw.size()) {
    const uint8_t v = raw[t] ? 1 : 0;
    size_t end = t;
    while (end < raw.size() && (raw[end] ? 1 : 0) == v) ++end;
    const int need = v ? on_steps : off_steps;
    // A run that lasts long enough switches the state from its first step on; so does one
    // that reaches the end of the episode (the episode ended in that state).
    if (v != state && (static_cast<int>(end - t) >= need || end == raw.size())) state = v;
    std::fill(out.begin() + static_cast<std::ptrdiff_t>(t), out.begin() + static_cast<std::ptrdiff_t>(end), state);
    t = end;
  }
  return out;
}

TaskSignals::TaskSignals(const tasks::TaskSpec& s) : spec(s) {
  APPL_DEMAND(s.command_schema != nullptr && s.action_schema != nullptr);
  for (const char* name : kGripperNames) {
    if (s.command_schema->Has(name) && s.command_schema->Field(name).dim == 1) {
      gripper_field = name;
      gripper_column = s.command_schema->OffsetOf(name);
      break;
    }
  }
  APPL_CHECK(gripper_column >= 0, "task '", s.name, "': its command schema '", s.command_schema->name(),
             "' has no one-dimensional gripper field (looked for 'gripper', 'grip'); the segmenter reads grasp "
             "cycles from it");
  for (int p = 0; p < static_cast<int>(s.predicates.size()); ++p) {
    const std::string& name = s.predicates[p].name;
    if (!EndsWith(name, kGraspSuffix)) {
      subgoals.push_back(p);
      continue;
    }
    Object o;
    o.name = name.substr(0, name.size() - kGraspSuffix.size());
    o.grasp_predicate = p;
    const std::string pos = o.name + "_pos", quat = o.name + "_quat";
    if (s.schema.Has(pos) && s.schema.Field(pos).kind == FieldKind::kPoint) o.pos_offset = s.schema.OffsetOf(pos);
    if (s.schema.Has(quat) && s.schema.Field(quat).kind == FieldKind::kQuat) o.quat_offset = s.schema.OffsetOf(quat);
    objects.push_back(o);
  }
  // The controlled body: the prefixes of the action schema's point fields ("tcp_pos").
  std::set<std::string> controlled;
  for (const auto& f : s.action_schema->fields())
    if (f.kind == FieldKind::kPoint) controlled.insert(f.name.substr(0, f.name.find('_')));
  for (const auto& f : s.schema.fields()) {
    const bool own = controlled.count(f.name.substr(0, f.name.find('_'))) > 0;
    if ((f.kind == FieldKind::kPoint || f.kind == FieldKind::kQuat) && !own)
      moving.push_back({f.name, s.schema.OffsetOf(f.name), f.kind, f.unit});
  }
  for (const auto& f : s.schema.fields())
    if (f.kind == FieldKind::kScalar && f.dim == 1 && (f.unit == "m" || f.unit == "rad"))
      moving.push_back({f.name, s.schema.OffsetOf(f.name), FieldKind::kScalar, f.unit});
}

int TaskSignals::ObjectOfPredicate(int predicate) const {
  for (size_t i = 0; i < objects.size(); ++i)
    if (objects[i].grasp_predicate == predicate) return static_cast<int>(i);
  return -1;
}

DemoEvents ExtractEvents(const TaskSignals& sig, const data::DemoEpisode& ep, const EventOptions& opt) {
  const tasks::TaskSpec& spec = sig.spec;
  const int n = ep.steps();
  const std::string where = "demo_" + std::to_string(ep.index);
  APPL_CHECK(ep.predicates.rows == n && ep.predicates.cols == static_cast<int64_t>(spec.predicates.size()),
             where, ": predicates have shape (", ep.predicates.rows, ", ", ep.predicates.cols, "), expected (", n,
             ", ", spec.predicates.size(),
             "); the segmenter needs the per-step predicates (record the file again with appl demos)");
  APPL_CHECK(ep.commands.rows == n && ep.commands.cols == spec.command_schema->dim(), where,
             ": native commands have shape (", ep.commands.rows, ", ", ep.commands.cols, "), expected (", n, ", ",
             spec.command_schema->dim(), ")");
  APPL_CHECK(ep.obs.rows == n && ep.obs.cols == spec.schema.dim(), where, ": observations have shape (",
             ep.obs.rows, ", ", ep.obs.cols, "), expected (", n, ", ", spec.schema.dim(), ")");
  APPL_CHECK(n >= 2, where, ": has ", n, " steps; at least 2 are needed");
  APPL_CHECK(opt.onset_steps >= 1 && opt.offset_steps >= 1 && opt.predicate_steps >= 1,
             "event options: debounce steps must be >= 1 (onset ", opt.onset_steps, ", offset ", opt.offset_steps,
             ", predicate ", opt.predicate_steps, ")");

  DemoEvents out;
  out.demo = ep.index;
  out.steps = n;
  std::vector<Event>& ev = out.events;

  std::vector<uint8_t> raw(n);
  for (int t = 0; t < n; ++t) raw[t] = ep.commands.Row(t)[sig.gripper_column] > 0 ? 1 : 0;
  out.closing = raw;  // the planner's command is binary: no debounce
  AddEdges(out.closing, EventKind::kGripperClose, EventKind::kGripperOpen, sig.gripper_field, ev);

  const int np = static_cast<int>(spec.predicates.size());
  out.predicates.assign(np, {});
  for (int p = 0; p < np; ++p) {
    for (int t = 0; t < n; ++t) raw[t] = ep.predicates.Row(t)[p] > 0.5 ? 1 : 0;
    out.predicates[p] = Debounce(raw, opt.predicate_steps, opt.predicate_steps);
  }
  out.grasped.clear();
  for (const auto& o : sig.objects) {
    out.grasped.push_back(out.predicates[o.grasp_predicate]);
    AddEdges(out.grasped.back(), EventKind::kGraspOn, EventKind::kGraspOff, o.name, ev);
  }
  out.object_turn_rate.assign(sig.objects.size(), std::vector<double>(n, 0.0));
  for (size_t i = 0; i < sig.objects.size(); ++i)
    if (sig.objects[i].quat_offset >= 0)
      out.object_turn_rate[i] = Rates(ep.obs, sig.objects[i].quat_offset, FieldKind::kQuat, spec.control_hz);

  for (const auto& m : sig.moving) {
    const std::vector<double> rate = Rates(ep.obs, m.offset, m.kind, spec.control_hz);
    double threshold = opt.translation_speed;
    EventKind on = EventKind::kMotionOnset, off = EventKind::kMotionOffset;
    if (m.kind == FieldKind::kQuat) {
      threshold = opt.rotation_speed;
      on = EventKind::kRotationOnset;
      off = EventKind::kRotationOffset;
    } else if (m.kind == FieldKind::kScalar) {
      threshold = m.unit == "rad" ? opt.angular_rate : opt.linear_rate;
      on = EventKind::kArticulationOnset;
      off = EventKind::kArticulationOffset;
    }
    AddEdges(Debounce(Above(rate, threshold), opt.onset_steps, opt.offset_steps), on, off, m.field, ev);
  }
  for (int p : sig.subgoals)
    AddEdges(out.predicates[p], EventKind::kPredicateOn, EventKind::kPredicateOff, spec.predicates[p].name, ev);

  // Stable order: by step, then kind; subjects keep the order they were added in.
  std::stable_sort(ev.begin(), ev.end(), [](const Event& a, const Event& b) {
    return a.step != b.step ? a.step < b.step : static_cast<int>(a.kind) < static_cast<int>(b.kind);
  });
  return out;
}

}  // namespace appl::library
