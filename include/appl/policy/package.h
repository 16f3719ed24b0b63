// The on-disk policy package (see trainer.h for the files) and its manifest.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "appl/core/schema.h"
#include "appl/policy/recipe.h"

namespace appl::policy {

inline constexpr const char* kPolicyFormat = "appl-policy";
inline constexpr int kPolicyFormatVersion = 1;

/// Everything manifest.json records.
struct Manifest {
  std::string task;
  std::string network_kind = "state-history";
  ObservationSchema schema;
  int obs_dim = 0;
  int action_dim = 0;
  int64_t parameters = 0;
  int64_t macs_per_sample = 0;  ///< one denoiser forward at the recipe's horizon
  Recipe recipe;
  std::string data_source;
  std::string data_sha256;
  std::vector<int> demo_indices;
  int64_t data_steps = 0;
  int updates = 0;
  double final_loss = 0;
  double train_seconds = 0;
  int train_threads = 0;
  std::string weights_sha256;
  std::string created_by;

  nlohmann::json ToJson() const;
  static Manifest FromJson(const nlohmann::json& j, const std::string& where);
};

/// Reads DIR/manifest.json; throws appl::Error when DIR is not a complete policy package.
Manifest ReadManifest(const std::filesystem::path& dir);

}  // namespace appl::policy
