#include "appl/library/segmentation.h"

#include <algorithm>
#include <cstdio>
#include <regex>
#include <set>
#include <sstream>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/strings.h"

namespace appl::library {
namespace {

using nlohmann::json;

json CuesJson(const Cues& c) {
  json metrics = json::object();
  for (const auto& [name, r] : c.metrics) metrics[name] = {r.first, r.second};
  return {{"holds", c.holds}, {"varies", c.varies}, {"metrics", metrics}};
}

bool IsSnakeCase(const std::string& s) {
  static const std::regex re("[a-z][a-z0-9]*(_[a-z0-9]+)*");
  return std::regex_match(s, re);
}

// Collects violations while walking the document.
class Checker {
 public:
  explicit Checker(const SubmissionContext& ctx) : ctx_(ctx) {
    for (const auto& p : ctx.spec->predicates) predicates_.insert(p.name);
    for (const auto& m : ctx.spec->metrics) metrics_.insert(m.name);
  }

  std::vector<Violation> Run(const json& doc) {
    if (!doc.is_object()) {
      Fail("(document)", doc, "must be a JSON object");
      return out_;
    }
    if (Has(doc, "format", "", json::value_t::string) && doc["format"] != kSegmentationFormat)
      Fail("format", doc["format"], std::string("must be \"") + kSegmentationFormat + "\"");
    if (Has(doc, "version", "", json::value_t::number_integer) && doc["version"] != kSegmentationVersion)
      Fail("version", doc["version"], "must be " + std::to_string(kSegmentationVersion) + " (the version this build reads)");
    if (Has(doc, "task", "", json::value_t::string) && doc["task"] != ctx_.spec->name)
      Fail("task", doc["task"], "must name the demonstrations' task \"" + ctx_.spec->name + "\"");
    if (Has(doc, "backend", "", json::value_t::string) && doc["backend"].get<std::string>().empty())
      Fail("backend", doc["backend"], "must name the backend that produced the submission");
    if (Has(doc, "demos_sha256", "", json::value_t::string) && !ctx_.demos_sha256.empty() &&
        doc["demos_sha256"] != ctx_.demos_sha256)
      Fail("demos_sha256", doc["demos_sha256"],
           "must be the SHA-256 of the demonstration file's bytes (" + ctx_.demos_sha256 + ")");
    std::vector<std::string> names;
    if (Has(doc, "skills", "", json::value_t::array)) names = CheckSkills(doc["skills"]);
    if (Has(doc, "demos", "", json::value_t::array) && !names.empty()) CheckDemos(doc["demos"], names);
    return out_;
  }

 private:
  void Fail(const std::string& field, const json& value, const std::string& rule) {
    std::string v = value.dump();
    if (v.size() > 120) v = v.substr(0, 117) + "...";
    out_.push_back({field, v, rule});
  }

  static const char* TypeName(json::value_t t) {
    switch (t) {
      case json::value_t::string: return "a string";
      case json::value_t::array: return "an array";
      case json::value_t::object: return "an object";
      case json::value_t::number_integer: return "an integer";
      default: return "a number";
    }
  }

  // Whether `obj[key]` exists with the type `t` (unsigned integers count as integers);
  // records a violation otherwise.
  bool Has(const json& obj, const std::string& key, const std::string& path, json::value_t t) {
    const std::string field = path.empty() ? key : path + "." + key;
    if (!obj.contains(key)) {
      Fail(field, nullptr, std::string("is required (") + TypeName(t) + ")");
      return false;
    }
    const json& v = obj[key];
    const bool ok = t == json::value_t::number_integer ? v.is_number_integer()
                    : t == json::value_t::number_float ? v.is_number()
                                                       : v.type() == t;
    if (!ok) Fail(field, v, std::string("must be ") + TypeName(t));
    return ok;
  }

  void CheckPredicateList(const json& list, const std::string& field) {
    if (!list.is_array()) return Fail(field, list, "must be an array of predicate names");
    for (size_t i = 0; i < list.size(); ++i)
      if (!list[i].is_string() || predicates_.count(list[i].get<std::string>()) == 0)
        Fail(field + "[" + std::to_string(i) + "]", list[i],
             "must name a predicate of the task (" + Join(std::vector<std::string>(predicates_.begin(), predicates_.end()), ", ") + ")");
  }

  void CheckCues(const json& skill, const std::string& key, const std::string& path) {
    if (!Has(skill, key, path, json::value_t::object)) return;
    const json& c = skill[key];
    const std::string p = path + "." + key;
    if (Has(c, "holds", p, json::value_t::array)) CheckPredicateList(c["holds"], p + ".holds");
    if (c.contains("varies")) CheckPredicateList(c["varies"], p + ".varies");
    if (!c.contains("metrics")) return;
    if (!c["metrics"].is_object()) return Fail(p + ".metrics", c["metrics"], "must be an object {metric: [min, max]}");
    for (const auto& [name, r] : c["metrics"].items()) {
      const std::string f = p + ".metrics." + name;
      if (metrics_.count(name) == 0) Fail(f, name, "must name a metric of the task");
      else if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number() || r[0] > r[1])
        Fail(f, r, "must be [min, max] with min <= max");
    }
  }

  std::vector<std::string> CheckSkills(const json& skills) {
    std::vector<std::string> names;
    if (skills.empty()) {
      Fail("skills", skills, "must hold at least one skill");
      return names;
    }
    std::set<std::string> seen;
    bool ok = true;
    for (size_t k = 0; k < skills.size(); ++k) {
      const std::string p = "skills[" + std::to_string(k) + "]";
      const json& s = skills[k];
      if (!s.is_object()) {
        Fail(p, s, "must be an object");
        ok = false;
        continue;
      }
      if (Has(s, "name", p, json::value_t::string)) {
        const std::string name = s["name"];
        if (!IsSnakeCase(name)) Fail(p + ".name", s["name"], "must be lower_snake_case ([a-z][a-z0-9]*(_[a-z0-9]+)*)");
        if (!seen.insert(name).second) Fail(p + ".name", s["name"], "must be unique among the skills");
        names.push_back(name);
      } else {
        ok = false;
      }
      for (const char* text : {"description", "handoff"})
        if (Has(s, text, p, json::value_t::string) && s[text].get<std::string>().empty())
          Fail(p + "." + text, s[text], "must not be empty");
      CheckCues(s, "entry", p);
      CheckCues(s, "exit", p);
      if (Has(s, "criterion", p, json::value_t::array)) CheckPredicateList(s["criterion"], p + ".criterion");
    }
    if (!ok) names.clear();
    return names;
  }

  // [a, b] as two integers, or a violation.
  bool Interval(const json& r, const std::string& key, const std::string& path, int& a, int& b) {
    if (!Has(r, key, path, json::value_t::array)) return false;
    const json& v = r[key];
    if (v.size() != 2 || !v[0].is_number_integer() || !v[1].is_number_integer()) {
      Fail(path + "." + key, v, "must be [start, stop] (two integers, half-open)");
      return false;
    }
    a = v[0].get<int>();
    b = v[1].get<int>();
    return true;
  }

  void CheckDemos(const json& demos, const std::vector<std::string>& names) {
    const size_t n = ctx_.demo_steps.size();
    if (demos.size() != n)
      Fail("demos", static_cast<int64_t>(demos.size()),
           "must hold one entry per demonstration of the file (" + std::to_string(n) + "): every trajectory covered");
    for (size_t i = 0; i < demos.size(); ++i) {
      const std::string p = "demos[" + std::to_string(i) + "]";
      const json& d = demos[i];
      if (!d.is_object()) {
        Fail(p, d, "must be an object");
        continue;
      }
      if (Has(d, "index", p, json::value_t::number_integer) && d["index"] != static_cast<int64_t>(i))
        Fail(p + ".index", d["index"], "must be " + std::to_string(i) + " (each demonstration once, in file order)");
      int steps = -1;
      if (i < n) steps = ctx_.demo_steps[i];
      if (Has(d, "steps", p, json::value_t::number_integer) && steps >= 0 && d["steps"] != steps)
        Fail(p + ".steps", d["steps"], "must be the demonstration's length " + std::to_string(steps));
      if (!Has(d, "ranges", p, json::value_t::array) || steps < 0) continue;
      CheckRanges(d["ranges"], p + ".ranges", names, steps);
    }
  }

  void CheckRanges(const json& ranges, const std::string& p, const std::vector<std::string>& names, int steps) {
    if (ranges.size() != names.size()) {
      Fail(p, static_cast<int64_t>(ranges.size()),
           "must hold one range per skill (" + std::to_string(names.size()) + "): every demo has every skill");
      return;
    }
    std::vector<SkillRange> r(ranges.size());
    bool ok = true;
    for (size_t k = 0; k < ranges.size(); ++k) {
      const std::string q = p + "[" + std::to_string(k) + "]";
      const json& e = ranges[k];
      if (!e.is_object()) {
        Fail(q, e, "must be an object {skill, core, range}");
        ok = false;
        continue;
      }
      if (Has(e, "skill", q, json::value_t::string) && e["skill"] != names[k])
        Fail(q + ".skill", e["skill"], "must be \"" + names[k] + "\" (the skills' order)");
      bool have = Interval(e, "core", q, r[k].core_start, r[k].core_stop);
      have = Interval(e, "range", q, r[k].start, r[k].stop) && have;
      if (!have) {
        ok = false;
        continue;
      }
      const json core = {r[k].core_start, r[k].core_stop}, range = {r[k].start, r[k].stop};
      if (r[k].core_start >= r[k].core_stop) Fail(q + ".core", core, "must be non-empty (start < stop)");
      if (r[k].start < 0 || r[k].stop > steps)
        Fail(q + ".range", range, "must lie within [0, " + std::to_string(steps) + "] (the demonstration's steps)");
      if (r[k].start > r[k].core_start || r[k].stop < r[k].core_stop)
        Fail(q + ".range", range, "must contain the core " + core.dump());
    }
    if (!ok) return;
    if (r.front().core_start != 0)
      Fail(p + "[0].core", json{r[0].core_start, r[0].core_stop}, "must start at step 0: every step covered");
    if (r.back().core_stop != steps)
      Fail(p + "[" + std::to_string(r.size() - 1) + "].core", json{r.back().core_start, r.back().core_stop},
           "must end at the demonstration's last step " + std::to_string(steps) + ": every step covered");
    for (size_t k = 0; k + 1 < r.size(); ++k) {
      const std::string a = p + "[" + std::to_string(k) + "]", b = p + "[" + std::to_string(k + 1) + "]";
      const SkillRange &x = r[k], &y = r[k + 1];
      if (x.core_stop != y.core_start) {
        Fail(b + ".core", json{y.core_start, y.core_stop},
             "must start where " + a + ".core ends (" + std::to_string(x.core_stop) +
                 "): cores are ordered and tile the demonstration without gaps or overlap");
        continue;
      }
      const int h = y.core_start;
      const std::string between = " at the handoff at step " + std::to_string(h) + " from '" + names[k] + "' to '" +
                                  names[k + 1] + "'";
      if (x.stop <= h) Fail(a + ".range", json{x.start, x.stop}, "must extend past the core's end" + between + " (overlap)");
      if (y.start >= h) Fail(b + ".range", json{y.start, y.stop}, "must start before the core's start" + between + " (overlap)");
      if (x.stop >= y.core_stop)
        Fail(a + ".range", json{x.start, x.stop},
             "must end before the successor's core ends (" + std::to_string(y.core_stop) + "): an overlap may not swallow a whole neighbour");
      if (y.start <= x.core_start)
        Fail(b + ".range", json{y.start, y.stop},
             "must start after the predecessor's core starts (" + std::to_string(x.core_start) +
                 "): an overlap may not swallow a whole neighbour");
    }
  }

  const SubmissionContext& ctx_;
  std::set<std::string> predicates_, metrics_;
  std::vector<Violation> out_;
};

std::vector<SkillRange> RangesOf(const json& demo) {
  std::vector<SkillRange> r;
  for (const auto& e : demo["ranges"])
    r.push_back({e["core"][0], e["core"][1], e["range"][0], e["range"][1]});
  return r;
}

}  // namespace

std::string Violation::ToString() const { return field + " = " + value + ": " + rule; }

json Segmentation::ToJson() const {
  json skills_json = json::array();
  for (const auto& s : skills) {
    skills_json.push_back({{"name", s.name},
                           {"description", s.description},
                           {"grasped", s.grasped},
                           {"entry", CuesJson(s.entry)},
                           {"exit", CuesJson(s.exit)},
                           {"criterion", s.criterion},
                           {"criterion_steps", {s.criterion_steps.first, s.criterion_steps.second}},
                           {"handoff", s.handoff},
                           {"handoff_event", s.handoff_event}});
  }
  json demos_json = json::array();
  for (const auto& d : demos) {
    json ranges = json::array();
    for (size_t k = 0; k < d.ranges.size(); ++k) {
      const SkillRange& r = d.ranges[k];
      ranges.push_back({{"skill", k < skills.size() ? skills[k].name : ""},
                        {"core", {r.core_start, r.core_stop}},
                        {"range", {r.start, r.stop}}});
    }
    demos_json.push_back({{"index", d.index}, {"layout_id", d.layout_id}, {"steps", d.steps}, {"ranges", ranges}});
  }
  return {{"format", kSegmentationFormat}, {"version", kSegmentationVersion}, {"task", task},
          {"backend", backend},            {"demos_sha256", demos_sha256},   {"demos_created_by", demos_created_by},
          {"control_hz", control_hz},      {"settings", settings},           {"skills", skills_json},
          {"demos", demos_json}};
}

std::vector<Violation> CheckSegmentation(const json& submission, const SubmissionContext& context) {
  APPL_DEMAND(context.spec != nullptr);
  return Checker(context).Run(submission);
}

void RequireValidSegmentation(const json& submission, const SubmissionContext& context, const std::string& source) {
  const std::vector<Violation> v = CheckSegmentation(submission, context);
  if (v.empty()) return;
  std::ostringstream os;
  os << source << ": the segmentation breaks " << v.size() << (v.size() == 1 ? " rule" : " rules");
  for (const auto& x : v) os << "\n  " << x.ToString();
  throw Error(os.str());
}

json SummarizeSegmentation(const json& sub) {
  const json& skills = sub["skills"];
  const double hz = sub.value("control_hz", 0.0);
  const size_t k_count = skills.size();
  std::vector<std::vector<int>> core(k_count), supervised(k_count), shared(k_count);
  std::vector<std::vector<int>> handoff_shared(k_count > 0 ? k_count - 1 : 0);
  std::vector<json> shared_rows(handoff_shared.size(), json::array());
  for (const auto& d : sub["demos"]) {
    const std::vector<SkillRange> r = RangesOf(d);
    for (size_t k = 0; k < k_count; ++k) {
      core[k].push_back(r[k].core_stop - r[k].core_start);
      supervised[k].push_back(r[k].stop - r[k].start);
      shared[k].push_back((r[k].core_start - r[k].start) + (r[k].stop - r[k].core_stop));
      if (k + 1 < k_count) {
        handoff_shared[k].push_back(r[k].stop - r[k + 1].start);
        shared_rows[k].push_back({r[k + 1].start, r[k].stop});
      }
    }
  }
  auto stats = [](const std::vector<int>& v) {
    int64_t sum = 0;
    for (int x : v) sum += x;
    const double mean = v.empty() ? 0.0 : static_cast<double>(sum) / v.size();
    return json{{"total", sum},
                {"mean", std::round(mean * 10) / 10},
                {"min", v.empty() ? 0 : *std::min_element(v.begin(), v.end())},
                {"max", v.empty() ? 0 : *std::max_element(v.begin(), v.end())}};
  };
  json out_skills = json::array();
  for (size_t k = 0; k < k_count; ++k) {
    json c = stats(core[k]);
    c["mean_s"] = hz > 0 ? std::round(c["mean"].get<double>() / hz * 100) / 100 : 0.0;
    out_skills.push_back({{"name", skills[k]["name"]},
                          {"core_steps", c},
                          {"supervised_steps", stats(supervised[k])},
                          {"shared_steps", stats(shared[k])}});
  }
  json handoffs = json::array();
  for (size_t k = 0; k + 1 < k_count; ++k)
    handoffs.push_back({{"from", skills[k]["name"]},
                        {"to", skills[k + 1]["name"]},
                        {"shared_steps", stats(handoff_shared[k])},
                        {"shared", shared_rows[k]}});
  return {{"skills", out_skills}, {"handoffs", handoffs}};
}

std::string SummaryTable(const json& sub) {
  const json s = SummarizeSegmentation(sub);
  std::ostringstream os;
  os << sub["task"].get<std::string>() << ": " << s["skills"].size() << " skills over " << sub["demos"].size()
     << " demonstrations (steps at " << FormatDouble(sub.value("control_hz", 0.0)) << " Hz; mean [min, max] per demo)\n";
  char line[256];
  std::snprintf(line, sizeof line, "%-22s %-22s %7s %-24s %-22s\n", "skill", "core steps", "core s", "supervised steps",
                "shared steps");
  os << line;
  auto cell = [](const json& st) {
    return FormatFixed(st["mean"].get<double>(), 1) + " [" + std::to_string(st["min"].get<int>()) + ", " +
           std::to_string(st["max"].get<int>()) + "]";
  };
  for (const auto& k : s["skills"]) {
    std::snprintf(line, sizeof line, "%-22s %-22s %7s %-24s %-22s\n", k["name"].get<std::string>().c_str(),
                  cell(k["core_steps"]).c_str(), FormatFixed(k["core_steps"]["mean_s"].get<double>(), 2).c_str(),
                  (cell(k["supervised_steps"]) + " =" + std::to_string(k["supervised_steps"]["total"].get<int64_t>())).c_str(),
                  cell(k["shared_steps"]).c_str());
    os << line;
  }
  for (const auto& h : s["handoffs"])
    os << "handoff " << h["from"].get<std::string>() << " -> " << h["to"].get<std::string>() << ": "
       << cell(h["shared_steps"]) << " shared steps\n";
  return os.str();
}

void WriteSegmentation(const std::filesystem::path& path, json submission, const SubmissionContext& context) {
  RequireValidSegmentation(submission, context, path.string());
  submission["summary"] = SummarizeSegmentation(submission);
  WriteFileAtomic(path, submission.dump(2) + "\n");
}

std::string FileSha256(const std::filesystem::path& path) { return Sha256Hex(ReadFile(path)); }

}  // namespace appl::library
