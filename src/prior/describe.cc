#include "appl/prior/describe.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include <Eigen/Geometry>

#include "appl/core/strings.h"

namespace appl::prior {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct SceneTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  double angle = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
  std::set<std::string> points;  ///< point fields that move
  bool rotate = false;           ///< vectors, orientations and headings rotate too
  bool move_action_points = false;
};

void Apply(const ObservationSchema& s, const SceneTransform& T, double* row) {
  for (const auto& f : s.fields()) {
    if (f.frame != "world") continue;
    double* v = row + s.OffsetOf(f.name);
    if (f.kind == FieldKind::kPoint && T.points.count(f.name)) {
      const Eigen::Vector3d p = T.R * (Eigen::Vector3d(v[0], v[1], v[2]) - T.center) + T.center + T.shift;
      for (int i = 0; i < 3; ++i) v[i] = p[i];
    } else if (T.rotate && f.kind == FieldKind::kVector) {
      const Eigen::Vector3d p = T.R * Eigen::Vector3d(v[0], v[1], v[2]);
      for (int i = 0; i < 3; ++i) v[i] = p[i];
    } else if (T.rotate && f.kind == FieldKind::kQuat) {
      const Eigen::Quaterniond q = Eigen::Quaterniond(T.R) * Eigen::Quaterniond(v[0], v[1], v[2], v[3]);
      v[0] = q.w();
      v[1] = q.x();
      v[2] = q.y();
      v[3] = q.z();
    } else if (T.rotate && f.kind == FieldKind::kYaw) {
      const double c = std::cos(T.angle), sn = std::sin(T.angle);
      const double x = v[0], y = v[1];
      v[0] = c * x - sn * y;
      v[1] = sn * x + c * y;
    }
  }
}

// Groups of point fields that describe one object: <name>_pos and prev_<name>_pos.
std::map<std::string, std::vector<std::string>> PointGroups(const ObservationSchema& s,
                                                            const std::vector<Trajectory>& data) {
  std::map<std::string, std::vector<std::string>> groups;
  for (const auto& f : WorldPointFields(s)) {
    std::string g = f;
    if (g.rfind("prev_", 0) == 0) g = g.substr(5);
    if (g.size() > 4 && g.compare(g.size() - 4, 4, "_pos") == 0) g = g.substr(0, g.size() - 4);
    groups[g].push_back(f);
  }
  // Drop groups that never vary (an unused object slot).
  for (auto it = groups.begin(); it != groups.end();) {
    const int off = s.OffsetOf(it->second[0]);
    bool varies = false;
    double first = std::nan("");
    for (const auto& tr : data)
      for (int t = 0; t < tr.length && !varies; ++t)
        for (int i = 0; i < 3; ++i) {
          const double v = tr.obs[static_cast<size_t>(t) * s.dim() + off + i];
          if (std::isnan(first)) first = v;
          if (v != first) varies = true;
        }
    it = varies ? std::next(it) : groups.erase(it);
  }
  return groups;
}

Invariance Measure(const Program& p, const std::vector<Trajectory>& data, const SceneTransform& T,
                   std::string name, std::string description) {
  Invariance inv;
  inv.name = std::move(name);
  inv.description = std::move(description);
  const ObservationSchema& os = p.obs_schema();
  const ObservationSchema& as = p.action_schema();
  const int D = os.dim(), A = as.dim(), d = p.input_dim();
  std::vector<double> input_change(p.inputs().size(), 0.0), input_mag(p.inputs().size(), 0.0);
  std::vector<double> action_change(p.codecs().size(), 0.0), action_mag(p.codecs().size(), 0.0);
  std::vector<double> phi0(d), phi1(d), g(d), z0(A), z1(A);
  SceneTransform TA = T;  // actions: displacements rotate; points move only when asked
  if (!T.move_action_points) TA.points.clear();
  for (const auto& f : as.fields())
    if (T.move_action_points && f.kind == FieldKind::kPoint) TA.points.insert(f.name);
  for (const Trajectory& tr : data) {
    Trajectory moved = tr;
    for (int t = 0; t < tr.length; ++t) {
      Apply(os, T, moved.obs.data() + static_cast<size_t>(t) * D);
      Apply(as, TA, moved.actions.data() + static_cast<size_t>(t) * A);
    }
    const Timeline a = tr.timeline(D), b = moved.timeline(D);
    for (int t = 0; t < tr.length; ++t) {
      p.Inputs(a, t, phi0.data(), g.data());
      p.Inputs(b, t, phi1.data(), g.data());
      for (size_t i = 0; i < p.inputs().size(); ++i) {
        const auto& in = p.inputs()[i];
        for (int k = in.offset; k < in.offset + in.dim; ++k) {
          input_change[i] = std::max(input_change[i], std::abs(phi1[k] - phi0[k]));
          input_mag[i] = std::max(input_mag[i], std::abs(phi0[k]));
        }
      }
      p.Encode(a, t, t, tr.actions.data() + static_cast<size_t>(t) * A, z0.data());
      p.Encode(b, t, t, moved.actions.data() + static_cast<size_t>(t) * A, z1.data());
      for (size_t c = 0; c < p.codecs().size(); ++c) {
        const auto& cs = p.codecs()[c];
        for (int k = cs.offset; k < cs.offset + cs.dim; ++k) {
          action_change[c] = std::max(action_change[c], std::abs(z1[k] - z0[k]));
          action_mag[c] = std::max(action_mag[c], std::abs(z0[k]));
        }
      }
    }
  }
  for (size_t i = 0; i < p.inputs().size(); ++i)
    if (input_change[i] > 1e-9 + 1e-7 * input_mag[i]) inv.inputs_changed.push_back(p.inputs()[i].name);
  for (size_t c = 0; c < p.codecs().size(); ++c)
    if (action_change[c] > 1e-9 + 1e-7 * action_mag[c]) inv.actions_changed.push_back(p.codecs()[c].field);
  return inv;
}

std::string Fmt(double x, int digits = 3) { return FormatFixed(x, digits); }

}  // namespace

nlohmann::json Invariance::ToJson() const {
  return {{"name", name}, {"description", description}, {"inputs_changed", inputs_changed},
          {"actions_changed", actions_changed}};
}

std::vector<Invariance> MeasureInvariances(const Program& p, const std::vector<Trajectory>& data) {
  APPL_CHECK(!data.empty(), "invariances of prior '", p.id(), "': no training trajectories");
  const ObservationSchema& os = p.obs_schema();
  std::vector<Invariance> out;
  const std::vector<std::string> points = WorldPointFields(os);
  const Eigen::Vector3d shift(0.03, 0.03, 0.0);

  SceneTransform tr;
  tr.points.insert(points.begin(), points.end());
  tr.shift = shift;
  tr.move_action_points = true;
  out.push_back(Measure(p, data, tr, "translate-scene", "every world point moves by (+3, +3, 0) cm"));

  SceneTransform rot;
  rot.points = tr.points;
  rot.rotate = true;
  rot.move_action_points = true;
  rot.angle = 15 * kPi / 180;
  rot.R = Eigen::AngleAxisd(rot.angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::string hand = os.Has("hand_pos") ? "hand_pos" : os.Has("tcp_pos") ? "tcp_pos" : "";
  if (!hand.empty()) {
    for (const auto& t : data)
      for (int i = 0; i < 3; ++i) rot.center[i] += t.obs[os.OffsetOf(hand) + i] / static_cast<double>(data.size());
  }
  out.push_back(Measure(p, data, rot, "rotate-scene",
                        "the whole scene (points, directions, orientations, headings) rotates 15 deg about the "
                        "vertical axis through the mean entry position of " + (hand.empty() ? std::string("the world origin") : hand)));

  for (const auto& [group, fields] : PointGroups(os, data)) {
    SceneTransform mv;
    mv.points.insert(fields.begin(), fields.end());
    mv.shift = shift;
    out.push_back(Measure(p, data, mv, "move:" + group, "only " + Join(fields, " and ") + " move by (+3, +3, 0) cm"));
  }
  return out;
}

std::string DescribeCodec(const CodecSpec& c) {
  const std::string when =
      c.at == CodecAt::kStep ? " (evaluated at the observation of the step it executes)" : " (evaluated at the observation the chunk is predicted from)";
  const std::string frame = c.frame.empty() ? "world" : c.frame;
  if (c.codec == Codec::kNative) return c.field + ": native coordinates, z = a";
  if (c.codec == Codec::kFrame) {
    return c.kind == FieldKind::kPoint ? c.field + ": the point in frame " + frame + ", z = " + frame + ".point(a)" + when
                                       : c.field + ": the displacement in frame " + frame + " axes, z = " + frame + ".vec(a)" + when;
  }
  if (c.codec == Codec::kTarget) {
    if (c.kind == FieldKind::kPoint) return c.field + ": absolute target in frame " + frame + ", z = " + frame + ".point(a)" + when;
    return c.field + ": the absolute target it moves " + c.origin + " to, in frame " + frame + ", z = " + frame + ".point(" +
           c.origin + " + " + FormatDouble(c.scale) + "·a)" + when;
  }
  const std::string t = c.kind == FieldKind::kPoint && c.dim == 3 ? frame + ".point(a)"
                        : c.dim == 3 && !c.frame.empty()           ? frame + ".vec(a)"
                                                                    : "a";
  std::string gain = c.fit_gain ? "k (to be fitted)" : FormatDouble(c.gain);
  return c.field + ": residual against a linear term, z = " + t + " + " + gain + "·(" + c.base + ")" + when;
}

nlohmann::json DescribeJson(const Program& p, const Support& s, const std::vector<Invariance>& inv) {
  nlohmann::json inputs = nlohmann::json::array();
  for (const auto& in : p.inputs()) {
    inputs.push_back({{"name", in.name}, {"dim", in.dim}, {"offset", in.offset}, {"expr", in.expr},
                      {"fields", in.fields}, {"frames", in.frames}, {"lookback", in.lookback},
                      {"latched", in.latched}, {"note", in.note}});
  }
  nlohmann::json codecs = nlohmann::json::array();
  for (const auto& c : p.codecs()) codecs.push_back({{"field", c.field}, {"codec", c.codec}, {"text", DescribeCodec(c)}});
  std::vector<std::string> read = p.fields_read(), ignored;
  for (const auto& f : p.obs_schema().fields())
    if (!std::binary_search(read.begin(), read.end(), f.name)) ignored.push_back(f.name);
  nlohmann::json invs = nlohmann::json::array();
  for (const auto& x : inv) invs.push_back(x.ToJson());
  nlohmann::json gates = nlohmann::json::array();
  for (const auto& g : p.gates())
    gates.push_back({{"name", g.name}, {"when", g.when}, {"apply_to", g.apply_to}, {"mode", g.mode}, {"factor", g.factor}});
  nlohmann::json encs = nlohmann::json::array();
  for (const auto& e : p.encoders())
    encs.push_back({{"name", e.name}, {"type", e.type}, {"inputs", e.inputs}, {"out", e.out}, {"params", e.Params()}});
  nlohmann::json aux = nlohmann::json::array();
  for (const auto& a : p.aux())
    aux.push_back({{"name", a.name}, {"from", a.from}, {"target", a.target}, {"loss", a.loss}, {"weight", a.weight}});
  return {{"id", p.id()},
          {"task", p.task()},
          {"summary", p.summary()},
          {"program_sha256", p.Sha256()},
          {"input_dim", p.input_dim()},
          {"lookback", p.lookback()},
          {"args", p.ArgsSchema().at("properties")},
          {"inputs", inputs},
          {"gates", gates},
          {"encoders", encs},
          {"aux", aux},
          {"actions", codecs},
          {"fields_read", read},
          {"fields_ignored", ignored},
          {"invariances", invs},
          {"support", {{"n_states", s.n_states()}, {"n_entries", s.n_entries()}, {"threshold", s.threshold()}}}};
}

std::string DescribeMarkdown(const Program& p, const Support& s, const std::vector<Invariance>& inv,
                             const std::string& provenance) {
  std::ostringstream md;
  md << "# Prior `" << p.id() << "` (task " << p.task() << ")\n\n" << p.summary() << "\n\n";
  md << "Program SHA-256 `" << p.Sha256() << "`. Input vector: " << p.input_dim() << " values"
     << (p.lookback() > 0 ? ", looking back up to " + std::to_string(p.lookback()) + " control steps" : "") << ". "
     << provenance << "\n\n";
  if (!p.args().empty()) {
    md << "## Call arguments\n\nA call chooses these (`args.schema.json`); left out, each takes its default.\n\n"
          "| argument | kind | values | default | fields | about |\n|---|---|---|---|---|---|\n";
    for (const auto& a : p.args()) {
      const std::string about = a.about.empty() || a.about.back() == '.' ? a.about : a.about + ".";
      std::vector<std::string> fields;
      if (a.type == ArgType::kObject) {
        for (const auto& sfx : a.suffixes) fields.push_back(a.name + "_" + sfx);
        md << "| " << a.name << " | object | " << Join(a.one_of, ", ") << " | " << a.default_object << " | "
           << Join(fields, ", ") << " | " << about
           << (a.train_from.empty() ? "" : " Training bound it to each segment's " + a.train_from + " object.") << " |\n";
      } else if (a.type == ArgType::kInstruction) {
        md << "| " << a.name << " | instruction | words of: " << Join(a.one_of, "; ") << " | " << a.default_object
           << " | " << a.name << " (bag of " << a.vocabulary.size() << " words) | " << about
           << (a.train_from.empty() ? "" : " Training bound it to each segment's instruction.") << " |\n";
      } else {
        md << "| " << a.name << " | number | [" << FormatDouble(a.min) << ", " << FormatDouble(a.max) << "] " << a.unit
           << " | " << FormatDouble(a.default_number) << " | " << a.name << " | " << about << " |\n";
      }
    }
    md << "\n";
  }
  md << "## Inputs\n\n| input | dim | expression | reads | frames | history |\n|---|---|---|---|---|---|\n";
  for (const auto& in : p.inputs()) {
    std::string history = in.lookback > 0 ? "prev " + std::to_string(in.lookback) : "";
    if (in.latched) history += std::string(history.empty() ? "" : ", ") + "latched";
    std::string reads = in.fields.size() == p.obs_schema().fields().size() ? "all fields" : Join(in.fields, ", ");
    md << "| " << in.name << " | " << in.dim << " | `" << in.expr << "` | " << reads << " | "
       << (in.frames.empty() ? "world" : Join(in.frames, ", ")) << " | " << (history.empty() ? "-" : history) << " |\n";
  }
  md << "\n";
  if (!p.gates().empty()) {
    md << "## Gates\n\n";
    for (const auto& g : p.gates())
      md << "- `" << g.name << "`: " << Join(g.apply_to, ", ") << " "
         << (g.mode == GateMode::kZero ? "are zeroed" : "are scaled by " + FormatDouble(g.factor)) << " until `" << g.when << "`"
         << (g.smooth ? " (smooth: the multiplier blends with its value)" : " holds") << ".\n";
    md << "\n";
  }
  if (!p.encoders().empty()) {
    md << "## Learned encoders\n\n";
    for (const auto& e : p.encoders())
      md << "- `" << e.name << "`: " << (e.type == EncoderType::kMlp ? "MLP over " : "relation encoder (" + std::string(Name(e.pool)) + " pooling) over the set ")
         << Join(e.inputs, ", ") << " -> " << e.out << " values, " << e.Params() << " parameters.\n";
    md << "\n";
  }
  if (!p.aux().empty()) {
    md << "## Auxiliary heads (training only)\n\n";
    for (const auto& a : p.aux())
      md << "- `" << a.name << "` on `" << a.from << "`: predicts `" << a.target << "` (" << Name(a.loss) << ", weight "
         << FormatDouble(a.weight) << (a.mask.empty() ? "" : ", where `" + a.mask + "`") << ").\n";
    md << "\n";
  }
  md << "## Action coordinates\n\n";
  for (const auto& c : p.codecs()) md << "- " << DescribeCodec(c) << ".\n";
  md << "\n";
  std::vector<std::string> read = p.fields_read(), ignored;
  for (const auto& f : p.obs_schema().fields())
    if (!std::binary_search(read.begin(), read.end(), f.name)) ignored.push_back(f.name);
  md << "## Fields ignored\n\n" << (ignored.empty() ? "None: the inputs read every observation field." : Join(ignored, ", "))
     << "\n\n";
  md << "## Invariances (measured on the training trajectories)\n\n| transformation | inputs that change | action "
        "coordinates that change |\n|---|---|---|\n";
  for (const auto& x : inv)
    md << "| " << x.name << ": " << x.description << " | " << (x.inputs_changed.empty() ? "none" : Join(x.inputs_changed, ", "))
       << " | " << (x.actions_changed.empty() ? "none" : Join(x.actions_changed, ", ")) << " |\n";
  md << "\n## Training support\n\n" << s.n_states() << " training states, " << s.n_entries()
     << " entry states. Ranges of the input vector (all states; entry states):\n\n| component | min | max | entry "
        "min | entry max |\n|---|---|---|---|---|\n";
  for (int j = 0; j < s.dim(); ++j)
    md << "| " << s.names()[j] << " | " << Fmt(s.lo()[j]) << " | " << Fmt(s.hi()[j]) << " | " << Fmt(s.entry_lo()[j])
       << " | " << Fmt(s.entry_hi()[j]) << " |\n";
  md << "\nA state is inside the applicability region when every component lies within its range widened by "
     << FormatDouble(100 * s.margin()) << "% of its width, and its Mahalanobis distance to the training states is at most "
     << Fmt(s.threshold(), 2) << "; a state to start from is checked against the entry ranges instead. SUPPORT.json "
        "holds the numbers.\n";
  return md.str();
}

}  // namespace appl::prior
