// Throughput of both task suites (single thread), through the one Env interface:
//   BM_ControlStep/<task>    one control step under the task's scripted controller (an 80 Hz
//                            single-skill step: 5 physics substeps and the observation; a
//                            20 Hz long-horizon step: the IK solve, 25 physics substeps with
//                            gravity compensation and the observation)
//   BM_ScriptedEpisode/<task> a whole scripted episode, scene compilation included
//                            (single-skill tasks only: a long-horizon episode takes seconds)
//   BM_SceneCompile/<task>   building and compiling the scene of the first demonstration
//                            layout
// Run: ./build/bench/bench_tasks --benchmark_min_time=1   (figures in bench/README.md)
#include <benchmark/benchmark.h>

#include "appl/tasks/episode.h"
#include "appl/tasks/registry.h"

namespace {
using namespace appl::tasks;

void ControlStep(benchmark::State& state, const Task* task) {
  const auto env = task->MakeEnv(task->DemoLayoutJson(1)[0]);
  auto scripted = task->MakeScripted();
  scripted->Reset(*env);
  int64_t steps = 0;
  for (auto _ : state) {
    // The scripted controller keeps the scene in its typical regime (reaching, grasping,
    // carrying, articulating); restart the episode at success or at the cap.
    if (env->done()) {
      env->Reset();
      scripted->Reset(*env);
    }
    env->Step(scripted->Act(*env));
    ++steps;
  }
  state.SetItemsProcessed(steps);
  state.counters["steps/s"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}

void ScriptedEpisode(benchmark::State& state, const SingleSkillTask* task) {
  const auto layouts = task->Layouts("dev");
  size_t i = 0;
  int64_t steps = 0, episodes = 0;
  for (auto _ : state) {
    const auto env = task->MakeEnv(layouts[i++ % layouts.size()].ToJson());
    auto scripted = task->MakeExpert();
    RunOptions opt;
    opt.record = false;
    const EpisodeRecord rec = RunEpisode(*env, *scripted, opt);
    steps += rec.steps;
    ++episodes;
  }
  state.counters["episodes/s"] = benchmark::Counter(static_cast<double>(episodes), benchmark::Counter::kIsRate);
  state.counters["steps/episode"] = static_cast<double>(steps) / std::max<int64_t>(episodes, 1);
}

void SceneCompile(benchmark::State& state, const Task* task) {
  const nlohmann::json layout = task->DemoLayoutJson(1)[0];
  for (auto _ : state) {
    const auto env = task->MakeEnv(layout);
    benchmark::DoNotOptimize(env->observation().data());
  }
}

}  // namespace

int main(int argc, char** argv) {
  for (const Task* t : AllTasks()) {
    benchmark::RegisterBenchmark(("BM_ControlStep/" + t->name()).c_str(), ControlStep, t);
    benchmark::RegisterBenchmark(("BM_SceneCompile/" + t->name()).c_str(), SceneCompile, t)
        ->Unit(benchmark::kMillisecond);
  }
  for (const SingleSkillTask* t : SingleSkillTasks())
    benchmark::RegisterBenchmark(("BM_ScriptedEpisode/" + t->name()).c_str(), ScriptedEpisode, t)
        ->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
