// The skill library of one long-horizon task (issue 14, items 7 and 9): a directory with
//
//   segmentation.json, events.json   the segmentation session's submission (checked)
//   policies/<skill>.<prior>/        one trained policy package per skill and prior, with
//                                    the interface I = (d, h, s, v) and its usage note:
//                                    PRIOR.md (d), HANDOFF.json (h), SUPPORT.json (s),
//                                    VERIFICATION.json (v), USAGE.md, args.schema.json
//   catalogue.json                   written last: every policy with its skill, prior,
//                                    verification summary and the SHA-256 of each file,
//                                    and the hash of the build's inputs
//
// BuildLibrary runs the construction steps in order and keeps every finished one: a
// rerun reuses the segmentation, each trained package and each verification whose inputs
// are unchanged, and finishes what an interrupted build left (the trainer resumes from its
// checkpoint).  At the end every package is frozen and the catalogue written; LoadLibrary
// refuses a library any file of which differs from its catalogue.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/exec/policy.h"

namespace appl::library {

inline constexpr const char* kCatalogueFormat = "appl-library";
inline constexpr int kCatalogueVersion = 1;

struct LibraryBuildOptions {
  std::string task;
  std::filesystem::path demos;  ///< the task's demonstration file (appl demos)
  std::filesystem::path out;    ///< the library directory
  /// Recipe preset of every policy, and "key=value" overrides (Recipe::Override).
  std::string preset = "exp2-cpu";
  std::vector<std::string> recipe_overrides;
  /// The priors trained per skill: "B0" (the plain state history) and "designed" (the
  /// embedded designer's A1-A3, prior_design.h).
  std::vector<std::string> priors = {"B0", "designed"};
  int threads = 1;        ///< LibTorch intra-op threads for training and verification
  bool progress = true;   ///< progress bars and step lines on stderr
  std::string created_by;
};

struct LibraryBuildSummary {
  int policies = 0;
  int trained = 0;   ///< trained (or resumed) in this call
  int verified = 0;  ///< verification run in this call
  double seconds = 0;
  bool up_to_date = false;  ///< the catalogue already matched the inputs: nothing was done
};

/// Builds (or completes) the library.  Throws appl::Error for bad options, a demonstration
/// file of another task, or a frozen library built from other inputs.
LibraryBuildSummary BuildLibrary(const LibraryBuildOptions& options);

/// One policy of a loaded library.
struct LibraryPolicy {
  std::string name;   ///< "<skill>.<prior>", the name a composer calls it by
  std::string skill;
  std::string prior;
  std::filesystem::path dir;
  int verified_passed = 0, verified_runs = 0, verified_transient = 0;
};

struct Library {
  std::filesystem::path dir;
  nlohmann::json catalogue;
  std::vector<LibraryPolicy> policies;

  /// The policies as callables (exec::LoadPackagePolicy) under their names, each with
  /// sampling seed `seed`.
  exec::PolicySet Callables(uint64_t seed = 0) const;
  /// Skills, their policies and verification, as a fixed-width table.
  std::string Table() const;
};

/// The identity of a trained package: the SHA-256 of its manifest's file hashes (weights,
/// prior, normalizers, interface texts), which freezing does not change.  A verification
/// records it (Verification::package_sha256) and is reused only for that package.
std::string PackageIdentity(const policy::Manifest& manifest);
std::string PackageIdentity(const std::filesystem::path& dir);  ///< of DIR/manifest.json

/// Reads DIR/catalogue.json and checks every file it lists against its SHA-256; throws
/// appl::Error naming the file when one is missing or differs, or when DIR holds no
/// finished library.
Library LoadLibrary(const std::filesystem::path& dir);

}  // namespace appl::library
