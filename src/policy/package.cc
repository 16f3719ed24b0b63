#include "appl/policy/package.h"

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"

namespace appl::policy {
namespace fs = std::filesystem;

const std::vector<std::string>& PackageFiles() {
  static const std::vector<std::string> files = {"prior.json", "normalizer.json", "weights.pt",
                                                 "PRIOR.md",   "SUPPORT.json",    "args.schema.json"};
  return files;
}

nlohmann::json Manifest::ToJson() const {
  return {{"format", kPolicyFormat},
          {"version", kPolicyFormatVersion},
          {"task", task},
          {"network_kind", network_kind},
          {"schema", schema.ToJson()},
          {"action_schema", action_schema.ToJson()},
          {"obs_dim", obs_dim},
          {"action_dim", action_dim},
          {"parameters", parameters},
          {"unet_parameters", unet_parameters},
          {"macs_per_sample", macs_per_sample},
          {"prior", {{"id", prior_id}, {"sha256", prior_sha256}, {"input_dim", input_dim}, {"cond_dim", cond_dim}}},
          {"recipe", recipe.ToJson()},
          {"data", {{"source", data_source}, {"sha256", data_sha256}, {"demo_indices", demo_indices},
                    {"steps", data_steps}}},
          {"training", {{"updates", updates}, {"final_loss", final_loss}, {"seconds", train_seconds},
                        {"threads", train_threads}}},
          {"files", files},
          {"frozen", frozen},
          {"created_by", created_by}};
}

Manifest Manifest::FromJson(const nlohmann::json& j, const std::string& where) {
  APPL_CHECK(j.is_object() && j.value("format", std::string()) == kPolicyFormat, where,
             ": not an APPL policy manifest (format is not '", kPolicyFormat, "')");
  APPL_CHECK(j.value("version", 0) == kPolicyFormatVersion, where, ": policy format version ",
             j.value("version", 0), " is not supported (this build reads ", kPolicyFormatVersion,
             "; retrain the policy with appl train)");
  Manifest m;
  try {
    m.task = j.at("task").get<std::string>();
    m.network_kind = j.at("network_kind").get<std::string>();
    m.schema = ObservationSchema::FromJson(j.at("schema"));
    m.action_schema = ObservationSchema::FromJson(j.at("action_schema"));
    m.obs_dim = j.at("obs_dim").get<int>();
    m.action_dim = j.at("action_dim").get<int>();
    m.parameters = j.at("parameters").get<int64_t>();
    m.unet_parameters = j.at("unet_parameters").get<int64_t>();
    m.macs_per_sample = j.at("macs_per_sample").get<int64_t>();
    const auto& p = j.at("prior");
    m.prior_id = p.at("id").get<std::string>();
    m.prior_sha256 = p.at("sha256").get<std::string>();
    m.input_dim = p.at("input_dim").get<int>();
    m.cond_dim = p.at("cond_dim").get<int>();
    m.recipe = Recipe::FromJson(j.at("recipe"));
    const auto& d = j.at("data");
    m.data_source = d.at("source").get<std::string>();
    m.data_sha256 = d.at("sha256").get<std::string>();
    m.demo_indices = d.at("demo_indices").get<std::vector<int>>();
    m.data_steps = d.at("steps").get<int64_t>();
    const auto& t = j.at("training");
    m.updates = t.at("updates").get<int>();
    m.final_loss = t.at("final_loss").get<double>();
    m.train_seconds = t.at("seconds").get<double>();
    m.train_threads = t.at("threads").get<int>();
    m.files = j.at("files").get<std::map<std::string, std::string>>();
    m.frozen = j.value("frozen", false);
    m.created_by = j.value("created_by", std::string());
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": " + e.what());
  }
  APPL_CHECK(m.obs_dim == m.schema.dim(), where, ": obs_dim ", m.obs_dim,
             " differs from the schema's dimension ", m.schema.dim());
  APPL_CHECK(m.action_dim == m.action_schema.dim(), where, ": action_dim ", m.action_dim,
             " differs from the action schema's dimension ", m.action_schema.dim());
  for (const auto& f : PackageFiles())
    APPL_CHECK(m.files.count(f), where, ": files lists no hash for '", f, "'");
  return m;
}

Manifest ReadManifest(const fs::path& dir) {
  const auto path = dir / "manifest.json";
  APPL_CHECK(fs::exists(path), "'", dir.string(),
             "' is not a complete policy package (no manifest.json; an unfinished training run "
             "resumes with appl train --out ", dir.string(), ")");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  return Manifest::FromJson(j, path.string());
}

void VerifyPackage(const fs::path& dir, const Manifest& m) {
  for (const auto& [name, sha] : m.files) {
    const fs::path f = dir / name;
    APPL_CHECK(fs::exists(f), "'", dir.string(), "': ", name, " is missing");
    APPL_CHECK(Sha256Hex(ReadFile(f)) == sha, "'", f.string(), "' does not match its SHA-256 in manifest.json (",
               m.frozen ? "the package is frozen: it was tampered with" : "modified or corrupt", ")");
  }
}

void FreezePackage(const fs::path& dir) {
  Manifest m = ReadManifest(dir);
  VerifyPackage(dir, m);
  if (m.frozen) return;
  m.frozen = true;
  WriteFileAtomic(dir / "manifest.json", m.ToJson().dump(2) + "\n");
  const auto read_only = fs::perms::owner_write | fs::perms::group_write | fs::perms::others_write;
  std::error_code ec;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    fs::permissions(entry.path(), read_only, fs::perm_options::remove, ec);
  }
  fs::permissions(dir, read_only, fs::perm_options::remove, ec);
}

}  // namespace appl::policy
