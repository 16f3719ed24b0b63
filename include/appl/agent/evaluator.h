// What a design session needs from the outer runner to give development feedback: an
// Evaluator that trains a model from a prior program on D_N and evaluates it on the
// task's development states.  Training and rollouts live behind this interface (the
// Exp. 1 protocol provides them); the session only ever asks for development results,
// so test results cannot reach a designer through it.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "appl/agent/selection.h"

namespace appl::agent {

/// One model to train and evaluate: a baseline (B0, B1) or a submitted candidate.
struct ModelRequest {
  std::string id;              ///< "B0", "B1", "A1" .. "A4"
  std::string task;
  int n = 0;                   ///< demonstrations: the first n of the session's file
  nlohmann::json program;      ///< the prior program (as frozen)
  std::string program_sha256;  ///< SHA-256 of the frozen prior.json bytes
};

/// Development outcome of one model.
struct DevResult {
  std::map<std::string, CellOutcome> cells;  ///< every cell of the dev split: "LL" .. "EHH"
  double latency_ms = 0;                      ///< inference latency of one policy call
  int64_t parameters = 0;                     ///< learned parameters of the complete system
};

class Evaluator {
 public:
  virtual ~Evaluator() = default;
  /// Trains (or finds the cached model) and evaluates on the development split.  May
  /// throw appl::Error; the session then reports the failure to the designer.
  virtual DevResult EvaluateDev(const ModelRequest& model) = 0;
};

}  // namespace appl::agent
