#include "appl/tasks/evaluate.h"

#include "appl/core/log.h"
#include "appl/core/parallel.h"
#include "appl/tasks/single_skill.h"

namespace appl::tasks {

std::vector<LayoutOutcome> RunLayouts(const SingleSkillTask& task, const std::vector<Layout>& layouts,
                                      const ControllerFactory& make_controller, int threads,
                                      ProgressBar* progress) {
  std::vector<LayoutOutcome> out(layouts.size());
  ParallelFor(static_cast<int>(layouts.size()), threads, [&](int i) {
    SingleSkillEnv env(task, layouts[i]);
    auto controller = make_controller();
    RunOptions opt;
    opt.record = false;
    const EpisodeRecord rec = RunEpisode(env, *controller, opt);
    LayoutOutcome& o = out[i];
    o.layout = layouts[i];
    o.success = rec.success;
    o.success_step = rec.success_step;
    o.steps = rec.steps;
    o.warnings = rec.warnings;
    o.final_metrics = env.metrics();
    if (progress) progress->Tick();
  });
  return out;
}

double GroupSummary::rate() const {
  if (cells.empty()) return 0.0;
  double sum = 0;
  for (const auto& c : cells) sum += c.rate();
  return sum / cells.size();
}

int GroupSummary::n() const {
  int n = 0;
  for (const auto& c : cells) n += c.n;
  return n;
}

int GroupSummary::successes() const {
  int n = 0;
  for (const auto& c : cells) n += c.successes;
  return n;
}

std::vector<GroupSummary> Summarize(const std::vector<LayoutOutcome>& outcomes) {
  std::vector<GroupSummary> groups;
  for (Group g : {Group::kIid, Group::kC, Group::kE}) {
    GroupSummary gs{g, {}};
    for (Cell c : kAllCells) {
      if (GroupOf(c) != g) continue;
      CellSummary cs{c};
      for (const auto& o : outcomes) {
        if (o.layout.cell != c) continue;
        ++cs.n;
        cs.successes += o.success ? 1 : 0;
      }
      if (cs.n > 0) gs.cells.push_back(cs);
    }
    if (!gs.cells.empty()) groups.push_back(gs);
  }
  return groups;
}

}  // namespace appl::tasks
