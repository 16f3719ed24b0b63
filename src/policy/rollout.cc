#include "appl/policy/rollout.h"

#include <cstdio>
#include <memory>
#include <sstream>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/log.h"
#include "appl/core/rng.h"
#include "appl/policy/controller.h"
#include "appl/tasks/single_skill.h"

namespace appl::policy {

void CheckCompatible(const Policy& policy, const tasks::SingleSkillTask& task) { CheckCompatible(policy, task.spec()); }

namespace {

// The header of a rollout trace: step, new_chunk, act_<action>, <field>[_<k>] of the
// observation, then the metrics.
std::string TraceHeader(const tasks::TaskSpec& spec) {
  std::ostringstream os;
  os << "step,new_chunk";
  for (const auto& a : spec.action_names) os << ",act_" << a;
  for (const auto& f : spec.schema.fields()) {
    if (f.dim == 1) {
      os << ',' << f.name;
      continue;
    }
    for (int k = 0; k < f.dim; ++k) os << ',' << f.name << '_' << k;
  }
  for (const auto& m : spec.metrics) os << ',' << m.name;
  os << '\n';
  return os.str();
}

void TraceRow(std::ostringstream& os, int step, bool new_chunk, const std::vector<double>& obs,
              const std::vector<double>& action, const std::vector<double>& metrics) {
  char buf[32];
  os << step << ',' << (new_chunk ? 1 : 0);
  for (const auto* v : {&action, &obs, &metrics})
    for (double x : *v) {
      std::snprintf(buf, sizeof buf, ",%.6g", x);
      os << buf;
    }
  os << '\n';
}

}  // namespace

std::vector<tasks::LayoutOutcome> RolloutLayouts(const Policy& policy, const tasks::SingleSkillTask& task,
                                                 const std::vector<tasks::Layout>& layouts,
                                                 const RolloutOptions& options, ProgressBar* progress) {
  CheckCompatible(policy, task);
  const int ta = policy.n_action_steps(), a = policy.action_dim();
  const int cap = task.info().max_steps;
  struct Slot {
    std::unique_ptr<tasks::SingleSkillEnv> env;
    std::unique_ptr<ActionStream> stream;
    bool done = false;
    bool fresh = false;  // the queue holds a chunk no action was taken from yet
    std::ostringstream trace;
  };
  const bool tracing = !options.trace_dir.empty();
  std::vector<Slot> slots(layouts.size());
  for (size_t i = 0; i < layouts.size(); ++i) {
    slots[i].env = std::make_unique<tasks::SingleSkillEnv>(task, layouts[i]);
    // each episode's sampling noise has its own stream, fixed by the seed and its layout
    slots[i].stream = std::make_unique<ActionStream>(
        policy, DeriveSeed("rollout", options.seed, layouts[i].seed, layouts[i].index));
    slots[i].stream->Start(slots[i].env->observation());
    if (tracing) slots[i].trace << TraceHeader(task.spec());
  }
  size_t remaining = slots.size();
  while (remaining > 0) {
    // Replan for every active environment whose queue ran out, in batches.
    std::vector<size_t> need;
    for (size_t i = 0; i < slots.size(); ++i)
      if (!slots[i].done && slots[i].stream->needs_chunk()) need.push_back(i);
    for (size_t first = 0; first < need.size(); first += options.max_batch) {
      const size_t n = std::min<size_t>(options.max_batch, need.size() - first);
      std::vector<prior::Timeline> timelines;
      std::vector<Rng*> rngs;
      for (size_t j = 0; j < n; ++j) {
        ActionStream& stream = *slots[need[first + j]].stream;
        timelines.push_back(stream.timeline());
        rngs.push_back(stream.rng());
      }
      const std::vector<double> chunk = policy.PredictChunk(timelines, rngs);
      for (size_t j = 0; j < n; ++j) {
        slots[need[first + j]].stream->SetChunk(&chunk[j * ta * a]);
        slots[need[first + j]].fresh = true;
      }
    }
    for (auto& s : slots) {
      if (s.done) continue;
      const std::vector<double> action = s.stream->NextAction();
      const std::vector<double> obs = tracing ? s.env->observation() : std::vector<double>();
      const int step = s.env->step_count();
      s.env->Step(action);
      if (tracing) TraceRow(s.trace, step, s.fresh, obs, action, s.env->metrics());
      s.fresh = false;
      s.stream->Observe(s.env->observation());
      if (s.env->success() || s.env->step_count() >= cap) {
        s.done = true;
        --remaining;
        if (progress) progress->Tick();
      }
    }
  }
  std::vector<tasks::LayoutOutcome> out(layouts.size());
  for (size_t i = 0; i < slots.size(); ++i) {
    const tasks::SingleSkillEnv& env = *slots[i].env;
    out[i].layout = layouts[i];
    out[i].success = env.success_step() >= 0;
    out[i].success_step = env.success_step();
    out[i].steps = env.step_count();
    out[i].warnings = env.warning_count();
    out[i].final_metrics = env.metrics();
  }
  if (tracing) {
    std::filesystem::create_directories(options.trace_dir);
    for (size_t i = 0; i < slots.size(); ++i) {
      std::string stem = layouts[i].Id();
      for (char& ch : stem)
        if (ch == '/') ch = '_';
      WriteFileAtomic(options.trace_dir / ("trace-" + stem + ".csv"), slots[i].trace.str());
    }
  }
  return out;
}

}  // namespace appl::policy
