// The machine a measured result was computed on.  Training and rollouts are bitwise
// repeatable only on the same CPU family with the same library builds and thread count:
// LibTorch (ATen) and oneDNN pick their kernels per CPU at run time, and another kernel
// rounds differently (docs/results/README.md).  Every dev result, test result and Exp. 1
// condition records this, so that two results can be told apart by where they were made.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace appl::agent {

struct MachineInfo {
  std::string cpu;             ///< /proc/cpuinfo "model name" ("unknown" when absent)
  int logical_cpus = 0;        ///< hardware threads the process sees
  std::string torch;           ///< LibTorch version, e.g. "1.13.0"
  std::string aten_isa;        ///< the vector ISA ATen's CPU kernels dispatch to (e.g. "AVX512")
  std::string onednn;          ///< oneDNN version, e.g. "2.6.3"
  std::string onednn_isa;      ///< the ISA oneDNN's kernels are generated for (e.g. "avx512_core")
  int intra_op_threads = 0;    ///< LibTorch intra-op threads at the time of the call

  nlohmann::json ToJson() const;
  /// Throws appl::Error naming the field when one is missing or of the wrong type.
  static MachineInfo FromJson(const nlohmann::json& j);
  /// "Intel(R) Xeon(R) Processor @ 2.00GHz, AVX512 / avx512_core, 2 threads".
  std::string Summary() const;
  bool operator==(const MachineInfo& o) const;
  bool operator!=(const MachineInfo& o) const { return !(*this == o); }
};

/// The machine this process runs on, now.
MachineInfo CurrentMachine();

}  // namespace appl::agent
