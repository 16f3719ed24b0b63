#include "appl/runtime/catalogue.h"

#include <algorithm>
#include <set>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"

namespace appl::runtime {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool Contains(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

std::vector<std::string> Names(const json& j, const std::string& where) {
  APPL_CHECK(j.is_array(), where, " = ", j.dump(), ": must be an array of predicate names");
  std::vector<std::string> out;
  for (const auto& x : j) {
    APPL_CHECK(x.is_string(), where, " = ", j.dump(), ": must be an array of predicate names");
    out.push_back(x.get<std::string>());
  }
  return out;
}

const json& Key(const json& j, const char* key, const std::string& where) {
  APPL_CHECK(j.is_object() && j.contains(key), where, ".", key, " = (missing): required");
  return j.at(key);
}

std::string Text(const json& j, const char* key, const std::string& where) {
  const json& v = Key(j, key, where);
  APPL_CHECK(v.is_string(), where, ".", key, " = ", v.dump(), ": must be a string");
  return v.get<std::string>();
}

// criterion_steps: [min, max] with 0 <= min <= max.
void ReadSteps(const json& cs, const std::string& where, CatalogueSkill& s) {
  APPL_CHECK(cs.is_array() && cs.size() == 2 && cs[0].is_number_integer() && cs[1].is_number_integer(), where,
             ".criterion_steps = ", cs.dump(), ": must be two integers [min, max]");
  s.min_steps = cs[0].get<int>();
  s.max_steps = cs[1].get<int>();
  APPL_CHECK(0 <= s.min_steps && s.min_steps <= s.max_steps, where, ".criterion_steps = ", cs.dump(),
             ": must satisfy 0 <= min <= max");
}

json ReadJsonFile(const fs::path& path) {
  try {
    return json::parse(ReadFile(path));
  } catch (const json::parse_error& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
}

std::string ReadIfPresent(const fs::path& path) {
  std::error_code ec;
  return fs::exists(path, ec) ? ReadFile(path) : std::string();
}

}  // namespace

std::vector<std::string> CatalogueSkill::Undoes() const {
  std::vector<std::string> out;
  for (const auto& p : entry)
    if (!Contains(exit, p) && !Contains(exit_varies, p)) out.push_back(p);
  return out;
}

const CatalogueSkill* Catalogue::FindSkill(const std::string& name) const {
  for (const auto& s : skills)
    if (s.name == name) return &s;
  return nullptr;
}

std::pair<const CatalogueSkill*, const CataloguePolicy*> Catalogue::FindPolicy(const std::string& name) const {
  for (const auto& s : skills)
    for (const auto& p : s.policies)
      if (p.name == name) return {&s, &p};
  return {nullptr, nullptr};
}

json Catalogue::ToJson() const {
  json out_skills = json::array();
  for (const auto& s : skills) {
    json policies = json::array();
    for (const auto& p : s.policies)
      policies.push_back({{"name", p.name},
                          {"prior", p.prior},
                          {"verification", {{"passed", p.passed}, {"runs", p.runs}, {"transient", p.transient}}}});
    out_skills.push_back({{"name", s.name},
                          {"order", s.order},
                          {"description", s.description},
                          {"entry", s.entry},
                          {"criterion", s.criterion},
                          {"exit", s.exit},
                          {"exit_varies", s.exit_varies},
                          {"criterion_steps", {s.min_steps, s.max_steps}},
                          {"handoff", s.handoff},
                          {"policies", policies}});
  }
  return {{"task", task}, {"skills", out_skills}};
}

Catalogue Catalogue::FromJson(const json& j) {
  Catalogue c;
  c.task = Text(j, "task", "catalogue");
  const json& skills = Key(j, "skills", "catalogue");
  APPL_CHECK(skills.is_array(), "catalogue.skills = ", skills.dump(), ": must be an array");
  for (size_t k = 0; k < skills.size(); ++k) {
    const std::string where = "catalogue.skills[" + std::to_string(k) + "]";
    const json& sj = skills[k];
    CatalogueSkill s;
    s.name = Text(sj, "name", where);
    s.description = Text(sj, "description", where);
    s.handoff = Text(sj, "handoff", where);
    s.entry = Names(Key(sj, "entry", where), where + ".entry");
    s.criterion = Names(Key(sj, "criterion", where), where + ".criterion");
    s.exit = Names(Key(sj, "exit", where), where + ".exit");
    s.exit_varies = Names(Key(sj, "exit_varies", where), where + ".exit_varies");
    const json& order = Key(sj, "order", where);
    APPL_CHECK(order.is_number_integer(), where, ".order = ", order.dump(), ": must be an integer");
    s.order = order.get<int>();
    ReadSteps(Key(sj, "criterion_steps", where), where, s);
    const json& policies = Key(sj, "policies", where);
    APPL_CHECK(policies.is_array(), where, ".policies = ", policies.dump(), ": must be an array");
    for (size_t i = 0; i < policies.size(); ++i) {
      const std::string pw = where + ".policies[" + std::to_string(i) + "]";
      CataloguePolicy p;
      p.name = Text(policies[i], "name", pw);
      p.prior = Text(policies[i], "prior", pw);
      const json& v = Key(policies[i], "verification", pw);
      for (auto [key, field] : {std::pair<const char*, int*>{"passed", &p.passed}, {"runs", &p.runs}, {"transient", &p.transient}}) {
        const json& n = Key(v, key, pw + ".verification");
        APPL_CHECK(n.is_number_integer(), pw, ".verification.", key, " = ", n.dump(), ": must be an integer");
        *field = n.get<int>();
      }
      s.policies.push_back(std::move(p));
    }
    c.skills.push_back(std::move(s));
  }
  return c;
}

void Catalogue::Validate(const tasks::TaskSpec& spec) const {
  APPL_CHECK(!skills.empty(), "catalogue of '", task, "': skills = []: must list at least one skill");
  std::set<std::string> skill_names, policy_names;
  for (size_t k = 0; k < skills.size(); ++k) {
    const CatalogueSkill& s = skills[k];
    const std::string where = "catalogue.skills[" + std::to_string(k) + "]";
    APPL_CHECK(!s.name.empty(), where, ".name = \"\": must not be empty");
    APPL_CHECK(skill_names.insert(s.name).second, where, ".name = \"", s.name, "\": must be unique");
    APPL_CHECK(s.order == static_cast<int>(k), where, ".order = ", s.order, ": must be the skill's index (", k, ")");
    for (const auto* list : {&s.entry, &s.criterion, &s.exit, &s.exit_varies})
      for (const auto& p : *list) (void)spec.PredicateIndex(p);  // throws naming the predicate
    for (size_t i = 0; i < s.policies.size(); ++i) {
      const CataloguePolicy& p = s.policies[i];
      const std::string pw = where + ".policies[" + std::to_string(i) + "]";
      APPL_CHECK(!p.name.empty(), pw, ".name = \"\": must not be empty");
      APPL_CHECK(policy_names.insert(p.name).second, pw, ".name = \"", p.name, "\": must be unique");
      APPL_CHECK(p.runs >= 0 && p.passed >= 0 && p.transient >= 0 && p.passed + p.transient <= p.runs, pw,
                 ".verification = ", p.passed, "/", p.runs, " (", p.transient,
                 " transient): counts must be >= 0 with passed + transient <= runs");
    }
  }
}

CatalogueSkill SkillFromCues(const json& cues, int order, const std::string& where) {
  CatalogueSkill s;
  APPL_CHECK(cues.is_object(), where, " = ", cues.dump(), ": must be an object");
  s.name = cues.contains("name") ? Text(cues, "name", where) : Text(cues, "skill", where);
  s.description = Text(cues, "description", where);
  s.handoff = Text(cues, "handoff", where);
  const json& entry = Key(cues, "entry", where);
  const json& exit = Key(cues, "exit", where);
  s.entry = Names(Key(entry, "holds", where + ".entry"), where + ".entry.holds");
  s.exit = Names(Key(exit, "holds", where + ".exit"), where + ".exit.holds");
  if (exit.contains("varies")) s.exit_varies = Names(exit.at("varies"), where + ".exit.varies");
  s.criterion = Names(Key(cues, "criterion", where), where + ".criterion");
  if (cues.contains("criterion_steps")) ReadSteps(cues.at("criterion_steps"), where, s);
  s.order = order;
  return s;
}

Catalogue CatalogueFromSegmentation(const json& seg) {
  Catalogue c;
  c.task = Text(seg, "task", "segmentation");
  const json& skills = Key(seg, "skills", "segmentation");
  APPL_CHECK(skills.is_array(), "segmentation.skills: must be an array");
  for (size_t k = 0; k < skills.size(); ++k)
    c.skills.push_back(SkillFromCues(skills[k], static_cast<int>(k), "segmentation.skills[" + std::to_string(k) + "]"));
  return c;
}

Catalogue CatalogueFromLibrary(const library::Library& lib) {
  const fs::path seg_path = lib.dir / "segmentation.json";
  Catalogue c = CatalogueFromSegmentation(ReadJsonFile(seg_path));
  const std::string task = lib.catalogue.value("task", "");
  APPL_CHECK(c.task == task, "'", seg_path.string(), "': task = '", c.task, "': must be the library's task '", task, "'");
  for (const library::LibraryPolicy& lp : lib.policies) {
    auto it = std::find_if(c.skills.begin(), c.skills.end(), [&](const CatalogueSkill& s) { return s.name == lp.skill; });
    APPL_CHECK(it != c.skills.end(), "library '", lib.dir.string(), "': policy ", lp.name, " belongs to skill '", lp.skill,
               "', which '", seg_path.string(), "' does not list");
    // The handoff h of the policy is the skill's cues as the library recorded them.
    const fs::path handoff_path = lp.dir / "HANDOFF.json";
    CatalogueSkill h = SkillFromCues(ReadJsonFile(handoff_path), it->order, "'" + handoff_path.string() + "'");
    APPL_CHECK(h.name == it->name && h.criterion == it->criterion && h.entry == it->entry, "'", handoff_path.string(),
               "': skill '", h.name, "' (entry and criterion) differs from the segmentation's '", it->name, "'");
    it->handoff = h.handoff;

    CataloguePolicy p;
    p.name = lp.name;
    p.prior = lp.prior;
    const fs::path v_path = lp.dir / "VERIFICATION.json";
    const json v = ReadJsonFile(v_path);
    const json& summary = Key(v, "summary", "'" + v_path.string() + "'");
    p.runs = summary.value("runs", -1);
    p.passed = summary.value("passed", -1);
    p.transient = summary.value("transient", -1);
    APPL_CHECK(p.runs == lp.verified_runs && p.passed == lp.verified_passed && p.transient == lp.verified_transient, "'",
               v_path.string(), "': summary ", p.passed, "/", p.runs, " (", p.transient,
               " transient) differs from the catalogue's ", lp.verified_passed, "/", lp.verified_runs, " (",
               lp.verified_transient, " transient)");
    p.description = ReadIfPresent(lp.dir / "PRIOR.md");
    p.usage = ReadIfPresent(lp.dir / "USAGE.md");
    std::error_code ec;
    if (fs::exists(lp.dir / "SUPPORT.json", ec)) p.support = ReadJsonFile(lp.dir / "SUPPORT.json");
    if (fs::exists(lp.dir / "args.schema.json", ec)) p.args_schema = ReadJsonFile(lp.dir / "args.schema.json");
    it->policies.push_back(std::move(p));
  }
  return c;
}

}  // namespace appl::runtime
