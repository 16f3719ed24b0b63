// The on-disk policy package and its manifest.  One directory per trained policy:
//
//   manifest.json      written last (a package is complete when it exists): ids, recipe,
//                      seeds, data provenance, the prior's id and hash, and the SHA-256 of
//                      every other file below
//   prior.json         the prior program it was trained with (fitted gains filled in)
//   normalizer.json    input (phi), action-coordinate (z) and auxiliary-target normalizers
//   weights.pt         the final EMA weights
//   PRIOR.md           the generated description (inputs, frames, invariances, support)
//   SUPPORT.json       the training support of phi and the applicability thresholds
//   args.schema.json   JSON schema of the call arguments (none for single-skill policies)
//
// Loading verifies every hash; a package frozen with FreezePackage is read-only, and any
// modification is reported naming the file.
#pragma once

#include <filesystem>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "appl/core/schema.h"
#include "appl/policy/recipe.h"

namespace appl::policy {

inline constexpr const char* kPolicyFormat = "appl-policy";
inline constexpr int kPolicyFormatVersion = 2;

/// The files a complete package holds besides manifest.json, each hashed in the manifest.
const std::vector<std::string>& PackageFiles();

/// Everything manifest.json records.
struct Manifest {
  std::string task;
  std::string network_kind = "prior";
  ObservationSchema schema;         ///< observations
  ObservationSchema action_schema;  ///< native actions
  int obs_dim = 0;
  int action_dim = 0;
  int64_t parameters = 0;           ///< whole network (U-Net + encoders + heads)
  int64_t unet_parameters = 0;
  int64_t macs_per_sample = 0;      ///< one denoiser forward at the recipe's horizon
  std::string prior_id;
  std::string prior_sha256;         ///< of prior.json's canonical JSON
  int input_dim = 0;                ///< length of phi
  int cond_dim = 0;                 ///< width of the U-Net's global condition
  Recipe recipe;
  std::string data_source;
  std::string data_sha256;
  std::vector<int> demo_indices;
  int64_t data_steps = 0;
  int updates = 0;
  double final_loss = 0;
  double train_seconds = 0;
  int train_threads = 0;
  std::map<std::string, std::string> files;  ///< file name -> SHA-256
  bool frozen = false;
  std::string created_by;

  nlohmann::json ToJson() const;
  static Manifest FromJson(const nlohmann::json& j, const std::string& where);
};

/// Reads DIR/manifest.json; throws appl::Error when DIR is not a complete policy package.
Manifest ReadManifest(const std::filesystem::path& dir);

/// Checks every file's hash against the manifest; throws appl::Error naming the first
/// file that is missing or differs.
void VerifyPackage(const std::filesystem::path& dir, const Manifest& m);

/// Marks a package frozen (manifest "frozen": true) and removes write permission from its
/// files and directory.  Verifies it first.  Freezing a frozen package is a no-op.
void FreezePackage(const std::filesystem::path& dir);

}  // namespace appl::policy
