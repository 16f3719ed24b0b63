// The machine description of results (see machine.h).
#include "appl/agent/machine.h"

#include <ATen/Parallel.h>
#include <ATen/Version.h>
#include <oneapi/dnnl/dnnl.h>
#include <torch/version.h>

#include <fstream>
#include <thread>

#include "appl/core/error.h"

namespace appl::agent {
namespace {

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) != 0) continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string v = line.substr(colon + 1);
    const auto b = v.find_first_not_of(" \t");
    return b == std::string::npos ? "unknown" : v.substr(b);
  }
  return "unknown";
}

// ATen states its dispatch level in its build configuration text.
std::string AtenIsa() {
  const std::string config = at::show_config();
  const std::string key = "CPU capability usage: ";
  const auto p = config.find(key);
  if (p == std::string::npos) return "unknown";
  const auto e = config.find('\n', p);
  return config.substr(p + key.size(), e == std::string::npos ? std::string::npos : e - p - key.size());
}

std::string OnednnIsa() {
  switch (dnnl_get_effective_cpu_isa()) {
    case dnnl_cpu_isa_sse41: return "sse41";
    case dnnl_cpu_isa_avx: return "avx";
    case dnnl_cpu_isa_avx2: return "avx2";
    case dnnl_cpu_isa_avx2_vnni: return "avx2_vnni";
    case dnnl_cpu_isa_avx512_mic: return "avx512_mic";
    case dnnl_cpu_isa_avx512_mic_4ops: return "avx512_mic_4ops";
    case dnnl_cpu_isa_avx512_core: return "avx512_core";
    case dnnl_cpu_isa_avx512_core_vnni: return "avx512_core_vnni";
    case dnnl_cpu_isa_avx512_core_bf16: return "avx512_core_bf16";
    case dnnl_cpu_isa_avx512_core_amx: return "avx512_core_amx";
    default: return "other";
  }
}

}  // namespace

nlohmann::json MachineInfo::ToJson() const {
  return {{"cpu", cpu},       {"logical_cpus", logical_cpus}, {"torch", torch},
          {"aten_isa", aten_isa}, {"onednn", onednn}, {"onednn_isa", onednn_isa},
          {"intra_op_threads", intra_op_threads}};
}

MachineInfo MachineInfo::FromJson(const nlohmann::json& j) {
  APPL_CHECK(j.is_object(), "machine: expected an object, got ", j.dump());
  const auto str = [&](const char* k) {
    APPL_CHECK(j.contains(k) && j.at(k).is_string(), "machine/", k, ": expected a string");
    return j.at(k).get<std::string>();
  };
  const auto num = [&](const char* k) {
    APPL_CHECK(j.contains(k) && j.at(k).is_number_integer(), "machine/", k, ": expected an integer");
    return j.at(k).get<int>();
  };
  MachineInfo m;
  m.cpu = str("cpu");
  m.logical_cpus = num("logical_cpus");
  m.torch = str("torch");
  m.aten_isa = str("aten_isa");
  m.onednn = str("onednn");
  m.onednn_isa = str("onednn_isa");
  m.intra_op_threads = num("intra_op_threads");
  return m;
}

std::string MachineInfo::Summary() const {
  return cpu + ", " + aten_isa + " / " + onednn_isa + ", " + std::to_string(intra_op_threads) + " thread" +
         (intra_op_threads == 1 ? "" : "s");
}

bool MachineInfo::operator==(const MachineInfo& o) const {
  return cpu == o.cpu && logical_cpus == o.logical_cpus && torch == o.torch && aten_isa == o.aten_isa &&
         onednn == o.onednn && onednn_isa == o.onednn_isa && intra_op_threads == o.intra_op_threads;
}

MachineInfo CurrentMachine() {
  MachineInfo m;
  m.cpu = CpuModel();
  m.logical_cpus = static_cast<int>(std::thread::hardware_concurrency());
  m.torch = std::to_string(TORCH_VERSION_MAJOR) + "." + std::to_string(TORCH_VERSION_MINOR) + "." +
            std::to_string(TORCH_VERSION_PATCH);
  m.aten_isa = AtenIsa();
  const dnnl_version_t* v = dnnl_version();
  m.onednn = std::to_string(v->major) + "." + std::to_string(v->minor) + "." + std::to_string(v->patch);
  m.onednn_isa = OnednnIsa();
  m.intra_op_threads = at::get_num_threads();
  return m;
}

}  // namespace appl::agent
