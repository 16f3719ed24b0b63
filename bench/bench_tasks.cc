// Throughput of the single-skill suite (single thread):
//   BM_ControlStep/<task>    one 80 Hz control step (5 physics substeps + observation)
//   BM_ExpertEpisode/<task>  a whole expert episode, scene compilation included
//   BM_SceneCompile/<task>   building and compiling the scene of one layout
// Run: ./build/bench/bench_tasks --benchmark_min_time=1   (figures in bench/README.md)
#include <benchmark/benchmark.h>

#include "appl/tasks/env.h"
#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"

namespace {
using namespace appl::tasks;

void ControlStep(benchmark::State& state, const Task* task) {
  const Layout layout = task->Layouts("demo")[0];
  Env env(*task, layout);
  auto expert = task->MakeExpert();
  expert->Reset(env);
  int64_t steps = 0;
  for (auto _ : state) {
    // The expert's actions keep the scene in its typical contact-rich regime; restart the
    // episode at success or at the cap.
    if (env.done()) {
      env.Reset();
      expert->Reset(env);
    }
    env.Step(expert->Act(env));
    ++steps;
  }
  state.SetItemsProcessed(steps);
  state.counters["steps/s"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}

void ExpertEpisode(benchmark::State& state, const Task* task) {
  const auto layouts = task->Layouts("dev");
  size_t i = 0;
  int64_t steps = 0, episodes = 0;
  for (auto _ : state) {
    Env env(*task, layouts[i++ % layouts.size()]);
    auto expert = task->MakeExpert();
    RunOptions opt;
    opt.record = false;
    const EpisodeRecord rec = RunEpisode(env, *expert, opt);
    steps += rec.steps;
    ++episodes;
  }
  state.counters["episodes/s"] = benchmark::Counter(static_cast<double>(episodes), benchmark::Counter::kIsRate);
  state.counters["steps/episode"] = static_cast<double>(steps) / std::max<int64_t>(episodes, 1);
}

void SceneCompile(benchmark::State& state, const Task* task) {
  const Layout layout = task->Layouts("demo")[0];
  for (auto _ : state) {
    Env env(*task, layout);
    benchmark::DoNotOptimize(env.observation().data());
  }
}

}  // namespace

int main(int argc, char** argv) {
  for (const Task* t : AllTasks()) {
    benchmark::RegisterBenchmark(("BM_ControlStep/" + t->name()).c_str(), ControlStep, t);
    benchmark::RegisterBenchmark(("BM_ExpertEpisode/" + t->name()).c_str(), ExpertEpisode, t)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_SceneCompile/" + t->name()).c_str(), SceneCompile, t)
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
