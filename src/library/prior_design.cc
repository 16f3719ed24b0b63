#include "appl/library/prior_design.h"

#include <algorithm>
#include <cmath>

#include "appl/core/error.h"
#include "appl/policy/prior_check.h"
#include "appl/prior/program.h"

namespace appl::library {
namespace {
using nlohmann::json;

// The arm's finger and TCP orientation fields (shared by every long-horizon task).
constexpr const char* kFingers = "finger_pos";
constexpr const char* kTcpRot = "tcp_quat";
constexpr double kDestinationRadius = 0.03;  // m: the object rests this close to its destination
constexpr double kEngageRadius = 0.02;       // m: the TCP is at the object
constexpr double kMovedDistance = 0.01;      // m: the object has left its place at the call
const double kAugmentRange[3] = {0.03, 0.03, 0.0};

bool IsWorldPoint(const FieldSpec& f) { return f.kind == FieldKind::kPoint && f.frame == "world" && f.dim == 3; }

const float* Row(const policy::TrainingSet& s, const policy::Episode& e, int t) {
  return e.obs.data() + static_cast<size_t>(t) * s.obs_dim;
}

double Distance(const float* a, const float* b) {
  double sq = 0;
  for (int i = 0; i < 3; ++i) sq += (static_cast<double>(a[i]) - b[i]) * (static_cast<double>(a[i]) - b[i]);
  return std::sqrt(sq);
}

double Median(std::vector<double> v) {
  APPL_DEMAND(!v.empty(), "median of nothing");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::string Base(const std::string& field) {
  const auto u = field.rfind("_pos");
  return u == std::string::npos ? field : field.substr(0, u);
}

// The objects a call may name in place of `object` (a world point field `<o>_pos`): every
// object whose fields carry the same suffixes with the same kinds, the object first, when
// the object has an orientation field (the TCP, which has one too, is the arm's).  A prior written in an argument over them is
// callable on each.
std::vector<std::string> Peers(const ObservationSchema& s, const std::string& object, const std::string& tcp) {
  auto suffixes = [&](const std::string& o) {
    std::vector<std::pair<std::string, FieldKind>> out;
    for (const auto& f : s.fields())
      if (f.name.rfind(o + "_", 0) == 0) out.emplace_back(f.name.substr(o.size() + 1), f.kind);
    return out;
  };
  const std::string o = Base(object);
  const auto mine = suffixes(o);
  std::vector<std::string> out = {o};
  // Only free bodies (with a pose of their own) stand in for each other; a handle or a
  // place is a point and is not interchangeable with other points.
  if (std::none_of(mine.begin(), mine.end(), [](const auto& sk) { return sk.second == FieldKind::kQuat; })) return out;
  for (const auto& f : s.fields()) {
    if (!IsWorldPoint(f) || f.name == object || f.name == tcp || Base(f.name) + "_pos" != f.name) continue;
    const std::string other = Base(f.name);
    if (other.rfind(o + "_", 0) == 0 || o.rfind(other + "_", 0) == 0) continue;  // red vs red_region
    if (suffixes(other) == mine) out.push_back(other);
  }
  return out;
}

}  // namespace

SkillAnatomy ReadAnatomy(const json& skill, const policy::TrainingSet& s) {
  SkillAnatomy a;
  APPL_CHECK(!s.episodes.empty(), "prior design: skill '", skill.value("name", ""), "' has no segments");
  for (const auto& f : s.action_schema.fields())
    if (IsWorldPoint(f) && s.schema.Has(f.name)) a.tcp = f.name;
  APPL_CHECK(!a.tcp.empty(), "prior design: the action layout '", s.action_schema.name(),
             "' has no world point field that is also observed (the TCP)");
  // The object: the grasped one's point, else the world point that moves most.
  const std::string grasped = skill.value("grasped", "");
  if (!grasped.empty() && s.schema.Has(grasped + "_pos") && IsWorldPoint(s.schema.Field(grasped + "_pos")))
    a.object = grasped + "_pos";
  std::vector<std::string> points;
  for (const auto& f : s.schema.fields())
    if (IsWorldPoint(f) && f.name != a.tcp) points.push_back(f.name);
  if (a.object.empty()) {
    double best = 0;
    for (const auto& p : points) {
      const int off = s.schema.OffsetOf(p);
      std::vector<double> moved;
      for (const auto& e : s.episodes) moved.push_back(Distance(Row(s, e, e.context) + off, Row(s, e, e.length - 1) + off));
      const double m = Median(moved);
      if (m > best) best = m, a.object = p;
    }
    APPL_CHECK(!a.object.empty() && best > kMovedDistance, "prior design: no world point moves in skill '",
               skill.value("name", ""), "' and nothing is grasped; the designer needs an object");
  }
  // The destination: where the object rests at the segments' ends.
  const int obj = s.schema.OffsetOf(a.object);
  double best = kDestinationRadius;
  for (const auto& p : points) {
    if (p == a.object) continue;
    const int off = s.schema.OffsetOf(p);
    std::vector<double> d;
    for (const auto& e : s.episodes) d.push_back(Distance(Row(s, e, e.length - 1) + obj, Row(s, e, e.length - 1) + off));
    const double m = Median(d);
    if (m < best) best = m, a.destination = p, a.destination_distance = m;
  }
  return a;
}

std::vector<DesignedPrior> DesignSkillPriors(const std::string& task, const json& skill,
                                             const policy::TrainingSet& segments, const policy::Recipe& recipe) {
  const SkillAnatomy a = ReadAnatomy(skill, segments);
  const std::string name = skill.at("name");
  const std::string T = a.tcp, D = a.destination;
  const bool fingers = segments.schema.Has(kFingers), rot = segments.schema.Has(kTcpRot);
  // The object-centred families (A2, A3) read a grasped object through an argument when
  // the scene has others like it: trained on the demonstrated one, callable on each.
  const std::string grasped = skill.value("grasped", "");
  const std::vector<std::string> peers = Peers(segments.schema, a.object, a.tcp);
  const bool by_argument = !grasped.empty() && Base(a.object) == grasped && peers.size() > 1;
  json object_arg;
  if (by_argument) {
    object_arg = {{"object",
                   {{"type", "object"},
                    {"one_of", peers},
                    {"default", grasped},
                    {"train_from", "grasped"},
                    {"about", "the object the skill grasps and moves (demonstrated on " + grasped + ")"}}}};
  }
  // A1 keeps the demonstrated object; A2 and A3 use the argument's fields when there is one.
  const std::string o1 = Base(a.object), O1 = a.object;
  const std::string o = by_argument ? "object" : o1, O = by_argument ? "object_pos" : O1;
  const std::string travel = O + " - latch(" + O + ", \"call\")";
  const std::string engaged = "norm(" + T + " - " + O + ") < " + std::to_string(kEngageRadius) + " || norm(" + travel +
                              ") > " + std::to_string(kMovedDistance);
  const std::string named = by_argument ? " (the argument `object`, demonstrated on " + grasped + ")" : "";
  auto input = [](const std::string& n, const std::string& e, const std::string& note = "") {
    json j = {{"name", n}, {"expr", e}};
    if (!note.empty()) j["note"] = note;
    return j;
  };
  auto gripper_inputs = [&](json& inputs) {
    if (fingers) inputs.push_back(input("fingers", std::string("[") + kFingers + ", prev(" + kFingers + ")]"));
    if (rot) inputs.push_back(input("tcp_rot", kTcpRot, "the TCP's orientation"));
  };
  auto head = [&](const std::string& id, const std::string& family, const std::string& summary) {
    return json{{"id", task + "." + name + "." + id + "-" + family}, {"task", task}, {"summary", summary}};
  };
  std::vector<DesignedPrior> out;

  {  // A1: where the arm is, corrected
    json p = head("A1", "tcp-relative",
                  "state history with the TCP-" + o1 + " relation; TCP targets relative to the TCP at the chunk's row");
    p["frames"] = {{"TCP", {{"type", "point"}, {"origin", T}}}};
    json inputs = {input("obs_1_back", "prev(obs)"), input("obs_now", "obs"), input("tcp_to_" + o1, O1 + " - " + T)};
    if (!D.empty()) inputs.push_back(input(o1 + "_to_" + Base(D), D + " - " + O1));
    p["inputs"] = inputs;
    p["action"] = {{T, {{"codec", "frame"}, {"frame", "TCP"}, {"at", "chunk"}}}};
    out.push_back({"A1", "tcp-relative", p,
                   "The skill is a motion of the arm from where it is: predicting each TCP target as an offset from the "
                   "current TCP keeps the targets' range to one chunk's travel, so the network's error is a fraction of "
                   "centimetres where world targets spread it over the workspace.  It keeps the whole state, so it "
                   "assumes the scene is where the demonstrations had it."});
  }
  {  // A2: only relations to the object
    json p = head("A2", "object-frame", "relations to the " + o + named + " only; TCP targets in the " + o +
                                            "'s frame; every world point translated together in training");
    if (by_argument) p["args"] = object_arg;
    p["frames"] = {{"OBJ", {{"type", "point"}, {"origin", O}}}};
    json inputs = {input("tcp_in_" + o, "OBJ.point(" + T + ")"),
                   input("tcp_in_" + o + "_prev", "prev(" + T + ") - prev(" + O + ")"),
                   input(o + "_travel", travel, "how far the " + o + " has moved since the call began")};
    if (!D.empty()) inputs.push_back(input(Base(D) + "_in_" + o, "OBJ.point(" + D + ")"));
    gripper_inputs(inputs);
    p["inputs"] = inputs;
    p["action"] = {{T, {{"codec", "frame"}, {"frame", "OBJ"}, {"at", "chunk"}}}};
    p["augment"] = {{{"type", "translate"}, {"fields", "world_points"},
                     {"range", {kAugmentRange[0], kAugmentRange[1], kAugmentRange[2]}}}};
    out.push_back({"A2", "object-frame", p,
                   "The skill depends on where the TCP is relative to the " + o +
                       (D.empty() ? std::string() : " and where the " + Base(D) + " is relative to it") +
                       ", not on where the scene stands: the policy sees only those relations and places its targets "
                       "in the " + o + "'s frame, and training translates the whole scene so that the demonstrations "
                       "cover displaced objects."});
  }
  {  // A3: the frame that matters now
    json p;
    if (!D.empty()) {
      p = head("A3", "destination-frame", "the " + o + "'s frame" + named + " until it is engaged, the " + Base(D) + "'s after");
      if (by_argument) p["args"] = object_arg;
      p["let"] = {{"engaged", engaged}};
      p["frames"] = {{"OBJ", {{"type", "point"}, {"origin", O}}},
                     {"DST", {{"type", "point"}, {"origin", D}}},
                     {"PHASE", {{"type", "switch"}, {"when", "engaged"}, {"then", "DST"}, {"else", "OBJ"}}}};
      json inputs = {input("tcp_in_phase", "PHASE.point(" + T + ")"), input(o + "_in_phase", "PHASE.point(" + O + ")"),
                     input(Base(D) + "_to_" + o, D + " - " + O),
                     input("engaged", "select(engaged, 1, 0)", "1 once the TCP is at the " + o + " or it has moved")};
      gripper_inputs(inputs);
      p["inputs"] = inputs;
      p["action"] = {{T, {{"codec", "frame"}, {"frame", "PHASE"}, {"at", "chunk"}}}};
      out.push_back({"A3", "destination-frame", p,
                     "Reaching the " + o + " depends on the " + o + "; carrying it depends on the " + Base(D) +
                         ": the TCP targets are placed in the frame of whichever the skill is working toward, switched "
                         "when the " + o + " is engaged."});
    } else {
      p = head("A3", "object-frame-phase", "the " + o + "'s frame" + named + " with an engagement input: approach, then move the " + o);
      if (by_argument) p["args"] = object_arg;
      p["let"] = {{"engaged", engaged}};
      p["frames"] = {{"OBJ", {{"type", "point"}, {"origin", O}}}};
      json inputs = {input("tcp_in_" + o, "OBJ.point(" + T + ")"),
                     input("tcp_in_" + o + "_prev", "prev(" + T + ") - prev(" + O + ")"),
                     input(o + "_travel", travel, "how far the " + o + " has moved since the call began"),
                     input("engaged", "select(engaged, 1, 0)", "1 once the TCP is at the " + o + " or it has moved")};
      gripper_inputs(inputs);
      p["inputs"] = inputs;
      p["action"] = {{T, {{"codec", "frame"}, {"frame", "OBJ"}, {"at", "chunk"}}}};
      out.push_back({"A3", "object-frame-phase", p,
                     "The " + o + " has no destination point of its own (it moves with a mechanism): the skill is an "
                     "approach followed by a motion of the " + o + ", told apart by an engagement input, with targets "
                     "in the " + o + "'s frame and no augmentation (the mechanism's travel is not translation-free)."});
    }
  }
  for (auto& d : out) {
    const prior::Program program = prior::Program::Compile(d.program, segments.schema, segments.action_schema, d.id);
    const policy::InterfaceReport r = policy::CheckInterface(program, segments, recipe);
    APPL_CHECK(r.ok(), "prior design: ", d.program.at("id").get<std::string>(), " fails the interface check:\n",
               r.ToTable());
  }
  return out;
}

}  // namespace appl::library
