// The design session's tool handlers for reading and for candidates, and their
// registration (see session_tools.h; feedback and selection are in session_feedback.cc).
#include "session_tools.h"

#include <algorithm>
#include <cmath>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/policy/prior_check.h"
#include "appl/tasks/registry.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kTextMax = 4000;

json Str(int min_len = 1, int max_len = kTextMax) {
  return {{"type", "string"}, {"minLength", min_len}, {"maxLength", max_len}};
}

json StrList(int min_items = 0) {
  return {{"type", "array"}, {"items", Str(1, 400)}, {"minItems", min_items}, {"maxItems", 64}};
}

json ObjectSchema(json properties, std::vector<std::string> required) {
  return {{"type", "object"},
          {"properties", std::move(properties)},
          {"required", std::move(required)},
          {"additionalProperties", false}};
}

json CandidateIdSchema() { return {{"type", "string"}, {"enum", {"A1", "A2", "A3", "A4"}}}; }

// The design.json every candidate carries (docs/agent.md explains each field).
json DesignSchema() {
  return ObjectSchema(
      {{"title", Str(1, 200)},
       {"coverage_gap", Str()},
       {"reusable_regularity", Str()},
       {"dependencies_preserved", StrList(1)},
       {"evidence_refs", StrList(1)},
       {"expected_failure_signature", Str()},
       {"required_runtime_fields", json{{"type", "array"},
                                        {"items", Str(1, 100)},
                                        {"minItems", 1},
                                        {"maxItems", 64},
                                        {"uniqueItems", true}}},
       {"training_only_targets", StrList(0)},
       {"parents", json{{"type", "array"},
                        {"items", {{"type", "string"}, {"enum", {"A1", "A2", "A3"}}}},
                        {"maxItems", 3},
                        {"uniqueItems", true}}},
       {"change_summary", Str()}},
      {"title", "coverage_gap", "reusable_regularity", "dependencies_preserved", "evidence_refs",
       "expected_failure_signature", "required_runtime_fields", "training_only_targets", "parents",
       "change_summary"});
}

std::string Pretty(const json& j) { return j.dump(2) + "\n"; }

int CandidateIndex(const std::string& id) { return id[1] - '1'; }  // "A1" -> 0 (ids are schema-checked)

[[noreturn]] void Refuse(std::string field, std::string value, std::string rule, std::string message) {
  throw ToolRefusal(std::move(field), std::move(value), std::move(rule), std::move(message));
}

fs::path CandidateDir(const SessionOptions& o, const std::string& id) { return o.out_dir / "candidates" / id; }

// A number as an integer when it is one (so 80 Hz reads 80, as it always has).
json Number(double x) {
  return std::fabs(x - std::round(x)) < 1e-9 ? json(static_cast<int64_t>(std::llround(x))) : json(x);
}

// Field-wise statistics over every step of the given matrices' rows.
json FieldStats(const ObservationSchema& schema, const std::vector<const data::h5::Matrix*>& mats) {
  json out = json::object();
  for (const auto& f : schema.fields()) {
    const int off = schema.OffsetOf(f.name);
    std::vector<double> mn(f.dim, INFINITY), mx(f.dim, -INFINITY), sum(f.dim, 0), sq(f.dim, 0);
    int64_t count = 0;
    for (const auto* m : mats) {
      for (int64_t r = 0; r < m->rows; ++r) {
        const double* row = m->Row(r);
        for (int k = 0; k < f.dim; ++k) {
          const double v = row[off + k];
          mn[k] = std::min(mn[k], v);
          mx[k] = std::max(mx[k], v);
          sum[k] += v;
        }
        ++count;
      }
    }
    std::vector<double> mean(f.dim), sd(f.dim);
    for (int k = 0; k < f.dim; ++k) mean[k] = count ? sum[k] / count : 0;
    for (const auto* m : mats)
      for (int64_t r = 0; r < m->rows; ++r)
        for (int k = 0; k < f.dim; ++k) {
          const double d = m->Row(r)[off + k] - mean[k];
          sq[k] += d * d;
        }
    for (int k = 0; k < f.dim; ++k) sd[k] = count ? std::sqrt(sq[k] / count) : 0;
    out[f.name] = {{"dim", f.dim}, {"min", mn}, {"max", mx}, {"mean", mean}, {"std", sd}, {"steps", count}};
  }
  return out;
}

json FactorJson(const tasks::FactorSpec& f) {
  auto iv = [](const tasks::Interval& i) { return json{i.lo, i.hi}; };
  return {{"name", f.name},          {"unit", f.unit},
          {"meaning", f.meaning},    {"low", iv(f.low)},
          {"high", iv(f.high)},      {"extrapolation_low", iv(f.ext_low)},
          {"extrapolation_high", iv(f.ext_high)}};
}
}  // namespace

bool CandidateState::current_check_ok() const {
  if (checks.empty()) return false;
  const json& last = checks.back();
  return last.at("version").get<int>() == version && last.at("ok").get<bool>();
}

SessionTools::SessionTools(const SessionOptions& options, const SessionData& data) : opt_(options), data_(data) {
  for (int k = 0; k < 4; ++k) cand_[k].id = kCandidateIds[k];
}

ProtocolProgress SessionTools::Progress() const {
  ProtocolProgress p;
  for (int k = 0; k < 4; ++k) p.frozen[k] = cand_[k].frozen();
  p.feedback_calls = feedback_calls_;
  p.a4_feedback = a4_feedback_;
  p.q3 = selections_.count("q3") > 0;
  p.q4 = selections_.count("q4") > 0;
  return p;
}

// ---- reading ------------------------------------------------------------------------

// Refuses demonstration ids that are not in D_N, naming why.
const data::DemoEpisode& SessionTools::RequireDemo(const std::string& field, const std::string& id) const {
  for (const auto& d : data_.demos)
    if (d.layout_id == id) return d;
  const std::string split = id.substr(0, id.find('/'));
  if (split == "test" || split == "dev" || split == "fresh")
    Refuse(field, id, split + "-data-forbidden",
           "the " + split + " split is held out: a design session reads only the demonstrations of D_" +
               std::to_string(opt_.n));
  if (split == "demo")
    Refuse(field, id, "outside-d-n",
           "not one of the " + std::to_string(opt_.n) + " demonstrations of D_" + std::to_string(opt_.n) +
               " (read_bundle lists them)");
  Refuse(field, id, "unknown-demo", "not a demonstration id; read_bundle lists the ids of D_" + std::to_string(opt_.n));
}

json SessionTools::ReadBundle(const json&) {
  const tasks::TaskInfo& info = data_.task->info();
  json demo_list = json::array();
  json lengths = json::array();
  std::vector<const data::h5::Matrix*> obs, acts;
  for (const auto& d : data_.demos) {
    const tasks::Layout layout = tasks::Layout::FromJson(d.layout);
    demo_list.push_back({{"id", d.layout_id},
                         {"cell", std::string(tasks::CellName(layout.cell))},
                         {"factors", {layout.factors[0], layout.factors[1]}},
                         {"steps", d.steps()},
                         {"success_step", d.success_step}});
    lengths.push_back(d.steps());
    obs.push_back(&d.obs);
    acts.push_back(&d.actions);
  }
  json metrics = json::array();
  for (const auto& m : info.metrics) metrics.push_back({{"name", m.name}, {"unit", m.unit}, {"meaning", m.meaning}});
  const policy::Recipe& r = opt_.check_recipe;
  bundle_read_ = true;
  return {
      {"task", {{"name", info.name}, {"adapted_from", info.native_id}, {"summary", info.summary},
                {"max_steps", info.max_steps}}},
      {"success_rule", info.success_rule},
      {"metrics", metrics},
      {"factors", {FactorJson(info.factors[0]), FactorJson(info.factors[1])}},
      {"cells",
       {{"iid", "LL, HH: both factors inside the demonstrated intervals, as demonstrated together"},
        {"c", "LH, HL: each factor inside a demonstrated interval, recombined"},
        {"e", "ELL, ELH, EHL, EHH: both factors in the extrapolation intervals"}}},
      {"observation_schema", info.schema.ToJson()},
      {"action_schema", info.action_schema->ToJson()},
      {"control",
       {{"rate_hz", Number(info.control_hz)},
        {"action", info.action_description},
        {"n_obs_steps", r.n_obs_steps},
        {"horizon", r.horizon},
        {"n_action_steps", r.n_action_steps},
        {"episode_end", "first success, or the step cap"}}},
      {"demonstrations", {{"n", opt_.n}, {"ids", demo_list}, {"episode_lengths", lengths}}},
      {"statistics", {{"observation", FieldStats(info.schema, obs)},
                      {"action", FieldStats(*info.action_schema, acts)}}},
      {"baselines", data_.baselines},
      {"rules",
       {{"parameter_budget", "at most 3 x the parameters of B0 under the same recipe"},
        {"checks_per_candidate", opt_.max_checks_per_candidate},
        {"rows_per_call", opt_.max_rows_per_call},
        {"language", "docs/prior-language.md"}}},
  };
}

json SessionTools::ReadDemoSteps(const json& a) {
  const std::string id = a.at("demo").get<std::string>();
  const data::DemoEpisode& d = RequireDemo("/demo", id);
  const ObservationSchema& schema = data_.task->info().schema;
  std::vector<std::string> fields;
  if (a.contains("fields")) {
    for (size_t k = 0; k < a["fields"].size(); ++k) {
      const std::string f = a["fields"][k].get<std::string>();
      if (!schema.Has(f))
        Refuse("/fields/" + std::to_string(k), f, "unknown-field",
               "not a field of the " + schema.name() + " observation schema (read_bundle lists them)");
      fields.push_back(f);
    }
  } else {
    for (const auto& f : schema.fields()) fields.push_back(f.name);
  }
  const int start = a.value("start", 0);
  const int count = a.value("count", opt_.max_rows_per_call);
  if (start >= d.steps())
    Refuse("/start", std::to_string(start), "range",
           "the demonstration has " + std::to_string(d.steps()) + " steps (0.." + std::to_string(d.steps() - 1) + ")");
  const bool with_actions = a.value("include_actions", true);
  const bool with_metrics = a.value("include_metrics", false);
  const int end = std::min(d.steps(), start + count);
  json rows = json::array();
  for (int t = start; t < end; ++t) {
    json row = {{"t", t}};
    json o = json::object();
    for (const auto& f : fields) {
      const int off = schema.OffsetOf(f);
      const int dim = schema.Field(f).dim;
      o[f] = std::vector<double>(d.obs.Row(t) + off, d.obs.Row(t) + off + dim);
    }
    row["obs"] = o;
    if (with_actions) row["action"] = std::vector<double>(d.actions.Row(t), d.actions.Row(t) + d.actions.cols);
    if (with_metrics) {
      json m = json::object();
      const auto& names = data_.task->info().metrics;
      for (size_t k = 0; k < names.size() && static_cast<int64_t>(k) < d.metrics.cols; ++k)
        m[names[k].name] = d.metrics.Row(t)[k];
      row["metrics"] = m;
    }
    rows.push_back(std::move(row));
  }
  demos_read_.insert(id);
  return {{"demo", id}, {"steps", d.steps()}, {"start", start}, {"end", end}, {"rows", rows}};
}

// Every evidence reference must point at something this session has shown.
void SessionTools::CheckEvidence(const json& refs) const {
  for (size_t k = 0; k < refs.size(); ++k) {
    const std::string ref = refs[k].get<std::string>();
    const std::string field = "/design/evidence_refs/" + std::to_string(k);
    const std::string head = ref.substr(0, ref.find(':'));
    const std::string rest = ref.find(':') == std::string::npos ? "" : ref.substr(ref.find(':') + 1);
    if (head == "bundle") {
      if (!bundle_read_) Refuse(field, ref, "evidence-not-read", "cites the bundle, which read_bundle has not returned yet");
    } else if (head == "feedback") {
      if (!Progress().feedback_read())
        Refuse(field, ref, "evidence-not-read", "cites development feedback, which this session has not received");
    } else if (head == "check") {
      const std::string cid = rest.substr(0, 2);
      const bool known = cid.size() == 2 && cid[0] == 'A' && cid[1] >= '1' && cid[1] <= '4';
      if (!known) Refuse(field, ref, "unknown-evidence", "a check reference reads check:<candidate id>, e.g. check:A1");
      if (cand_[CandidateIndex(cid)].checks.empty())
        Refuse(field, ref, "evidence-not-read", "cites a check of " + cid + ", which has not been run");
    } else if (head.find('/') != std::string::npos) {
      RequireDemo(field, head);  // refuses held-out splits and demos outside D_N
      if (!demos_read_.count(head))
        Refuse(field, ref, "evidence-not-read", "cites " + head + ", whose steps read_demo_steps has not returned");
    } else {
      Refuse(field, ref, "unknown-evidence",
             "an evidence reference is 'bundle[:...]', '<demo id>[:...]', 'check:<candidate>' or 'feedback[:...]'");
    }
  }
}

// ---- candidates ---------------------------------------------------------------------

// Refuses writes the protocol does not allow now.
void SessionTools::CheckWritable(const std::string& id, const std::string& field) const {
  const ProtocolProgress progress = Progress();
  progress.RequireOpen(field, id, "the session accepts no more candidates");
  const CandidateState& c = cand_[CandidateIndex(id)];
  if (c.frozen())
    Refuse(field, id, "candidate-frozen",
           id + " is " + c.status + " and frozen (prior and design hashes recorded); it cannot be changed");
  if (id == "A4") progress.RequireFourthCandidateAllowed(field, id);
}

json SessionTools::WriteCandidate(const json& a) {
  const std::string id = a.at("candidate").get<std::string>();
  CheckWritable(id, "/candidate");
  const json& design = a.at("design");
  const json& parents = design.at("parents");
  if (id != "A4" && !parents.empty())
    Refuse("/design/parents", parents.dump(), "initial-parents-nonempty",
           "A1-A3 are designed before any feedback and name no parents (parents = [])");
  if (id == "A4" && parents.empty())
    Refuse("/design/parents", parents.dump(), "a4-parents-required",
           "A4 is revised from the feedback and must name its parent(s) among A1-A3");
  const ObservationSchema& schema = data_.task->info().schema;
  const json& runtime = design.at("required_runtime_fields");
  for (size_t k = 0; k < runtime.size(); ++k) {
    const std::string f = runtime[k].get<std::string>();
    if (!schema.Has(f))
      Refuse("/design/required_runtime_fields/" + std::to_string(k), f, "unknown-field",
             "not a field of the " + schema.name() + " observation schema");
  }
  CheckEvidence(design.at("evidence_refs"));

  // Compile: diagnostics are data, not a refusal (the draft is stored either way).
  const json& program_json = a.at("prior");
  std::optional<prior::Program> program;
  json diagnostics = json::array();
  try {
    program = prior::Program::Compile(program_json, schema, *data_.task->info().action_schema, id);
  } catch (const prior::ProgramError& e) {
    diagnostics = e.ToJson();
    if (diagnostics.is_object() && diagnostics.contains("diagnostics")) diagnostics = diagnostics["diagnostics"];
  }
  std::vector<std::string> undeclared;
  if (program) {
    std::set<std::string> declared;
    for (const auto& f : runtime) declared.insert(f.get<std::string>());
    for (const auto& f : program->fields_read())
      if (!declared.count(f)) undeclared.push_back(f);
  }

  // Commit: files first (atomic), then the state.
  CandidateState& c = cand_[CandidateIndex(id)];
  const std::string prior_text = Pretty(program_json), design_text = Pretty(design);
  WriteFileAtomic(CandidateDir(opt_, id) / "prior.json", prior_text);
  WriteFileAtomic(CandidateDir(opt_, id) / "design.json", design_text);
  c.id = id;
  c.status = "draft";
  ++c.version;
  c.prior = program_json;
  c.design = design;
  c.prior_text = prior_text;
  c.design_text = design_text;
  c.prior_sha = Sha256Hex(prior_text);
  c.design_sha = Sha256Hex(design_text);
  c.compiled = program.has_value();
  c.program = std::move(program);
  c.diagnostics = diagnostics;
  c.undeclared = undeclared;
  json out = {{"candidate", id},
              {"version", c.version},
              {"compiled", c.compiled},
              {"diagnostics", diagnostics},
              {"prior_sha256", c.prior_sha},
              {"design_sha256", c.design_sha},
              {"checks_used", c.checks_used()},
              {"checks_left", opt_.max_checks_per_candidate - c.checks_used()}};
  if (c.compiled) {
    out["program"] = {{"id", c.program->id()},
                      {"input_dim", c.program->input_dim()},
                      {"cond_dim", c.program->cond_dim()},
                      {"action_dim", c.program->action_dim()},
                      {"fields_read", c.program->fields_read()}};
  }
  json warnings = json::array();
  for (const auto& f : undeclared)
    warnings.push_back({{"field", "/design/required_runtime_fields"},
                        {"value", f},
                        {"rule", "runtime-field-undeclared"},
                        {"message", "the program reads " + f + " at run time; the design must list it (submit refuses otherwise)"}});
  out["warnings"] = warnings;
  return out;
}

CandidateState& SessionTools::RequireDraft(const std::string& id, const std::string& what) {
  CandidateState& c = cand_[CandidateIndex(id)];
  if (c.frozen())
    Refuse("/candidate", id, "candidate-frozen", id + " is " + c.status + " and frozen; " + what + " is not possible");
  if (c.status == "empty") Refuse("/candidate", id, "not-written", id + " has not been written (write_candidate)");
  return c;
}

json SessionTools::CheckCandidate(const json& a) {
  const std::string id = a.at("candidate").get<std::string>();
  Progress().RequireOpen("/candidate", id, "no more checks");
  CandidateState& c = RequireDraft(id, "checking it");
  if (!c.compiled)
    Refuse("/candidate", id, "does-not-compile",
           "version " + std::to_string(c.version) + " has compile diagnostics; fix them before using a check");
  if (c.checks_used() >= opt_.max_checks_per_candidate)
    Refuse("/candidate", id, "check-limit",
           id + " has used its " + std::to_string(opt_.max_checks_per_candidate) +
               " interface checks (a first check and two repairs); submit or submit_invalid");
  json report;
  bool ok = false;
  try {
    const policy::InterfaceReport r = policy::CheckInterface(*c.program, data_.data, opt_.check_recipe);
    report = r.ToJson();
    ok = r.ok();
  } catch (const Error& e) {
    // A program the data cannot be run through (e.g. a residual base that is zero on
    // D_N) fails its check; the attempt counts.
    report = {{"ok", false}, {"error", e.what()}};
  }
  json record = {{"check", c.checks_used() + 1},
                 {"version", c.version},
                 {"prior_sha256", c.prior_sha},
                 {"ok", ok},
                 {"report", report}};
  json all = c.checks;
  all.push_back(record);
  WriteFileAtomic(CandidateDir(opt_, id) / "check.json", Pretty({{"candidate", id}, {"checks", all}}));
  c.checks = all;
  json out = record;
  out["candidate"] = id;
  out["checks_left"] = opt_.max_checks_per_candidate - c.checks_used();
  return out;
}

void SessionTools::CheckOrder(const std::string& id) const {
  const int k = CandidateIndex(id);
  const ProtocolProgress progress = Progress();
  progress.RequireOpen("/candidate", id, "nothing can be submitted");
  if (k < 3)
    progress.RequireSubmissionOrder(k);
  else
    CheckWritable(id, "/candidate");
}

json SessionTools::Freeze(CandidateState& c, const std::string& status, const std::string& reason) {
  c.status = status;
  c.invalid_reason = reason;
  json out = {{"candidate", c.id},
              {"status", status},
              {"version", c.version},
              {"prior_sha256", c.status == "invalid" && c.prior_text.empty() ? json(nullptr) : json(c.prior_sha)},
              {"design_sha256", c.status == "invalid" && c.design_text.empty() ? json(nullptr) : json(c.design_sha)},
              {"checks_used", c.checks_used()}};
  if (!reason.empty()) out["reason"] = reason;
  return out;
}

json SessionTools::Submit(const json& a) {
  const std::string id = a.at("candidate").get<std::string>();
  CheckOrder(id);
  CandidateState& c = RequireDraft(id, "submitting it again");
  if (!c.compiled)
    Refuse("/candidate", id, "does-not-compile", "the current version does not compile; repair it or submit_invalid");
  if (!c.undeclared.empty())
    Refuse("/design/required_runtime_fields", c.undeclared.front(), "runtime-field-undeclared",
           "the program reads " + c.undeclared.front() + " at run time but the design does not list it");
  if (!c.current_check_ok())
    Refuse("/candidate", id, c.checks.empty() || c.checks.back().at("version").get<int>() != c.version ? "not-checked" : "check-failed",
           "only a version that passed its interface check can be submitted; check it, or submit_invalid");
  return Freeze(c, "submitted", "");
}

json SessionTools::SubmitInvalid(const json& a) {
  const std::string id = a.at("candidate").get<std::string>();
  CheckOrder(id);
  CandidateState& c = cand_[CandidateIndex(id)];
  if (c.frozen()) Refuse("/candidate", id, "candidate-frozen", id + " is already " + c.status + " and frozen");
  c.id = id;
  return Freeze(c, "invalid", a.at("reason").get<std::string>());
}

void SessionTools::Register(Toolbox& tools) {
  auto add = [&](const char* name, const char* description, json schema, json (SessionTools::*fn)(const json&)) {
    tools.Add(ToolSpec{name, description, std::move(schema)}, [this, fn](const json& a) { return (this->*fn)(a); });
  };
  add("read_bundle",
      "Returns the task, its observation and action schemas, control conventions, success rule, factors, "
      "the demonstrations of D_N and their per-field statistics, and the baseline programs.",
      ObjectSchema(json::object(), {}), &SessionTools::ReadBundle);
  add("read_demo_steps", "Returns rows (observation fields, actions, optionally metrics) of one demonstration of D_N.",
      ObjectSchema({{"demo", Str(1, 100)},
                    {"fields", {{"type", "array"}, {"items", Str(1, 100)}, {"minItems", 1}, {"uniqueItems", true}}},
                    {"start", {{"type", "integer"}, {"minimum", 0}}},
                    {"count", {{"type", "integer"}, {"minimum", 1}, {"maximum", opt_.max_rows_per_call}}},
                    {"include_actions", {{"type", "boolean"}}},
                    {"include_metrics", {{"type", "boolean"}}}},
                   {"demo"}),
      &SessionTools::ReadDemoSteps);
  add("write_candidate",
      "Stores a new version of a candidate (prior program and design.json) and compiles the program; compile "
      "diagnostics are returned as data.",
      ObjectSchema({{"candidate", CandidateIdSchema()}, {"prior", {{"type", "object"}}}, {"design", DesignSchema()}},
                   {"candidate", "prior", "design"}),
      &SessionTools::WriteCandidate);
  add("check_candidate",
      "Runs the interface check of the candidate's current program on D_N (at most 3 per candidate: a first check "
      "and two repairs).",
      ObjectSchema({{"candidate", CandidateIdSchema()}}, {"candidate"}), &SessionTools::CheckCandidate);
  add("submit", "Freezes a candidate whose current version compiled and passed its check; records its hashes.",
      ObjectSchema({{"candidate", CandidateIdSchema()}}, {"candidate"}), &SessionTools::Submit);
  add("submit_invalid", "Freezes a candidate slot as invalid (ineligible for selection), with the reason.",
      ObjectSchema({{"candidate", CandidateIdSchema()}, {"reason", Str()}}, {"candidate", "reason"}),
      &SessionTools::SubmitInvalid);
  add("get_dev_feedback",
      "After A1-A3 are frozen: development success per cell of B0, B1 and the candidates (A4 once it is frozen), "
      "with the frozen rule's selection.",
      ObjectSchema(json::object(), {}), &SessionTools::GetDevFeedback);
  add("record_selection", "Records q3 (among A1-A3) or q4 (among A1-A4) as the frozen rule selects; null when none is eligible.",
      ObjectSchema({{"slot", {{"type", "string"}, {"enum", {"q3", "q4"}}}},
                    {"candidate", {{"type", {"string", "null"}}, {"maxLength", 10}}},
                    {"rationale", Str(0)}},
                   {"slot", "candidate"}),
      &SessionTools::RecordSelection);
  tools.Add(ToolSpec{"session_status", "Returns the session's phase, candidates, checks used, feedback and selections.",
                     ObjectSchema(json::object(), {})},
            [this](const json&) { return Summary().ToJson(); });
}

}  // namespace appl::agent
