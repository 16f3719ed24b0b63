// Throughput of the long-horizon (Panda) suite, single thread:
//   BM_PandaControlStep/<task>  one 20 Hz control step under the task's planner (IK solve,
//                               25 physics substeps with gravity compensation, observation)
//   BM_PandaSceneCompile/<task> building and compiling the scene of the nominal layout
// Run: ./build/bench/bench_panda --benchmark_min_time=1   (figures in bench/README.md)
#include <benchmark/benchmark.h>

#include "appl/tasks/panda/env.h"
#include "appl/tasks/panda/registry.h"

namespace {
using namespace appl::tasks::panda;

void ControlStep(benchmark::State& state, const LongHorizonTask* task) {
  PandaEnv env(*task, task->NominalLayout());
  auto planner = task->MakePlanner();
  env.Reset();
  planner->Reset(env);
  int64_t steps = 0;
  for (auto _ : state) {
    // The planner keeps the scene in its typical regime (reaching, grasping, carrying,
    // articulating); restart the episode at success or at the cap.
    if (env.done()) {
      env.Reset();
      planner->Reset(env);
    }
    env.Step(planner->Act(env));
    ++steps;
  }
  state.counters["steps/s"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}

void SceneCompile(benchmark::State& state, const LongHorizonTask* task) {
  for (auto _ : state) {
    PandaEnv env(*task, task->NominalLayout());
    benchmark::DoNotOptimize(env.observation().data());
  }
}

}  // namespace

int main(int argc, char** argv) {
  for (const LongHorizonTask* t : LongHorizonTasks()) {
    benchmark::RegisterBenchmark(("BM_PandaControlStep/" + t->name()).c_str(), ControlStep, t);
    benchmark::RegisterBenchmark(("BM_PandaSceneCompile/" + t->name()).c_str(), SceneCompile, t)
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
