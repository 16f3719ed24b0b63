// Per-step cost of the compiled prior programs shipped in priors/ (single thread):
//   BM_PriorInputs/<program>  the input vector phi(o) and its gate multipliers at one row
//   BM_PriorEncode/<program>  z = E(a) of one action (training: every label of a window)
//   BM_PriorDecode/<program>  a = D(z) of one action (acting: every executed step)
// The rows are one scripted episode of the program's task (first demonstration layout,
// the actions it realized); the chunk
// row walks the episode and the step row is two rows later, so "at": "step" codecs read
// another row than the chunk's.
// Run: ./build/bench/bench_prior --benchmark_min_time=1   (figures in bench/README.md)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/prior/program.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"

namespace {
namespace fs = std::filesystem;
using appl::prior::Program;
using appl::prior::Timeline;
using appl::prior::Trajectory;

struct Case {
  Program program;
  Trajectory trajectory;
};

// One scripted episode of `task`, as the double-precision rows the evaluator reads.
Trajectory ScriptedTrajectory(const appl::tasks::Task& task) {
  const auto env = task.MakeEnv(task.DemoLayoutJson(1)[0]);
  auto scripted = task.MakeScripted();
  const appl::tasks::EpisodeRecord rec = appl::tasks::RunEpisode(*env, *scripted);
  Trajectory tr;
  tr.length = static_cast<int>(rec.obs.size());
  for (const auto& row : rec.obs) tr.obs.insert(tr.obs.end(), row.begin(), row.end());
  for (const auto& a : rec.realized) tr.actions.insert(tr.actions.end(), a.begin(), a.end());
  return tr;
}

Case Load(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(text.str());
  const appl::tasks::Task& task = appl::tasks::FindTask(j.at("task").get<std::string>());
  Case c{Program::Compile(j, task.spec().schema, *task.spec().action_schema, file.filename().string()),
         ScriptedTrajectory(task)};
  if (c.program.needs_fit()) c.program.FitGains({c.trajectory});
  return c;
}

// The shipped programs: B0 and B1 of every task, then the language examples.
std::vector<fs::path> ProgramFiles() {
  const fs::path root = fs::path(APPL_SOURCE_DIR) / "priors";
  std::vector<fs::path> out;
  for (const auto& name : appl::tasks::TaskNames(appl::tasks::Suite::kSingleSkill))
    for (const char* b : {"B0.json", "B1.json"}) out.push_back(root / name / b);
  std::vector<fs::path> examples;
  for (const auto& e : fs::directory_iterator(root / "examples"))
    if (e.path().extension() == ".json") examples.push_back(e.path());
  std::sort(examples.begin(), examples.end());
  out.insert(out.end(), examples.begin(), examples.end());
  return out;
}

void Inputs(benchmark::State& state, const Case* c) {
  const Timeline tl = c->trajectory.timeline(c->program.obs_schema().dim());
  std::vector<double> phi(c->program.input_dim()), gate(c->program.input_dim());
  int t = 0;
  for (auto _ : state) {
    c->program.Inputs(tl, t, phi.data(), gate.data());
    benchmark::DoNotOptimize(phi.data());
    benchmark::DoNotOptimize(gate.data());
    t = (t + 1) % tl.length;
  }
  state.SetItemsProcessed(state.iterations());
}

template <bool kEncode>
void Codec(benchmark::State& state, const Case* c) {
  const Timeline tl = c->trajectory.timeline(c->program.obs_schema().dim());
  const int A = c->program.action_dim();
  std::vector<double> out(A), z(static_cast<size_t>(tl.length) * A);
  // Decoding starts from the encoded demonstration, so it inverts realistic values.
  for (int t = 0; t < tl.length; ++t) {
    const int step = std::min(t + 2, tl.length - 1);
    c->program.Encode(tl, t, step, c->trajectory.actions.data() + static_cast<size_t>(step) * A,
                      z.data() + static_cast<size_t>(step) * A);
  }
  int t = 0;
  for (auto _ : state) {
    const int step = std::min(t + 2, tl.length - 1);
    if (kEncode) {
      c->program.Encode(tl, t, step, c->trajectory.actions.data() + static_cast<size_t>(step) * A, out.data());
    } else {
      c->program.Decode(tl, t, step, z.data() + static_cast<size_t>(step) * A, out.data());
    }
    benchmark::DoNotOptimize(out.data());
    t = (t + 1) % tl.length;
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

int main(int argc, char** argv) {
  static std::vector<Case> cases;  // registered benchmarks keep pointers into it
  const std::vector<fs::path> files = ProgramFiles();
  cases.reserve(files.size());
  for (const auto& f : files) cases.push_back(Load(f));
  for (const Case& c : cases) {
    const std::string id = c.program.id();
    benchmark::RegisterBenchmark(("BM_PriorInputs/" + id).c_str(), Inputs, &c);
    benchmark::RegisterBenchmark(("BM_PriorEncode/" + id).c_str(), Codec<true>, &c);
    benchmark::RegisterBenchmark(("BM_PriorDecode/" + id).c_str(), Codec<false>, &c);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
