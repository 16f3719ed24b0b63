#include "appl/library/library.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"
#include "appl/core/log.h"
#include "appl/core/strings.h"
#include "appl/library/prior_design.h"
#include "appl/library/segmentation.h"
#include "appl/library/segmenter.h"
#include "appl/library/skill_data.h"
#include "appl/library/verify.h"
#include "appl/policy/package.h"
#include "appl/policy/trainer.h"

namespace appl::library {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The interface files written beside a package's own (PRIOR.md, SUPPORT.json and
// args.schema.json come from the trainer).
const std::vector<std::string>& InterfaceFiles() {
  static const std::vector<std::string> files = {"HANDOFF.json", "VERIFICATION.json", "USAGE.md"};
  return files;
}

std::vector<std::string> PolicyFiles() {
  std::vector<std::string> files = {"manifest.json"};
  for (const auto& f : policy::PackageFiles()) files.push_back(f);
  for (const auto& f : InterfaceFiles()) files.push_back(f);
  return files;
}

// Writes `text` to `path` unless it already holds exactly that (a frozen package's
// interface files are then left alone); throws when a frozen file would change.
void WriteIfChanged(const fs::path& path, const std::string& text, bool frozen) {
  std::error_code ec;
  if (fs::exists(path, ec) && ReadFile(path) == text) return;
  APPL_CHECK(!frozen, "'", path.string(), "' belongs to a frozen policy and would change; build the library into a new directory");
  WriteFileAtomic(path, text);
}

// h: what the segmentation says about the skill's entry, exit and handoff.
json HandoffDoc(const json& seg, int k) {
  const json& s = seg.at("skills").at(k);
  const json& skills = seg.at("skills");
  return {{"format", "appl-handoff"},
          {"version", 1},
          {"task", seg.at("task")},
          {"skill", s.at("name")},
          {"description", s.at("description")},
          {"grasped", s.value("grasped", "")},
          {"predecessor", k > 0 ? skills.at(k - 1).at("name") : json()},
          {"successor", k + 1 < static_cast<int>(skills.size()) ? skills.at(k + 1).at("name") : json()},
          {"entry", s.at("entry")},
          {"exit", s.at("exit")},
          {"criterion", s.at("criterion")},
          {"criterion_steps", s.value("criterion_steps", json::array({0, 0}))},
          {"handoff", s.at("handoff")},
          {"handoff_event", s.value("handoff_event", "")}};
}

std::string List(const json& names) {
  std::vector<std::string> v;
  for (const auto& n : names) v.push_back(n.get<std::string>());
  return v.empty() ? std::string("(none)") : Join(v, ", ");
}

// The usage note: the facts the interface records, then what they suggest to a composer.
std::string UsageNote(const std::string& name, const json& handoff, const Verification& v,
                      const policy::Manifest& m) {
  std::ostringstream os;
  const int max_steps = handoff.at("criterion_steps").at(1).get<int>();
  os << "# " << name << "\n\n"
     << "Skill `" << handoff.at("skill").get<std::string>() << "` of " << handoff.at("task").get<std::string>()
     << ": " << handoff.at("description").get<std::string>() << "\n\n"
     << "## Facts\n\n"
     << "- Trained with prior `" << m.prior_id << "` on " << m.demo_indices.size() << " demonstration segments ("
     << m.data_steps << " rows), recipe `" << m.recipe.name << "`, " << m.updates << " updates.\n"
     << "- At entry in every demonstration: " << List(handoff.at("entry").at("holds")) << " held; "
     << List(handoff.at("entry").at("varies")) << " varied.\n"
     << "- Exit criterion: " << List(handoff.at("criterion")) << ", reached "
     << handoff.at("criterion_steps").at(0).get<int>() << "-" << max_steps
     << " steps after the skill's start in the demonstrations.\n"
     << "- Handoff: " << handoff.at("handoff").get<std::string>() << "\n"
     << "- Verification from the demonstrated entry states: " << v.passed() << "/" << v.runs.size() << " passed";
  if (v.transient() > 0) os << ", " << v.transient() << " transient (held, then lost)";
  if (v.errors() > 0) os << ", " << v.errors() << " stopped by an error";
  os << ".\n\n## Advice (inferred from the facts)\n\n"
     << "- Call it when " << List(handoff.at("entry").at("holds")) << " hold.\n"
     << "- Stop it when every criterion predicate holds (" << List(handoff.at("criterion"))
     << "), with a duration of about " << static_cast<int>(std::ceil(1.5 * max_steps)) << " steps.\n";
  const double rate = v.runs.empty() ? 0.0 : static_cast<double>(v.passed()) / v.runs.size();
  if (rate >= 0.75)
    os << "- It completed the skill from most demonstrated entries; trust it near them.\n";
  else if (rate > 0)
    os << "- It completed the skill from some demonstrated entries only; prefer another policy of this skill, or "
          "check the criterion after the call and retry.\n";
  else
    os << "- It never completed the skill from a demonstrated entry; do not rely on it.\n";
  return os.str();
}

}  // namespace

std::string PackageIdentity(const policy::Manifest& m) { return Sha256Hex(json(m.files).dump()); }

std::string PackageIdentity(const fs::path& dir) { return PackageIdentity(policy::ReadManifest(dir)); }

namespace {

std::string PolicyName(const std::string& skill, const std::string& prior) { return skill + "." + prior; }

void Step(const LibraryBuildOptions& o, const std::string& line) {
  if (o.progress) LogInfo(line);
}

}  // namespace

LibraryBuildSummary BuildLibrary(const LibraryBuildOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  APPL_CHECK(!o.out.empty(), "library build: the output directory is empty");
  APPL_CHECK(!o.priors.empty(), "library build: no priors to train");
  for (const auto& p : o.priors)
    APPL_CHECK(p == "B0" || p == "designed", "library build: prior '", p,
               "' is unknown (known: B0, the plain state history; designed, the embedded designer's A1-A3 per skill)");
  policy::Recipe recipe = policy::Recipe::Preset(o.preset);
  for (const auto& ov : o.recipe_overrides) recipe.Override(ov);
  const data::DemoReader reader(o.demos);
  APPL_CHECK(reader.long_horizon(), "library build: '", o.demos.string(), "' holds ", reader.info().suite,
             " demonstrations of '", reader.info().task, "'; a library is built from long-horizon demonstrations");
  APPL_CHECK(reader.info().task == o.task, "library build: '", o.demos.string(), "' holds demonstrations of '",
             reader.info().task, "', not of '", o.task, "'");
  const std::string demos_sha = FileSha256(o.demos);
  const json inputs = {{"demos_sha256", demos_sha},       {"recipe", recipe.ToJson()},
                       {"priors", o.priors},              {"engine", policy::kEngineVersion},
                       {"catalogue_version", kCatalogueVersion}, {"segmenter", SegmenterOptions().ToJson()},
                       {"prior_designer", kPriorDesignerVersion}};
  const std::string inputs_sha = Sha256Hex(inputs.dump());
  policy::ConfigureTorch(o.threads);  // verification runs the policies too

  LibraryBuildSummary summary;
  const fs::path catalogue_path = o.out / "catalogue.json";
  std::error_code ec;
  if (fs::exists(catalogue_path, ec)) {
    const json old = json::parse(ReadFile(catalogue_path));
    if (old.value("inputs_sha256", "") == inputs_sha) {
      const Library lib = LoadLibrary(o.out);  // checks every hash
      summary.policies = static_cast<int>(lib.policies.size());
      summary.up_to_date = true;
      Step(o, "library " + o.out.string() + " is up to date (" + std::to_string(summary.policies) + " policies)");
      return summary;
    }
    throw Error("library build: '" + o.out.string() +
                "' holds a frozen library built from other inputs (demonstrations, recipe, priors or engine); "
                "build into a new directory");
  }
  fs::create_directories(o.out / "policies");

  // 1. Segmentation (reused when it is a valid submission for this file).
  const fs::path seg_path = o.out / "segmentation.json";
  const SubmissionContext context = ContextOfDemoFile(o.demos.string());
  json seg;
  if (fs::exists(seg_path, ec)) {
    seg = ReadSegmentationFile(seg_path);
    RequireValidSegmentation(seg, context, seg_path.string());
    Step(o, "segmentation: reusing " + seg_path.string());
  } else {
    Step(o, "segmentation: segmenting " + o.demos.string() + " (embedded backend)");
    seg = SegmentToDirectory(o.demos.string(), o.task, SegmenterOptions(), o.out);
  }

  // 2. Per skill and prior: train, write the interface, verify, freeze.
  const json& skills = seg.at("skills");
  const bool designed = std::find(o.priors.begin(), o.priors.end(), "designed") != o.priors.end();
  const int per_skill = static_cast<int>(o.priors.size()) + (designed ? 2 : 0);  // "designed" is A1-A3
  const int total = static_cast<int>(skills.size()) * per_skill;
  json catalogue_skills = json::array();
  int done = 0;
  // Wall time of the policies trained in this call (training and verification), for the ETA.
  double work_seconds = 0;
  int worked = 0;
  for (int k = 0; k < static_cast<int>(skills.size()); ++k) {
    const std::string skill = skills[k].at("name");
    json skill_policies = json::array();
    SkillDataOptions sd;
    sd.context_rows = recipe.n_obs_steps - 1;
    const policy::TrainingSet set = SkillTrainingSet(reader, seg, skill, sd);  // one per skill, every prior's
    // The skill's priors: B0, and the designer's programs (each passed the interface check).
    struct Candidate {
      std::string id, family, rationale;
      prior::Program program;
    };
    std::vector<Candidate> candidates;
    for (const std::string& p : o.priors) {
      if (p == "B0") {
        candidates.push_back({"B0", "state-history", "the plain state history, native actions (the baseline)",
                              policy::StateHistoryPrior(set, recipe.n_obs_steps)});
        continue;
      }
      Step(o, "prior design: " + skill + " (embedded designer)");
      for (auto& d : DesignSkillPriors(o.task, skills[k], set, recipe))
        candidates.push_back({d.id, d.family, d.rationale,
                              prior::Program::Compile(d.program, set.schema, set.action_schema, d.id)});
    }
    for (const Candidate& cand : candidates) {
      const std::string& prior = cand.id;
      const std::string name = PolicyName(skill, prior);
      const fs::path dir = o.out / "policies" / name;
      ++done;
      const prior::Program& program = cand.program;
      const auto t_policy = std::chrono::steady_clock::now();
      bool reuse = false;
      if (fs::exists(dir / "manifest.json", ec)) {
        const policy::Manifest m = policy::ReadManifest(dir);
        reuse = m.data_sha256 == set.data_sha256 && m.recipe.ToJson() == recipe.ToJson() && m.prior_id == program.id();
        APPL_CHECK(reuse || !m.frozen, "library build: '", dir.string(),
                   "' holds a frozen policy trained on other data or with another recipe");
      }
      if (!reuse) {
        std::string eta;
        if (worked > 0)
          eta = ", eta " + std::to_string(static_cast<int>(work_seconds / worked * (total - done + 1))) + " s";
        Step(o, "[" + std::to_string(done) + "/" + std::to_string(total) + "] training " + name + " on " +
                    std::to_string(set.episodes.size()) + " segments (" + std::to_string(set.total_steps()) +
                    " rows), recipe " + recipe.name + eta);
        policy::TrainOptions to;
        to.out_dir = dir;
        to.threads = o.threads;
        to.force = fs::exists(dir / "manifest.json", ec);
        to.progress = o.progress;
        to.created_by = o.created_by.empty() ? "appl library build" : o.created_by;
        policy::Train(set, program, recipe, to);
        ++summary.trained;
      } else {
        Step(o, "[" + std::to_string(done) + "/" + std::to_string(total) + "] " + name + ": reusing the trained package");
      }
      const policy::Manifest m = policy::ReadManifest(dir);
      const bool frozen = m.frozen;
      const json handoff = HandoffDoc(seg, k);
      WriteIfChanged(dir / "HANDOFF.json", handoff.dump(1) + "\n", frozen);

      // Verification, reused when it verified this very package.
      const std::string package_sha = PackageIdentity(m);
      Verification v;
      bool have = false;
      if (fs::exists(dir / "VERIFICATION.json", ec)) {
        const json old = json::parse(ReadFile(dir / "VERIFICATION.json"));
        have = old.value("package_sha256", "") == package_sha;
        if (have) v = VerificationFromJson(old);
      }
      if (!have) {
        APPL_CHECK(!frozen, "library build: '", dir.string(), "' is frozen but its verification does not match it");
        Step(o, "  verifying " + name + " from " + std::to_string(seg.at("demos").size()) + " demonstrated entry states");
        const auto callable = exec::LoadPackagePolicy(dir, name, 0);
        VerifyOptions vo;
        std::optional<ProgressBar> bar;
        if (o.progress) vo.progress = &bar.emplace("verify " + name, static_cast<int64_t>(seg.at("demos").size()));
        // The arguments the policy was trained with (its program's bindings of the skill's roles).
        v = VerifySkill(reader, seg, skill, *callable, program.TrainingArgs(SkillRoles(seg, k)), vo);
        if (bar) bar->Finish();
        v.package_sha256 = package_sha;
        WriteVerification(dir / "VERIFICATION.json", v);
        ++summary.verified;
      }
      Step(o, "  " + name + ": " + std::to_string(v.passed()) + "/" + std::to_string(v.runs.size()) +
                  " passed verification" +
                  (v.transient() > 0 ? " (" + std::to_string(v.transient()) + " transient)" : ""));
      WriteIfChanged(dir / "USAGE.md", UsageNote(name, handoff, v, m), frozen);
      policy::FreezePackage(dir);

      json files = json::object();
      for (const auto& f : PolicyFiles()) files[f] = FileSha256(dir / f);
      skill_policies.push_back({{"name", name},
                                {"prior", prior},
                                {"prior_id", m.prior_id},
                                {"family", cand.family},
                                {"rationale", cand.rationale},
                                {"dir", (fs::path("policies") / name).string()},
                                {"parameters", m.parameters},
                                {"train_seconds", m.train_seconds},
                                {"verification",
                                 {{"runs", v.runs.size()}, {"passed", v.passed()}, {"transient", v.transient()}}},
                                {"files", files}});
      ++summary.policies;
      if (!reuse) {
        work_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_policy).count();
        ++worked;
      }
    }
    catalogue_skills.push_back({{"name", skill},
                                {"description", skills[k].at("description")},
                                {"criterion", skills[k].at("criterion")},
                                {"handoff", skills[k].at("handoff")},
                                {"policies", skill_policies}});
  }

  // 3. The catalogue, last: its presence marks a finished, frozen library.
  const json catalogue = {{"format", kCatalogueFormat},
                          {"version", kCatalogueVersion},
                          {"task", o.task},
                          {"backend", "embedded"},
                          {"demos_sha256", demos_sha},
                          {"segmentation_sha256", FileSha256(seg_path)},
                          {"inputs", inputs},
                          {"inputs_sha256", inputs_sha},
                          {"created_by", o.created_by},
                          {"frozen", true},
                          {"skills", catalogue_skills}};
  WriteFileAtomic(catalogue_path, catalogue.dump(1) + "\n");
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Step(o, "library " + o.out.string() + ": " + std::to_string(summary.policies) + " policies, frozen (" +
              FormatFixed(summary.seconds, 0) + " s)");
  return summary;
}

Library LoadLibrary(const fs::path& dir) {
  const fs::path path = dir / "catalogue.json";
  std::error_code ec;
  APPL_CHECK(fs::exists(path, ec), "'", dir.string(),
             "' holds no finished skill library (no catalogue.json; appl library build writes it last)");
  Library lib;
  lib.dir = dir;
  try {
    lib.catalogue = json::parse(ReadFile(path));
  } catch (const json::parse_error& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  const json& c = lib.catalogue;
  APPL_CHECK(c.value("format", "") == kCatalogueFormat, "'", path.string(), "': format = '", c.value("format", ""),
             "': must be '", kCatalogueFormat, "'");
  APPL_CHECK(c.value("version", 0) == kCatalogueVersion, "'", path.string(), "': version = ", c.value("version", 0),
             ": must be ", kCatalogueVersion, " (the version this build reads)");
  const std::string seg_sha = FileSha256(dir / "segmentation.json");
  APPL_CHECK(seg_sha == c.at("segmentation_sha256").get<std::string>(), "'", (dir / "segmentation.json").string(),
             "' differs from the catalogue (SHA-256 ", seg_sha, ", catalogue ",
             c.at("segmentation_sha256").get<std::string>(), "): the library was modified after it was frozen");
  for (const auto& s : c.at("skills")) {
    for (const auto& p : s.at("policies")) {
      LibraryPolicy lp;
      lp.name = p.at("name");
      lp.skill = s.at("name");
      lp.prior = p.at("prior");
      lp.dir = dir / p.at("dir").get<std::string>();
      for (const auto& [file, sha] : p.at("files").items()) {
        const fs::path f = lp.dir / file;
        APPL_CHECK(fs::exists(f, ec), "library '", dir.string(), "': '", f.string(), "' is missing");
        const std::string actual = FileSha256(f);
        APPL_CHECK(actual == sha.get<std::string>(), "library '", dir.string(), "': '", f.string(),
                   "' differs from the catalogue (SHA-256 ", actual, ", catalogue ", sha.get<std::string>(),
                   "): the library was modified after it was frozen");
      }
      const json& v = p.at("verification");
      lp.verified_runs = v.at("runs");
      lp.verified_passed = v.at("passed");
      lp.verified_transient = v.at("transient");
      lib.policies.push_back(std::move(lp));
    }
  }
  return lib;
}

exec::PolicySet Library::Callables(uint64_t seed) const {
  exec::PolicySet set;
  for (const auto& p : policies) set.Add(exec::LoadPackagePolicy(p.dir, p.name, seed));
  return set;
}

std::string Library::Table() const {
  std::ostringstream os;
  os << catalogue.value("task", "") << ": " << catalogue.at("skills").size() << " skills, " << policies.size()
     << " policies (" << dir.string() << ")\n";
  char line[200];
  std::snprintf(line, sizeof line, "  %-24s %-32s %-12s %s\n", "skill", "policy", "verified", "criterion");
  os << line;
  for (const auto& s : catalogue.at("skills")) {
    for (const auto& p : s.at("policies")) {
      const json& v = p.at("verification");
      std::string verified = std::to_string(v.at("passed").get<int>()) + "/" + std::to_string(v.at("runs").get<int>());
      if (v.at("transient").get<int>() > 0) verified += " (" + std::to_string(v.at("transient").get<int>()) + "t)";
      std::snprintf(line, sizeof line, "  %-24s %-32s %-12s %s\n", s.at("name").get<std::string>().c_str(),
                    p.at("name").get<std::string>().c_str(), verified.c_str(), List(s.at("criterion")).c_str());
      os << line;
    }
  }
  return os.str();
}

}  // namespace appl::library
