#include "appl/agent/session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/data/demos.h"
#include "appl/policy/dataset.h"
#include "appl/policy/prior_check.h"
#include "appl/prior/program.h"
#include "appl/tasks/registry.h"

namespace appl::agent {
namespace fs = std::filesystem;
using nlohmann::json;

policy::Recipe DefaultCheckRecipe() {
  policy::Recipe r = policy::Recipe::Preset("quick");
  r.name = "session-check";
  r.network.down_dims = {16, 32};
  r.network.step_embed_dim = 16;
  r.batch_size = 8;
  return r;
}

json CallCost::ToJson() const {
  return {{"input_tokens", input_tokens}, {"output_tokens", output_tokens}, {"usd", usd}};
}

CallCost CallCost::FromJson(const json& j) {
  CallCost c;
  c.input_tokens = j.value("input_tokens", int64_t{0});
  c.output_tokens = j.value("output_tokens", int64_t{0});
  c.usd = j.value("usd", 0.0);
  return c;
}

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

struct CandidateState {
  std::string id;
  std::string status = "empty";  // empty | draft | submitted | invalid
  int version = 0;
  json prior, design;
  std::string prior_text, design_text, prior_sha, design_sha;
  bool compiled = false;
  std::optional<prior::Program> program;
  json diagnostics = json::array();
  std::vector<std::string> undeclared;  // fields the program reads that the design omits
  json checks = json::array();          // every check of this slot
  std::string invalid_reason;

  bool frozen() const { return status == "submitted" || status == "invalid"; }
  int checks_used() const { return static_cast<int>(checks.size()); }
  // Whether the newest check passed on the current version.
  bool current_check_ok() const {
    if (checks.empty()) return false;
    const json& last = checks.back();
    return last.at("version").get<int>() == version && last.at("ok").get<bool>();
  }
};

}  // namespace

struct DesignSession::State {
  SessionOptions opt;
  const tasks::SingleSkillTask* task = nullptr;
  policy::TrainingSet data;
  std::vector<data::DemoEpisode> demos;  // the first n episodes only
  json baselines = json::object();       // B0, B1 programs
  std::map<std::string, std::string> baseline_sha;  // SHA-256 of their files' bytes
  std::array<CandidateState, 4> cand;
  bool bundle_read = false;
  std::set<std::string> demos_read;
  json feedback = json::object();  // id -> development result, as delivered
  bool a4_feedback = false;        // feedback delivered after A4 was frozen
  int feedback_calls = 0;
  json selections = json::object();  // q3, q4
  int seq = 0;
  std::ofstream transcript;
  Toolbox tools;

  bool initial_frozen() const { return cand[0].frozen() && cand[1].frozen() && cand[2].frozen(); }
  bool feedback_read() const { return feedback_calls > 0; }

  std::string Phase() const {
    if (selections.contains("q4")) return "complete";
    if (cand[3].frozen()) return a4_feedback ? "final" : "awaiting-a4-feedback";
    if (feedback_read()) return "revision";
    if (initial_frozen()) return "awaiting-feedback";
    return "initial";
  }

  fs::path CandidateDir(const std::string& id) const { return opt.out_dir / "candidates" / id; }

  const data::DemoEpisode* FindDemo(const std::string& id) const {
    for (const auto& d : demos)
      if (d.layout_id == id) return &d;
    return nullptr;
  }

  // Refuses demonstration ids that are not in D_N, naming why.
  const data::DemoEpisode& RequireDemo(const std::string& field, const std::string& id) const {
    if (const auto* d = FindDemo(id)) return *d;
    const std::string split = id.substr(0, id.find('/'));
    if (split == "test" || split == "dev" || split == "fresh")
      Refuse(field, id, split + "-data-forbidden",
             "the " + split + " split is held out: a design session reads only the demonstrations of D_" +
                 std::to_string(opt.n));
    if (split == "demo")
      Refuse(field, id, "outside-d-n",
             "not one of the " + std::to_string(opt.n) + " demonstrations of D_" + std::to_string(opt.n) +
                 " (read_bundle lists them)");
    Refuse(field, id, "unknown-demo", "not a demonstration id; read_bundle lists the ids of D_" + std::to_string(opt.n));
  }

  // ---- tools ---------------------------------------------------------------------

  json ReadBundle(const json&) {
    const tasks::TaskInfo& info = task->info();
    json demo_list = json::array();
    json lengths = json::array();
    std::vector<const data::h5::Matrix*> obs, acts;
    for (const auto& d : demos) {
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
    const policy::Recipe& r = opt.check_recipe;
    bundle_read = true;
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
        {"action_schema", tasks::SingleSkillActionSchema().ToJson()},
        {"control",
         {{"rate_hz", 80},
          {"action", "(dx, dy, dz, g) in [-1, 1]^4: the gripper's mocap target moves by up to 1 cm per "
                     "axis per step with fixed orientation; g > 0 closes the fingers, g < 0 opens them"},
          {"n_obs_steps", r.n_obs_steps},
          {"horizon", r.horizon},
          {"n_action_steps", r.n_action_steps},
          {"episode_end", "first success, or the step cap"}}},
        {"demonstrations", {{"n", opt.n}, {"ids", demo_list}, {"episode_lengths", lengths}}},
        {"statistics", {{"observation", FieldStats(info.schema, obs)},
                        {"action", FieldStats(tasks::SingleSkillActionSchema(), acts)}}},
        {"baselines", baselines},
        {"rules",
         {{"parameter_budget", "at most 3 x the parameters of B0 under the same recipe"},
          {"checks_per_candidate", opt.max_checks_per_candidate},
          {"rows_per_call", opt.max_rows_per_call},
          {"language", "docs/prior-language.md"}}},
    };
  }

  json ReadDemoSteps(const json& a) {
    const std::string id = a.at("demo").get<std::string>();
    const data::DemoEpisode& d = RequireDemo("/demo", id);
    const ObservationSchema& schema = task->info().schema;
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
    const int count = a.value("count", opt.max_rows_per_call);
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
        const auto& names = task->info().metrics;
        for (size_t k = 0; k < names.size() && static_cast<int64_t>(k) < d.metrics.cols; ++k)
          m[names[k].name] = d.metrics.Row(t)[k];
        row["metrics"] = m;
      }
      rows.push_back(std::move(row));
    }
    demos_read.insert(id);
    return {{"demo", id}, {"steps", d.steps()}, {"start", start}, {"end", end}, {"rows", rows}};
  }

  // Every evidence reference must point at something this session has shown.
  void CheckEvidence(const json& refs) {
    for (size_t k = 0; k < refs.size(); ++k) {
      const std::string ref = refs[k].get<std::string>();
      const std::string field = "/design/evidence_refs/" + std::to_string(k);
      const std::string head = ref.substr(0, ref.find(':'));
      const std::string rest = ref.find(':') == std::string::npos ? "" : ref.substr(ref.find(':') + 1);
      if (head == "bundle") {
        if (!bundle_read) Refuse(field, ref, "evidence-not-read", "cites the bundle, which read_bundle has not returned yet");
      } else if (head == "feedback") {
        if (!feedback_read())
          Refuse(field, ref, "evidence-not-read", "cites development feedback, which this session has not received");
      } else if (head == "check") {
        const std::string cid = rest.substr(0, 2);
        const bool known = cid.size() == 2 && cid[0] == 'A' && cid[1] >= '1' && cid[1] <= '4';
        if (!known) Refuse(field, ref, "unknown-evidence", "a check reference reads check:<candidate id>, e.g. check:A1");
        if (cand[CandidateIndex(cid)].checks.empty())
          Refuse(field, ref, "evidence-not-read", "cites a check of " + cid + ", which has not been run");
      } else if (head.find('/') != std::string::npos) {
        RequireDemo(field, head);  // refuses held-out splits and demos outside D_N
        if (!demos_read.count(head))
          Refuse(field, ref, "evidence-not-read", "cites " + head + ", whose steps read_demo_steps has not returned");
      } else {
        Refuse(field, ref, "unknown-evidence",
               "an evidence reference is 'bundle[:...]', '<demo id>[:...]', 'check:<candidate>' or 'feedback[:...]'");
      }
    }
  }

  // Refuses writes the protocol does not allow now.
  void CheckWritable(const std::string& id, const std::string& field) const {
    const std::string phase = Phase();
    if (phase == "complete") Refuse(field, id, "session-complete", "q4 is recorded: the session accepts no more candidates");
    const CandidateState& c = cand[CandidateIndex(id)];
    if (c.frozen())
      Refuse(field, id, "candidate-frozen",
             id + " is " + c.status + " and frozen (prior and design hashes recorded); it cannot be changed");
    if (id == "A4") {
      if (!initial_frozen())
        Refuse(field, id, "fourth-candidate-before-feedback",
               "A1, A2 and A3 must all be submitted, and their development feedback read, before a fourth candidate");
      if (!feedback_read())
        Refuse(field, id, "feedback-not-read", "A4 is designed from the development feedback: call get_dev_feedback first");
      if (!selections.contains("q3"))
        Refuse(field, id, "q3-not-recorded", "record_selection for q3 comes before A4");
    }
  }

  json WriteCandidate(const json& a) {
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
    const ObservationSchema& schema = task->info().schema;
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
      program = prior::Program::Compile(program_json, schema, tasks::SingleSkillActionSchema(), id);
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
    CandidateState& c = cand[CandidateIndex(id)];
    const std::string prior_text = Pretty(program_json), design_text = Pretty(design);
    WriteFileAtomic(CandidateDir(id) / "prior.json", prior_text);
    WriteFileAtomic(CandidateDir(id) / "design.json", design_text);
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
                {"checks_left", opt.max_checks_per_candidate - c.checks_used()}};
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

  CandidateState& RequireDraft(const std::string& id, const std::string& what) {
    CandidateState& c = cand[CandidateIndex(id)];
    if (c.frozen())
      Refuse("/candidate", id, "candidate-frozen", id + " is " + c.status + " and frozen; " + what + " is not possible");
    if (c.status == "empty") Refuse("/candidate", id, "not-written", id + " has not been written (write_candidate)");
    return c;
  }

  json CheckCandidate(const json& a) {
    const std::string id = a.at("candidate").get<std::string>();
    if (Phase() == "complete") Refuse("/candidate", id, "session-complete", "q4 is recorded: no more checks");
    CandidateState& c = RequireDraft(id, "checking it");
    if (!c.compiled)
      Refuse("/candidate", id, "does-not-compile",
             "version " + std::to_string(c.version) + " has compile diagnostics; fix them before using a check");
    if (c.checks_used() >= opt.max_checks_per_candidate)
      Refuse("/candidate", id, "check-limit",
             id + " has used its " + std::to_string(opt.max_checks_per_candidate) +
                 " interface checks (a first check and two repairs); submit or submit_invalid");
    json report;
    bool ok = false;
    try {
      const policy::InterfaceReport r = policy::CheckInterface(*c.program, data, opt.check_recipe);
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
    WriteFileAtomic(CandidateDir(id) / "check.json", Pretty({{"candidate", id}, {"checks", all}}));
    c.checks = all;
    json out = record;
    out["candidate"] = id;
    out["checks_left"] = opt.max_checks_per_candidate - c.checks_used();
    return out;
  }

  void CheckOrder(const std::string& id) const {
    const int k = CandidateIndex(id);
    if (Phase() == "complete") Refuse("/candidate", id, "session-complete", "q4 is recorded: nothing can be submitted");
    if (k < 3) {
      for (int j = 0; j < k; ++j)
        if (!cand[j].frozen())
          Refuse("/candidate", id, "submission-order",
                 std::string(kCandidateIds[j]) + " must be submitted first: the ids fix the order of the initial proposals");
    } else {
      CheckWritable(id, "/candidate");
    }
  }

  json Freeze(CandidateState& c, const std::string& status, const std::string& reason) {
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

  json Submit(const json& a) {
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

  json SubmitInvalid(const json& a) {
    const std::string id = a.at("candidate").get<std::string>();
    CheckOrder(id);
    CandidateState& c = cand[CandidateIndex(id)];
    if (c.frozen()) Refuse("/candidate", id, "candidate-frozen", id + " is already " + c.status + " and frozen");
    c.id = id;
    return Freeze(c, "invalid", a.at("reason").get<std::string>());
  }

  json ModelEntry(const std::string& id, const DevResult& r) const {
    json cells = json::object();
    for (const auto& [name, o] : r.cells)
      cells[name] = {{"successes", o.successes}, {"episodes", o.episodes}, {"rate", o.rate()}};
    const double c = GroupSuccess(r.cells, "c"), e = GroupSuccess(r.cells, "e");
    return {{"id", id},
            {"valid", true},
            {"cells", cells},
            {"iid", GroupSuccess(r.cells, "iid")},
            {"c", c},
            {"e", e},
            {"ood", 0.5 * c + 0.5 * e},
            {"latency_ms", r.latency_ms},
            {"parameters", r.parameters}};
  }

  json Evaluate(const std::string& id, const json& program, const std::string& sha) const {
    ModelRequest req{id, task->name(), opt.n, program, sha};
    DevResult r;
    try {
      r = opt.evaluator->EvaluateDev(req);
      for (tasks::Cell cell : tasks::kAllCells)
        if (!r.cells.count(std::string(tasks::CellName(cell))))
          throw Error("the evaluator returned no result for cell " + std::string(tasks::CellName(cell)));
      return ModelEntry(id, r);
    } catch (const Error& e) {
      Refuse("evaluator", id, "evaluation-failed", std::string("development evaluation failed: ") + e.what());
    }
  }

  std::vector<SelectionEntry> Entries(const json& fb, int count) const {
    std::vector<SelectionEntry> out;
    for (int k = 0; k < count; ++k) {
      const std::string id = kCandidateIds[k];
      SelectionEntry e;
      e.id = id;
      if (!fb.contains(id) || !fb[id].at("valid").get<bool>()) {
        e.valid = false;
      } else {
        e.dev_c = fb[id].at("c");
        e.dev_e = fb[id].at("e");
        e.latency_ms = fb[id].at("latency_ms");
        e.parameters = fb[id].at("parameters");
      }
      out.push_back(e);
    }
    return out;
  }

  json GetDevFeedback(const json&) {
    const std::string phase = Phase();
    if (phase == "initial")
      Refuse("phase", phase, "feedback-before-initial-submissions",
             "development feedback exists only after A1, A2 and A3 are all submitted (valid or invalid)");
    if (opt.evaluator == nullptr) Refuse("evaluator", "", "no-evaluator", "this session has no evaluator");
    json fb = feedback;
    std::vector<std::string> ids = {"B0", "B1", "A1", "A2", "A3"};
    if (cand[3].frozen()) ids.push_back("A4");
    for (const auto& id : ids) {
      if (fb.contains(id)) continue;
      if (id[0] == 'B') {
        const json& p = baselines.at(id);
        fb[id] = Evaluate(id, p, baseline_sha.at(id));
        continue;
      }
      const CandidateState& c = cand[CandidateIndex(id)];
      if (c.status == "invalid")
        fb[id] = {{"id", id}, {"valid", false}, {"reason", c.invalid_reason}};
      else
        fb[id] = Evaluate(id, c.prior, c.prior_sha);
    }
    feedback = fb;
    ++feedback_calls;
    if (cand[3].frozen()) a4_feedback = true;
    json models = json::array();
    for (const auto& id : ids) models.push_back(fb[id]);
    const int pool = cand[3].frozen() ? 4 : 3;
    return {{"split", "dev"},
            {"models", models},
            {"rule", SelectionRuleText()},
            {"rule_selection", ExplainSelection(Entries(fb, pool))}};
  }

  json RecordSelection(const json& a) {
    const std::string slot = a.at("slot").get<std::string>();
    const json& choice = a.at("candidate");
    const std::string phase = Phase();
    if (selections.contains(slot))
      Refuse("/slot", slot, "selection-recorded", slot + " is already recorded; selections are final");
    int pool = 3;
    if (slot == "q3") {
      if (!feedback_read())
        Refuse("/slot", slot, "feedback-not-read", "q3 is selected from the development feedback of A1-A3: get_dev_feedback first");
    } else {
      pool = 4;
      if (!selections.contains("q3")) Refuse("/slot", slot, "q3-not-recorded", "q3 is recorded before q4");
      if (!cand[3].frozen())
        Refuse("/slot", slot, "a4-not-submitted", "q4 selects among A1-A4: submit (or submit_invalid) A4 first");
      if (!a4_feedback)
        Refuse("/slot", slot, "feedback-not-read", "q4 needs A4's development feedback: get_dev_feedback first");
    }
    if (choice.is_string()) {
      const std::string c = choice.get<std::string>();
      if (c == "B0" || c == "B1")
        Refuse("/candidate", c, "baseline-not-selectable", "the baselines are references, never selections");
      bool known = false;
      for (int k = 0; k < pool; ++k) known = known || c == kCandidateIds[k];
      if (!known)
        Refuse("/candidate", c, "not-a-" + slot + "-candidate",
               slot + " chooses among " + std::string(pool == 3 ? "A1-A3" : "A1-A4") + " or null");
    }
    const json why = ExplainSelection(Entries(feedback, pool));
    if (why.at("selected") != choice)
      Refuse("/candidate", choice.dump(), "selection-rule-mismatch",
             "the frozen rule selects " + why.at("selected").dump() + " (decided by " +
                 why.at("decided_by").get<std::string>() + ")");
    const json record = {{"candidate", choice}, {"rationale", a.value("rationale", "")}, {"rule", why}};
    selections[slot] = record;
    json out = record;
    out["slot"] = slot;
    return out;
  }

  json Status(const json&) const { return StateJson(); }

  json StateJson() const {
    json cands = json::object();
    for (const auto& c : cand) {
      if (c.status == "empty") continue;
      json j = {{"status", c.status},
                {"version", c.version},
                {"compiled", c.compiled},
                {"checks_used", c.checks_used()},
                {"checks_left", opt.max_checks_per_candidate - c.checks_used()}};
      if (!c.prior_text.empty()) {
        j["prior_sha256"] = c.prior_sha;
        j["design_sha256"] = c.design_sha;
        if (c.compiled) j["program_sha256"] = c.program->Sha256();
      }
      if (c.status == "invalid") j["reason"] = c.invalid_reason;
      if (c.frozen()) j["frozen"] = true;
      cands[c.id] = j;
    }
    return {{"task", opt.task},
            {"n", opt.n},
            {"designer", opt.designer},
            {"data_sha256", data.data_sha256},
            {"demos", [&] {
               json ids = json::array();
               for (const auto& d : demos) ids.push_back(d.layout_id);
               return ids;
             }()},
            {"phase", Phase()},
            {"candidates", cands},
            {"feedback", feedback},
            {"selections", selections},
            {"calls", seq}};
  }

  void RegisterTools() {
    auto add = [&](const char* name, const char* description, json schema, json (State::*fn)(const json&)) {
      tools.Add(ToolSpec{name, description, std::move(schema)}, [this, fn](const json& a) { return (this->*fn)(a); });
    };
    add("read_bundle",
        "Returns the task, its observation and action schemas, control conventions, success rule, factors, "
        "the demonstrations of D_N and their per-field statistics, and the baseline programs.",
        ObjectSchema(json::object(), {}), &State::ReadBundle);
    add("read_demo_steps", "Returns rows (observation fields, actions, optionally metrics) of one demonstration of D_N.",
        ObjectSchema({{"demo", Str(1, 100)},
                      {"fields", {{"type", "array"}, {"items", Str(1, 100)}, {"minItems", 1}, {"uniqueItems", true}}},
                      {"start", {{"type", "integer"}, {"minimum", 0}}},
                      {"count", {{"type", "integer"}, {"minimum", 1}, {"maximum", opt.max_rows_per_call}}},
                      {"include_actions", {{"type", "boolean"}}},
                      {"include_metrics", {{"type", "boolean"}}}},
                     {"demo"}),
        &State::ReadDemoSteps);
    add("write_candidate",
        "Stores a new version of a candidate (prior program and design.json) and compiles the program; compile "
        "diagnostics are returned as data.",
        ObjectSchema({{"candidate", CandidateIdSchema()}, {"prior", {{"type", "object"}}}, {"design", DesignSchema()}},
                     {"candidate", "prior", "design"}),
        &State::WriteCandidate);
    add("check_candidate",
        "Runs the interface check of the candidate's current program on D_N (at most 3 per candidate: a first check "
        "and two repairs).",
        ObjectSchema({{"candidate", CandidateIdSchema()}}, {"candidate"}), &State::CheckCandidate);
    add("submit", "Freezes a candidate whose current version compiled and passed its check; records its hashes.",
        ObjectSchema({{"candidate", CandidateIdSchema()}}, {"candidate"}), &State::Submit);
    add("submit_invalid", "Freezes a candidate slot as invalid (ineligible for selection), with the reason.",
        ObjectSchema({{"candidate", CandidateIdSchema()}, {"reason", Str()}}, {"candidate", "reason"}),
        &State::SubmitInvalid);
    add("get_dev_feedback",
        "After A1-A3 are frozen: development success per cell of B0, B1 and the candidates (A4 once it is frozen), "
        "with the frozen rule's selection.",
        ObjectSchema(json::object(), {}), &State::GetDevFeedback);
    add("record_selection", "Records q3 (among A1-A3) or q4 (among A1-A4) as the frozen rule selects; null when none is eligible.",
        ObjectSchema({{"slot", {{"type", "string"}, {"enum", {"q3", "q4"}}}},
                      {"candidate", {{"type", {"string", "null"}}, {"maxLength", 10}}},
                      {"rationale", Str(0)}},
                     {"slot", "candidate"}),
        &State::RecordSelection);
    tools.Add(ToolSpec{"session_status", "Returns the session's phase, candidates, checks used, feedback and selections.",
                       ObjectSchema(json::object(), {})},
              [this](const json& a) { return Status(a); });
  }

  void WriteState() { WriteFileAtomic(opt.out_dir / "session.json", Pretty(StateJson())); }

  void AppendLine(const json& line) {
    transcript << line.dump() << "\n";
    transcript.flush();
    APPL_CHECK(transcript.good(), "transcript ", (opt.out_dir / "transcript.jsonl").string(), ": write failed");
  }
};

DesignSession::DesignSession(SessionOptions options) : s_(std::make_unique<State>()) {
  State& s = *s_;
  s.opt = std::move(options);
  const SessionOptions& o = s.opt;
  s.task = &tasks::FindSingleSkillTask(o.task);
  APPL_CHECK(std::find(std::begin(kSessionNs), std::end(kSessionNs), o.n) != std::end(kSessionNs),
             "session n: expected 2, 5, 10 or 20 (the nested demonstration sets), got ", o.n);
  APPL_CHECK(o.max_rows_per_call >= 1, "session max_rows_per_call: expected >= 1, got ", o.max_rows_per_call);
  APPL_CHECK(o.max_checks_per_candidate >= 1, "session max_checks_per_candidate: expected >= 1, got ",
             o.max_checks_per_candidate);
  o.check_recipe.Validate();
  APPL_CHECK(!o.out_dir.empty(), "session out_dir: must be given");
  APPL_CHECK(!fs::exists(o.out_dir / "session.json") && !fs::exists(o.out_dir / "transcript.jsonl"),
             "session out_dir ", o.out_dir.string(), ": already holds a session (replay it into a fresh directory)");

  const data::DemoReader reader(o.demos);
  APPL_CHECK(!reader.long_horizon() && reader.info().task == o.task, "session demos ", o.demos.string(),
             ": holds demonstrations of '", reader.info().task, "', not of '", o.task, "'");
  APPL_CHECK(reader.info().num_demos >= o.n, "session demos ", o.demos.string(), ": holds ",
             reader.info().num_demos, " demonstrations, fewer than n = ", o.n);
  for (int k = 0; k < o.n; ++k) s.demos.push_back(reader.Read(k));
  s.data = policy::LoadTrainingSet(o.demos, o.n);

  for (const char* b : {"B0", "B1"}) {
    const fs::path p = o.priors / o.task / (std::string(b) + ".json");
    APPL_CHECK(fs::exists(p), "session priors: ", p.string(), " is missing (the baselines are evaluated with the candidates)");
    const std::string text = ReadFile(p);
    try {
      s.baselines[b] = json::parse(text);
    } catch (const json::exception& e) {
      throw Error("session priors: " + p.string() + " is not JSON (" + e.what() + ")");
    }
    s.baseline_sha[b] = Sha256Hex(text);
  }
  for (int k = 0; k < 4; ++k) s.cand[k].id = kCandidateIds[k];
  s.RegisterTools();

  fs::create_directories(o.out_dir / "candidates");
  s.transcript.open(o.out_dir / "transcript.jsonl", std::ios::out | std::ios::app);
  APPL_CHECK(s.transcript.is_open(), "session out_dir ", o.out_dir.string(), ": cannot create transcript.jsonl");
  s.AppendLine({{"kind", "session"},
                {"format", "appl-design-transcript"},
                {"version", 1},
                {"task", o.task},
                {"n", o.n},
                {"designer", o.designer},
                {"data_sha256", s.data.data_sha256},
                {"check_recipe", o.check_recipe.ToJson()},
                {"tools", s.tools.Names()}});
  s.WriteState();
}

DesignSession::~DesignSession() = default;

ToolResult DesignSession::Call(const std::string& tool, const json& args, const CallCost& cost) {
  State& s = *s_;
  const std::string before = s.Phase();
  const auto t0 = std::chrono::steady_clock::now();
  ToolResult r = s.tools.Call(tool, args);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++s.seq;
  s.AppendLine({{"kind", "call"},
                {"seq", s.seq},
                {"tool", tool},
                {"args", args},
                {"result", r.ToJson()},
                {"phase_before", before},
                {"phase_after", s.Phase()},
                {"wall_s", wall},
                {"cost", cost.ToJson()}});
  s.WriteState();
  return r;
}

json DesignSession::DescribeTools() const { return s_->tools.Describe(); }
const Toolbox& DesignSession::toolbox() const { return s_->tools; }
std::string DesignSession::phase() const { return s_->Phase(); }
json DesignSession::StateJson() const { return s_->StateJson(); }
const SessionOptions& DesignSession::options() const { return s_->opt; }
fs::path DesignSession::transcript_path() const { return s_->opt.out_dir / "transcript.jsonl"; }

ReplayReport ReplayTranscript(const fs::path& transcript, DesignSession& fresh) {
  std::ifstream in(transcript);
  APPL_CHECK(in.is_open(), "transcript ", transcript.string(), ": cannot be read");
  ReplayReport report;
  std::string line;
  int line_no = 0;
  const json state = fresh.StateJson();
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const json::exception& e) {
      throw Error("transcript " + transcript.string() + ":" + std::to_string(line_no) + ": not JSON (" + e.what() + ")");
    }
    const std::string kind = j.value("kind", "");
    if (kind == "session") {
      APPL_CHECK(j.value("task", "") == state.at("task").get<std::string>() && j.value("n", 0) == state.at("n").get<int>(),
                 "transcript ", transcript.string(), ": recorded for ", j.value("task", ""), " n=", j.value("n", 0),
                 ", replayed into ", state.at("task").get<std::string>(), " n=", state.at("n").get<int>());
      APPL_CHECK(j.value("data_sha256", "") == state.at("data_sha256").get<std::string>(), "transcript ",
                 transcript.string(), ": data_sha256 ", j.value("data_sha256", ""), " differs from the session's ",
                 state.at("data_sha256").get<std::string>());
      continue;
    }
    APPL_CHECK(kind == "call", "transcript ", transcript.string(), ":", line_no, ": kind '", kind,
               "' (expected session or call)");
    const ToolResult r =
        fresh.Call(j.at("tool").get<std::string>(), j.at("args"), CallCost::FromJson(j.value("cost", json::object())));
    ++report.calls;
    const json replayed = r.ToJson();
    if (replayed != j.at("result"))
      report.mismatches.push_back({j.value("seq", 0), j.at("tool").get<std::string>(), j.at("result"), replayed});
  }
  return report;
}

}  // namespace appl::agent
