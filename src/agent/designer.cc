#include "appl/agent/designer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <set>

#include "appl/core/error.h"
#include "designer_memory.h"

namespace appl::agent {
using nlohmann::json;

namespace {
using Knowledge = DesignerMemory;

// ---- the session's tools -------------------------------------------------------------

ToolResult Use(DesignSession& s, DesignerRun& run, const std::string& tool, const json& args) {
  ToolResult r = s.Call(tool, args);
  if (!r.ok) {
    ++run.refusals;
    run.refused.push_back(tool + ": " + r.error.rule);
  }
  return r;
}

json Require(DesignSession& s, DesignerRun& run, const std::string& tool, const json& args) {
  ToolResult r = Use(s, run, tool, args);
  if (!r.ok) throw Error("embedded designer: " + tool + " was refused: " + r.error.ToString());
  return r.value;
}

Knowledge Read(DesignSession& s, DesignerRun& run) {
  Knowledge k;
  k.bundle = Require(s, run, "read_bundle", json::object());
  for (const auto& f : k.bundle.at("observation_schema").at("fields"))
    k.fields.push_back({f.at("name"), f.at("kind"), f.at("frame"), f.at("dim")});
  const int per_call = k.bundle.at("rules").at("rows_per_call");
  for (const auto& d : k.bundle.at("demonstrations").at("ids")) {
    DemoRows rows;
    rows.id = d.at("id");
    rows.steps = d.at("steps");
    for (int start = 0; start < rows.steps; start += per_call) {
      const json v = Require(s, run, "read_demo_steps",
                             {{"demo", rows.id}, {"start", start}, {"count", std::min(per_call, rows.steps - start)}});
      for (const auto& row : v.at("rows")) {
        for (const auto& [name, value] : row.at("obs").items())
          rows.obs[name].push_back(value.get<std::vector<double>>());
        rows.actions.push_back(row.at("action").get<std::vector<double>>());
      }
    }
    k.evidence.push_back(rows.id + ":steps 0-" + std::to_string(rows.steps - 1));
    k.demos.push_back(std::move(rows));
  }
  return k;
}

// ---- programs --------------------------------------------------------------------------

// A program in parts, so that A4 can combine the parts of two parents.
struct Parts {
  std::string family;
  json frames = json::object(), lets = json::object(), action = json::object();
  std::vector<json> inputs, gates, encoders, aux, augment;
  std::vector<std::string> goal_inputs, contact_inputs;  // inputs carrying the goal / the hand-object relation
  std::vector<std::string> targets;                      // training-only targets, described

  void Input(const std::string& name, const std::string& expr, const std::string& note = "") {
    for (const auto& i : inputs)
      if (i.at("name") == name) return;
    json j = {{"name", name}, {"expr", expr}};
    if (!note.empty()) j["note"] = note;
    inputs.push_back(j);
  }
  bool HasInput(const std::string& name) const {
    for (const auto& i : inputs)
      if (i.at("name") == name) return true;
    return false;
  }
  void Merge(json& into, const json& from) {
    for (const auto& [key, value] : from.items()) {
      APPL_DEMAND(!into.contains(key) || into[key] == value);
      into[key] = value;
    }
  }

  json Program(const std::string& id, const std::string& task, const std::string& summary) const {
    json p = {{"id", id}, {"task", task}, {"summary", summary}, {"inputs", inputs}};
    if (!frames.empty()) p["frames"] = frames;
    if (!lets.empty()) p["let"] = lets;
    if (!gates.empty()) p["gates"] = gates;
    if (!encoders.empty()) p["encoders"] = encoders;
    if (!aux.empty()) p["aux"] = aux;
    if (!action.empty()) p["action"] = action;
    if (!augment.empty()) p["augment"] = augment;
    return p;
  }
};

struct Names {
  std::string A, M, a, m;  // approached / moved fields and their base names
};

Names NamesOf(const DemoAnalysis& a) { return {a.approached, a.moved, Base(a.approached), Base(a.moved)}; }

std::string EngagedLet(const DemoAnalysis& a) {
  return "norm(hand_pos - " + a.approached + ") < " + Num(a.contact_radius) + " || norm(" + a.moved + " - latch(" +
         a.moved + ", \"call\")) > 0.01";
}

// World vector expression v in the mechanism frame when the analysis found one.
std::string InFrame(const DemoAnalysis& a, const std::string& v) { return a.frame_regular ? "S.vec(" + v + ")" : v; }

void AddMechanismFrame(const DemoAnalysis& a, Parts& p) {
  if (a.frame_regular)
    p.Merge(p.frames, {{"S", {{"type", "yaw"}, {"origin", a.yaw_origin}, {"yaw", a.yaw_field}}}});
}

void AddEngaged(const DemoAnalysis& a, Parts& p) {
  p.Merge(p.lets, {{"engaged", EngagedLet(a)}});
  p.Input("engaged", "select(engaged, 1, 0)", "1 once the hand is at the " + Base(a.approached) + " or the " +
                                                  Base(a.moved) + " has started to move");
}

// Residual codec against the phase's proportional law, in the mechanism frame if any.
json ResidualCodec(const DemoAnalysis& a) {
  const Names n = NamesOf(a);
  auto gain = [](double g) { return std::abs(g) < 0.1 ? 1.0 : g; };
  const std::string approach = Num(gain(a.gain_approach)) + " * (" + InFrame(a, n.A + " - hand_pos") + ")";
  const std::string transport = Num(gain(a.gain_transport)) + " * (" + InFrame(a, "goal_pos - " + n.M) + ")";
  json c = {{"codec", "residual"}, {"base", "select(engaged, " + transport + ", " + approach + ")"}, {"gain", "fit"}};
  if (a.frame_regular) c["frame"] = "S";
  return c;
}

Parts FamilyParts(const std::string& family, const DemoAnalysis& a) {
  const Names n = NamesOf(a);
  Parts p;
  p.family = family;
  p.Input("aperture", "[gripper_aperture, prev(gripper_aperture)]");
  if (family == "object-relative") {
    p.Merge(p.frames, {{"P", {{"type", "point"}, {"origin", n.A}}}});
    p.Input("hand_" + n.a, n.A + " - hand_pos");
    p.contact_inputs.push_back("hand_" + n.a);
    p.Input("goal_" + n.m, "goal_pos - " + n.M);
    p.goal_inputs.push_back("goal_" + n.m);
    for (const auto& o : a.objects)
      if (o != n.A) p.Input(Base(o) + "_" + n.a, o + " - " + n.A);
    p.Input("velocity", "hand_pos - prev(hand_pos)");
    p.Input("hand", "hand_pos", "absolute position (workspace limits); varied by the augmentation");
    p.action = {{"move", {{"codec", "frame"}, {"frame", "P"}, {"at", "step"}}}};
    p.augment.push_back({{"type", "translate"}, {"fields", "world_points"}, {"range", {0.02, 0.02, 0.0}}});
  } else if (family == "task-frame") {
    if (a.frame_regular) {
      AddMechanismFrame(a, p);
      p.Input("hand_" + n.a + "_S", "S.vec(hand_pos - " + n.A + ")");
      p.contact_inputs.push_back("hand_" + n.a + "_S");
      p.Input("goal_" + n.m + "_S", "S.vec(goal_pos - " + n.M + ")");
      p.goal_inputs.push_back("goal_" + n.m + "_S");
      p.Input(n.a + "_in_S", "S.point(" + n.A + ")");
      p.Input(n.m + "_travel_S", "S.vec(" + n.M + " - latch(" + n.M + ", \"call\"))",
              "how far the " + n.m + " has moved since the call began, in mechanism axes");
      p.Input("velocity_S", "S.vec(hand_pos - prev(hand_pos))");
      p.action = {{"move", {{"codec", "frame"}, {"frame", "S"}, {"at", "step"}}}};
    } else {
      // No mechanism heading: the task frame is the approached object's until engagement,
      // the goal's after it.
      p.Merge(p.lets, {{"engaged", EngagedLet(a)}});
      p.Merge(p.frames, {{"O", {{"type", "point"}, {"origin", n.A}}},
                         {"G", {{"type", "point"}, {"origin", "goal_pos"}}},
                         {"T", {{"type", "switch"}, {"when", "engaged"}, {"then", "G"}, {"else", "O"}}}});
      p.Input("hand_in_T", "T.point(hand_pos)");
      p.contact_inputs.push_back("hand_in_T");
      p.Input(n.m + "_in_T", "T.point(" + n.M + ")");
      p.Input("goal_" + n.m, "goal_pos - " + n.M);
      p.goal_inputs.push_back("goal_" + n.m);
      AddEngaged(a, p);
      p.Input("velocity", "hand_pos - prev(hand_pos)");
      p.action = {{"move", {{"codec", "frame"}, {"frame", "T"}, {"at", "step"}}}};
    }
  } else if (family == "residual-codec") {
    AddMechanismFrame(a, p);
    const std::string sfx = a.frame_regular ? "_S" : "";
    p.Input("err_" + n.a + sfx, InFrame(a, n.A + " - hand_pos"));
    p.contact_inputs.push_back("err_" + n.a + sfx);
    p.Input("err_goal" + sfx, InFrame(a, "goal_pos - " + n.M));
    p.goal_inputs.push_back("err_goal" + sfx);
    AddEngaged(a, p);
    p.Input("velocity" + sfx, InFrame(a, "hand_pos - prev(hand_pos)"));
    p.action = {{"move", ResidualCodec(a)}};
  } else if (family == "phase-gating") {
    p.Input("hand_" + n.a, n.A + " - hand_pos");
    p.contact_inputs.push_back("hand_" + n.a);
    p.Input("goal_" + n.m, "goal_pos - " + n.M);
    p.Input("goal_hand", "goal_pos - hand_pos");
    p.goal_inputs = {"goal_" + n.m, "goal_hand"};
    AddEngaged(a, p);
    p.Input("velocity", "hand_pos - prev(hand_pos)");
    p.Input("hand", "hand_pos", "absolute position (workspace limits)");
  } else {
    throw InternalError("embedded designer: unknown family " + family);
  }
  if (family == "phase-gating") {
    p.gates.push_back({{"name", "hide_goal"}, {"when", "engaged"}, {"apply_to", p.goal_inputs}, {"mode", "zero"}});
    p.encoders.push_back({{"name", "contact"},
                          {"type", "mlp"},
                          {"inputs", {p.contact_inputs.front(), "aperture", "velocity"}},
                          {"hidden", {32}},
                          {"out", 16}});
    p.aux.push_back({{"name", "engage_soon"}, {"from", "contact"}, {"target", "future(engaged, 8)"},
                     {"loss", "bce"}, {"weight", 0.1}});
    p.targets.push_back("engage_soon: whether the engagement condition holds 8 steps later (bce, training only)");
  }
  return p;
}

// A4: the best parent's representation (inputs, frames, codec unless replaced) with the
// helper parent's distinguishing mechanism.
Parts Combine(const Parts& best, const Parts& helper, const DemoAnalysis& a) {
  Parts p = best;
  p.family = best.family + "+" + helper.family;
  const Names n = NamesOf(a);
  if (helper.family == "residual-codec") {
    AddMechanismFrame(a, p);
    if (!p.HasInput("engaged")) AddEngaged(a, p);
    p.Merge(p.lets, {{"engaged", EngagedLet(a)}});
    p.action = {{"move", ResidualCodec(a)}};
  } else if (helper.family == "task-frame") {
    if (a.frame_regular) {
      AddMechanismFrame(a, p);
      p.Input("hand_" + n.a + "_S", "S.vec(hand_pos - " + n.A + ")");
      p.Input("goal_" + n.m + "_S", "S.vec(goal_pos - " + n.M + ")");
      p.goal_inputs.push_back("goal_" + n.m + "_S");
      if (best.family == "residual-codec") {
        p.action["move"]["at"] = "step";  // the residual is already in S; evaluate it per step
      } else {
        p.action = {{"move", {{"codec", "frame"}, {"frame", "S"}, {"at", "step"}}}};
      }
    } else {
      p.Merge(p.lets, {{"engaged", EngagedLet(a)}});
      p.Merge(p.frames, helper.frames);
      p.Input("hand_in_T", "T.point(hand_pos)");
      p.Input(n.m + "_in_T", "T.point(" + n.M + ")");
      if (best.family != "residual-codec")
        p.action = {{"move", {{"codec", "frame"}, {"frame", "T"}, {"at", "step"}}}};
    }
  } else if (helper.family == "object-relative") {
    p.Merge(p.frames, helper.frames);
    for (const auto& o : a.objects)
      if (o != n.A) p.Input(Base(o) + "_" + n.a, o + " - " + n.A);
    p.Input("hand", "hand_pos", "absolute position (workspace limits); varied by the augmentation");
    if (best.family != "residual-codec")
      p.action = {{"move", {{"codec", "frame"}, {"frame", "P"}, {"at", "step"}}}};
    if (p.augment.empty()) p.augment = helper.augment;
  } else if (helper.family == "phase-gating") {
    if (!p.HasInput("engaged")) AddEngaged(a, p);
    p.Merge(p.lets, {{"engaged", EngagedLet(a)}});
    if (!p.HasInput("velocity") && !p.HasInput("velocity_S")) p.Input("velocity", "hand_pos - prev(hand_pos)");
    const std::string vel = p.HasInput("velocity") ? "velocity" : "velocity_S";
    p.gates.push_back({{"name", "hide_goal"}, {"when", "engaged"}, {"apply_to", p.goal_inputs}, {"mode", "zero"}});
    p.encoders.push_back({{"name", "contact"},
                          {"type", "mlp"},
                          {"inputs", {p.contact_inputs.front(), "aperture", vel}},
                          {"hidden", {32}},
                          {"out", 16}});
    p.aux = helper.aux;
    p.targets = helper.targets;
  }
  return p;
}

// Simplifications used as repairs, in order: first the optional training machinery, then
// the gates and the codec.
Parts Simplify(Parts p, int level) {
  if (level >= 1) {
    p.augment.clear();
    p.aux.clear();
    p.encoders.clear();
    p.targets.clear();
  }
  if (level >= 2) {
    p.gates.clear();
    p.action = json::object();
  }
  return p;
}

// Every schema field an expression of the program names (frame origins count only when a
// point method or a target codec uses the frame: vec() reads the rotation alone).
std::vector<std::string> FieldsRead(const json& program, const std::vector<FieldInfo>& schema) {
  std::set<std::string> names;
  auto scan = [&](const std::string& text) {
    std::string cur;
    for (size_t i = 0; i <= text.size(); ++i) {
      const char c = i < text.size() ? text[i] : ' ';
      if (std::isalnum(static_cast<unsigned char>(c)) || c == '_') {
        cur += c;
      } else {
        if (!cur.empty() && !std::isdigit(static_cast<unsigned char>(cur[0]))) names.insert(cur);
        cur.clear();
      }
    }
  };
  std::string all;
  for (const auto& i : program.at("inputs")) all += i.at("expr").get<std::string>() + " ";
  if (program.contains("let"))
    for (const auto& [k, v] : program["let"].items()) all += v.get<std::string>() + " ";
  if (program.contains("gates"))
    for (const auto& g : program["gates"]) all += g.at("when").get<std::string>() + " ";
  std::set<std::string> point_frames;
  if (program.contains("action"))
    for (const auto& [k, c] : program["action"].items()) {
      for (const char* key : {"origin", "base"})
        if (c.contains(key) && c[key].is_string()) all += c[key].get<std::string>() + " ";
      if (c.value("codec", "") == "target") point_frames.insert(c.value("frame", "world"));
    }
  if (program.contains("frames")) {
    const json& frames = program["frames"];
    for (const auto& [name, f] : frames.items())
      if (all.find(name + ".point(") != std::string::npos || all.find(name + ".world_point(") != std::string::npos)
        point_frames.insert(name);
    // A switch frame's branches are used as it is.
    for (const auto& [name, f] : frames.items())
      if (f.at("type") == "switch" && point_frames.count(name)) {
        point_frames.insert(f.at("then").get<std::string>());
        point_frames.insert(f.at("else").get<std::string>());
      }
    for (const auto& [name, f] : frames.items()) {
      for (const char* key : {"yaw", "quat", "when"})
        if (f.contains(key)) all += f[key].get<std::string>() + " ";
      if (point_frames.count(name) && f.contains("origin")) all += f["origin"].get<std::string>() + " ";
    }
  }
  scan(all);
  std::vector<std::string> out;
  for (const auto& f : schema)
    if (names.count(f.name)) out.push_back(f.name);
  return out;
}

// ---- design records --------------------------------------------------------------------

std::string FamilyTitle(const std::string& family, const DemoAnalysis& a) {
  const Names n = NamesOf(a);
  if (family == "object-relative")
    return "[object-relative] hand, goal and scene relative to the " + n.a + "; moves as steps (frame codec, per step)";
  if (family == "task-frame")
    return a.frame_regular ? "[task-frame] everything in the " + Base(a.yaw_origin) + "'s yaw frame, moves included"
                           : "[task-frame] the " + n.a + "'s frame until engagement, the goal's after it";
  if (family == "residual-codec")
    return "[residual-codec] residual against a fitted proportional pull (" + n.a + " first, then goal)";
  return "[phase-gating] goal relations hidden until the hand engages the " + n.a;
}

std::string AnalysisText(const DemoAnalysis& a) {
  std::string s = "The " + Base(a.moved) + " moves most (mean displacement " + Num(a.displacement.at(a.moved)) + " m); the hand ";
  s += "reaches the " + Base(a.approached) + " first (closest " + Num(a.min_hand_dist.at(a.approached)) +
       " m at normalized time " + Num(a.approach_time.at(a.approached), 2) + ").";
  if (!a.yaw_field.empty())
    s += " Across demonstrations the task vectors spread " + Num(a.spread_world) + " m in world axes and " +
         Num(a.spread_frame) + " m in the " + a.yaw_field + " frame" +
         (a.frame_regular ? " (regular in that frame)." : " (no clear gain from that frame).");
  s += " Moves follow " + Num(a.gain_approach) + " x (" + Base(a.approached) + " - hand) before engagement (R2 " +
       Num(a.r2_approach, 2) + ") and " + Num(a.gain_transport) + " x (goal - " + Base(a.moved) +
       ") while engaged (R2 " + Num(a.r2_transport, 2) + ").";
  return s;
}

std::string SpuriousText(const DemoAnalysis& a) {
  std::string s;
  for (const auto& p : a.pairs)
    if (!p.coupled)
      s += (s.empty() ? "" : "; ") + p.a + " and " + p.b + " co-vary across D_N (r = " + Num(p.corr, 2) +
           ") but their offset varies by " + Num(p.offset_spread) + " m, so they are independent factors";
  return s.empty() ? "no co-varying initial positions without a constant offset were found" : s;
}

std::string CoupledText(const DemoAnalysis& a) {
  std::string s;
  for (const auto& p : a.pairs)
    if (p.coupled) s += (s.empty() ? "" : "; ") + p.a + " and " + p.b + " keep a constant offset (" + Num(p.offset_spread) + " m)";
  return s;
}

json DesignFor(const Parts& parts, const DemoAnalysis& a, const std::vector<std::string>& fields,
               const std::vector<std::string>& evidence, const std::vector<std::string>& parents,
               const std::string& title, const std::string& change) {
  const Names n = NamesOf(a);
  const std::string family = parts.family;
  std::string gap, regularity, failure;
  std::vector<std::string> deps = {"hand to " + n.a};
  if (n.M != n.A) deps.push_back(n.m + " to " + n.a);
  deps.push_back("goal to " + n.m);
  const std::string coupled = CoupledText(a);
  auto has = [&](const std::string& f) { return family.find(f) != std::string::npos; };
  gap = "D_N shows only the demonstrated (LL/HH) layouts; recombined and extrapolated layouts place the " + n.a +
        " and the goal at positions" + (a.yaw_field.empty() ? "" : " and headings") +
        " never seen together. " + SpuriousText(a) + ".";
  regularity = "family " + family + ": " + AnalysisText(a);
  if (has("task-frame"))
    regularity += a.frame_regular ? " The mechanism frame removes the heading from the inputs and the moves."
                                  : " Relative to the current reference (the " + n.a + ", then the goal) the motion repeats.";
  if (has("object-relative")) regularity += " Relative to the " + n.a + " the approach repeats across layouts.";
  if (has("residual-codec")) regularity += " The network predicts the deviation from the fitted proportional pull.";
  if (has("phase-gating"))
    regularity += " The goal matters only after engagement (hand within " + Num(a.contact_radius) + " m of the " + n.a +
                  ", or the " + n.m + " moved; every demonstration is engaged for at least " +
                  Num(100 * a.engaged_fraction, 0) + "% of its rows).";
  if (!coupled.empty()) regularity += " Coupled: " + coupled + ".";
  failure = "Dev cells ";
  if (has("task-frame") && a.frame_regular)
    failure += "ELL/ELH/EHL/EHH (extrapolated heading) fail if the mechanism frame does not carry the motion; ";
  if (has("object-relative")) failure += "LH/HL fail if the goal relation is still used as a proxy for the " + n.a + "; ";
  if (has("residual-codec")) failure += "fail with overshoot near the " + n.a + " if the fitted gain does not transfer; ";
  if (has("phase-gating")) failure += "fail with the hand stalling at the " + n.a + " if the gate never opens; ";
  failure += "the support check flags inputs outside the training range.";
  std::vector<std::string> targets = parts.targets;
  return {{"title", title.empty() ? FamilyTitle(family, a) : title},
          {"coverage_gap", gap},
          {"reusable_regularity", regularity},
          {"dependencies_preserved", deps},
          {"evidence_refs", evidence},
          {"expected_failure_signature", failure},
          {"required_runtime_fields", fields},
          {"training_only_targets", targets},
          {"parents", parents},
          {"change_summary", change}};
}

// Writes, checks (repairing by simplification) and submits one candidate.
DesignerProposal Propose(DesignSession& s, DesignerRun& run, Knowledge& k, const std::string& id, const Parts& full,
                         const std::vector<std::string>& parents, const std::string& title, const std::string& change,
                         std::vector<std::string> evidence) {
  DesignerProposal out;
  out.candidate = id;
  out.family = full.family;
  out.parents = parents;
  const int max_checks = k.bundle.at("rules").at("checks_per_candidate");
  std::string last_problem = "no attempt";
  std::vector<std::string> extra_fields;  // fields the compiler reports that the scan missed
  int level = 0, writes = 0;
  while (level < 3 && out.checks < max_checks && writes < 5) {
    const Parts p = Simplify(full, level);
    const std::string task = k.a.task;
    std::string summary = FamilyTitle(full.family.substr(0, full.family.find('+')), k.a);
    if (level > 0) summary += " (repair " + std::to_string(level) + ": optional parts removed)";
    std::string slug = p.family;
    std::replace(slug.begin(), slug.end(), '+', '_');
    const json program = p.Program(task + "." + id + "-" + slug, task, summary);
    std::vector<std::string> ev = evidence;
    if (out.checks > 0) ev.push_back("check:" + id);
    std::string ch = change;
    if (level > 0) ch += " Repair " + std::to_string(level) + " after: " + last_problem.substr(0, 300);
    std::vector<std::string> fields = FieldsRead(program, k.fields);
    for (const auto& f : extra_fields)
      if (std::find(fields.begin(), fields.end(), f) == fields.end()) fields.push_back(f);
    const json design = DesignFor(p, k.a, fields, ev, parents, title, ch);
    ++writes;
    const ToolResult w = Use(s, run, "write_candidate", {{"candidate", id}, {"prior", program}, {"design", design}});
    if (!w.ok) {
      last_problem = w.error.ToString();
      ++level;
      continue;
    }
    ++out.versions;
    out.prior = program;
    out.design = design;
    if (!w.value.at("compiled").get<bool>()) {
      last_problem = "compile diagnostics " + w.value.at("diagnostics").dump();
      ++level;
      continue;
    }
    if (!w.value.at("warnings").empty()) {  // declare what the program really reads, same level
      last_problem = "warnings " + w.value.at("warnings").dump();
      for (const auto& f : w.value.at("program").at("fields_read")) extra_fields.push_back(f.get<std::string>());
      continue;
    }
    const ToolResult c = Use(s, run, "check_candidate", {{"candidate", id}});
    if (!c.ok) {
      last_problem = c.error.ToString();
      break;
    }
    ++out.checks;
    if (c.value.at("ok").get<bool>()) {
      Require(s, run, "submit", {{"candidate", id}});
      out.status = "submitted";
      return out;
    }
    last_problem = "interface check failed: " + c.value.at("report").dump();
    ++level;
  }
  Require(s, run, "submit_invalid", {{"candidate", id}, {"reason", last_problem.substr(0, 3900)}});
  out.status = "invalid";
  return out;
}

std::vector<std::string> BaseEvidence(const Knowledge& k) {
  std::vector<std::string> ev = {"bundle:observation_schema", "bundle:statistics"};
  for (const auto& e : k.evidence) ev.push_back(e);
  return ev;
}

}  // namespace


void EmbeddedDesigner::ProposeInitial(DesignSession& s, DesignerRun& run) {
  Knowledge k = Read(s, run);
  Analyse(k);
  run.analysis = k.a;
  // The three best-supported families, ties in kDesignFamilies order.
  std::vector<std::string> order(std::begin(kDesignFamilies), std::end(kDesignFamilies));
  std::stable_sort(order.begin(), order.end(), [&](const std::string& x, const std::string& y) {
    return k.a.family_support.at(x) > k.a.family_support.at(y) + 1e-12;
  });
  const std::vector<std::string> ev = BaseEvidence(k);
  for (int i = 0; i < 3; ++i) {
    const Parts p = FamilyParts(order[i], k.a);
    run.proposals.push_back(Propose(s, run, k, kCandidateIds[i], p, {}, "",
                                    "initial proposal " + std::string(kCandidateIds[i]) + " of family " + p.family +
                                        " (support " + Num(k.a.family_support.at(p.family), 2) + ")",
                                    ev));
  }
  run.memory = std::make_shared<DesignerMemory>(std::move(k));
}

void EmbeddedDesigner::Revise(DesignSession& s, DesignerRun& run) {
  APPL_CHECK(run.memory != nullptr && run.proposals.size() == 3,
             "embedded designer: Revise needs this run's ProposeInitial on the same session first");
  Knowledge& k = *run.memory;
  const json fb = Require(s, run, "get_dev_feedback", json::object());
  run.q3 = fb.at("rule_selection").at("selected");
  Require(s, run, "record_selection",
          {{"slot", "q3"}, {"candidate", run.q3}, {"rationale", "the frozen rule's choice (decided by " +
                                                                 fb.at("rule_selection").at("decided_by").get<std::string>() + ")"}});

  // Which parent did best, and which cell group it fails most.
  struct Result {
    std::string id;
    bool valid = false;
    double c = 0, e = 0;
    json cells;
  };
  std::map<std::string, Result> res;
  for (const auto& m : fb.at("models")) {
    Result r;
    r.id = m.at("id");
    r.valid = m.at("valid");
    if (r.valid) r.c = m.at("c"), r.e = m.at("e"), r.cells = m.at("cells");
    res[r.id] = r;
  }
  std::string best, helper;
  for (int i = 0; i < 3; ++i) {
    const std::string id = kCandidateIds[i];
    if (!res[id].valid) continue;
    const double sc = 0.5 * res[id].c + 0.5 * res[id].e;
    if (best.empty() || sc > 0.5 * res[best].c + 0.5 * res[best].e + 1e-12) best = id;
  }
  std::string weak = "c";
  std::string change;
  Parts a4;
  std::vector<std::string> parents;
  std::vector<std::string> ev = BaseEvidence(k);
  ev.push_back("feedback:dev cells of A1-A3");
  auto family_of = [&](const std::string& id) { return run.proposals[id[1] - '1'].family; };
  if (best.empty()) {
    // Nothing valid to build on: A4 restarts from A1's family in its simplest form.
    parents = {"A1"};
    a4 = Simplify(FamilyParts(family_of("A1"), k.a), 2);
    a4.family = family_of("A1") + "+simplified";
    change = "A1-A3 were all invalid; A4 rebuilds A1's family without gates, encoders, heads and codec.";
  } else {
    const Result& b = res[best];
    weak = b.c <= b.e ? "c" : "e";
    std::string failing;
    for (const auto& [cell, o] : b.cells.items())
      if (o.at("rate").get<double>() < 0.5) failing += (failing.empty() ? "" : ", ") + cell + " " + Num(o.at("rate").get<double>(), 2);
    for (int i = 0; i < 3; ++i) {
      const std::string id = kCandidateIds[i];
      if (id == best || !res[id].valid) continue;
      const double g = weak == "c" ? res[id].c : res[id].e, h = helper.empty() ? -1 : (weak == "c" ? res[helper].c : res[helper].e);
      if (helper.empty() || g > h + 1e-12) helper = id;
    }
    const Parts bp = FamilyParts(family_of(best), k.a);
    ev.push_back("feedback:" + best + " c " + Num(b.c, 2) + " e " + Num(b.e, 2));
    if (helper.empty()) {
      parents = {best};
      a4 = bp;
      a4.family = bp.family + "+augment";
      if (a4.augment.empty() && bp.family != "task-frame") {
        a4.Input("hand", "hand_pos", "absolute position (workspace limits); varied by the augmentation");
        a4.augment.push_back({{"type", "translate"}, {"fields", "world_points"}, {"range", {0.03, 0.03, 0.0}}});
      }
      change = best + " (" + bp.family + ") is the only valid parent; its weaker group is " + weak +
               " (failing cells: " + (failing.empty() ? "none below 0.5" : failing) +
               "), so A4 keeps it and widens the training layouts by a whole-scene translation.";
    } else {
      const Result& h = res[helper];
      parents = {best, helper};
      const Parts hp = FamilyParts(family_of(helper), k.a);
      a4 = Combine(bp, hp, k.a);
      ev.push_back("feedback:" + helper + " c " + Num(h.c, 2) + " e " + Num(h.e, 2));
      change = best + " (" + bp.family + ") has the best dev score (C " + Num(b.c, 2) + ", E " + Num(b.e, 2) +
               "); its weaker group is " + std::string(weak == "c" ? "C (recombined)" : "E (extrapolated)") +
               " with failing cells " + (failing.empty() ? "none below 0.5" : failing) + ". " + helper + " (" +
               hp.family + ") does best on that group (" + Num(weak == "c" ? h.c : h.e, 2) + "), so A4 keeps " +
               best + "'s inputs and frames and adds " + helper + "'s " +
               (hp.family == "residual-codec"  ? "residual codec"
                : hp.family == "phase-gating"  ? "phase gate and engagement head"
                : hp.family == "task-frame"    ? "task frame and frame-coordinate moves"
                                               : "object-frame targets and translation augmentation") +
               ".";
    }
  }
  const std::string title = "[" + a4.family + "] A4 from " + parents.front() + (parents.size() > 1 ? " and " + parents[1] : "");
  run.proposals.push_back(Propose(s, run, k, "A4", a4, parents, title, change, ev));

  const json fb4 = Require(s, run, "get_dev_feedback", json::object());
  run.q4 = fb4.at("rule_selection").at("selected");
  Require(s, run, "record_selection",
          {{"slot", "q4"}, {"candidate", run.q4}, {"rationale", "the frozen rule's choice (decided by " +
                                                                 fb4.at("rule_selection").at("decided_by").get<std::string>() + ")"}});
}

DesignerRun EmbeddedDesigner::Run(DesignSession& s) {
  DesignerRun run;
  ProposeInitial(s, run);
  Revise(s, run);
  return run;
}

}  // namespace appl::agent
