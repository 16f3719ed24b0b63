// The interface check of a prior program on its training data (appl prior check): builds
// the inputs on every demonstration window and reports whether the program can be trained
// and acted through.  It runs no rollout and no optimizer update.
//
//   finite       every input, gate, action coordinate and auxiliary target is finite
//   round trip   decode(encode(a)) = a for every demonstrated action, at every (chunk,
//                step) pair a training window uses: max |a' - a| / max(1, |a|) < 1e-5
//   causality    inputs, gates and action coordinates at row t do not change when the
//                rows after t are replaced (checked on a sample of rows)
//   gradient     one loss evaluation (denoising + auxiliary) gives a non-zero gradient
//                to every learned module (U-Net, each encoder, each head)
//   budget       network parameters <= 3 x those of B0 for the same data and recipe
//   augmentation every augmentation leaves the action coordinates and auxiliary targets
//                unchanged on the data (and is reported when it changes no input)
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/policy/dataset.h"
#include "appl/policy/recipe.h"
#include "appl/prior/program.h"

namespace appl::policy {

struct InterfaceReport {
  struct Item {
    std::string name;    ///< "finite", "round-trip", "causality", "gradient:<module>", ...
    bool ok = false;
    std::string detail;  ///< the measured value or the first offending place
  };
  std::string program_id, program_sha256;
  int input_dim = 0, cond_dim = 0, action_dim = 0;
  int64_t states = 0, windows = 0;
  double roundtrip_error = 0;      ///< max relative error over every checked action
  int64_t parameters = 0, budget = 0;
  std::vector<Item> items;
  std::vector<std::string> notes;  ///< observations that are not failures

  bool ok() const;
  nlohmann::json ToJson() const;
  /// A readable table, one line per item.
  std::string ToTable() const;
};

/// Runs every check.  `program` is compiled against the data's schemas; gains marked
/// "fit" are fitted on `data` first (as training would).
InterfaceReport CheckInterface(const prior::Program& program, const TrainingSet& data, const Recipe& recipe);

}  // namespace appl::policy
