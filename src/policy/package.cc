#include "appl/policy/package.h"

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"

namespace appl::policy {

nlohmann::json Manifest::ToJson() const {
  return {{"format", kPolicyFormat},
          {"version", kPolicyFormatVersion},
          {"task", task},
          {"network_kind", network_kind},
          {"schema", schema.ToJson()},
          {"obs_dim", obs_dim},
          {"action_dim", action_dim},
          {"parameters", parameters},
          {"macs_per_sample", macs_per_sample},
          {"recipe", recipe.ToJson()},
          {"data", {{"source", data_source}, {"sha256", data_sha256}, {"demo_indices", demo_indices},
                    {"steps", data_steps}}},
          {"training", {{"updates", updates}, {"final_loss", final_loss}, {"seconds", train_seconds},
                        {"threads", train_threads}}},
          {"weights_sha256", weights_sha256},
          {"created_by", created_by}};
}

Manifest Manifest::FromJson(const nlohmann::json& j, const std::string& where) {
  APPL_CHECK(j.is_object() && j.value("format", std::string()) == kPolicyFormat, where,
             ": not an APPL policy manifest (format is not '", kPolicyFormat, "')");
  APPL_CHECK(j.value("version", 0) == kPolicyFormatVersion, where, ": policy format version ",
             j.value("version", 0), " is not supported (this build reads ", kPolicyFormatVersion, ")");
  Manifest m;
  try {
    m.task = j.at("task").get<std::string>();
    m.network_kind = j.at("network_kind").get<std::string>();
    m.schema = ObservationSchema::FromJson(j.at("schema"));
    m.obs_dim = j.at("obs_dim").get<int>();
    m.action_dim = j.at("action_dim").get<int>();
    m.parameters = j.at("parameters").get<int64_t>();
    m.macs_per_sample = j.at("macs_per_sample").get<int64_t>();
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
    m.weights_sha256 = j.at("weights_sha256").get<std::string>();
    m.created_by = j.value("created_by", std::string());
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": " + e.what());
  }
  APPL_CHECK(m.obs_dim == m.schema.dim(), where, ": obs_dim ", m.obs_dim,
             " differs from the schema's dimension ", m.schema.dim());
  return m;
}

Manifest ReadManifest(const std::filesystem::path& dir) {
  const auto path = dir / "manifest.json";
  APPL_CHECK(std::filesystem::exists(path), "'", dir.string(),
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

}  // namespace appl::policy
