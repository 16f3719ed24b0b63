// appl inspect — summary of a demonstration file.
#include <cstdio>

#include "appl/core/strings.h"
#include "appl/data/demos.h"
#include "common.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  data::DemoReader reader(args.Get("demos"));
  const auto& info = reader.info();
  std::printf("file      %s\ntask      %s (%s suite)\nformat    %s v%d\nschema    %s, D = %d (%zu fields)\n"
              "demos     %d (%lld samples)\nmasks     %s\ncreated   %s\n\n",
              info.path.c_str(), info.task.c_str(), info.suite.c_str(), data::kDemoFormat, info.version,
              info.schema.name().c_str(), info.schema.dim(), info.schema.fields().size(),
              info.num_demos, static_cast<long long>(info.total_samples),
              info.masks.empty() ? "none" : Join(info.masks, ", ").c_str(), info.created_by.c_str());
  if (reader.long_horizon()) {
    std::printf("%-8s %-12s %6s %8s\n", "demo", "layout", "steps", "success");
    for (int k = 0; k < info.num_demos; ++k) {
      const data::DemoEpisode e = reader.Read(k);
      std::printf("demo_%-3d %-12s %6d %8d\n", k, e.layout_id.c_str(), e.steps(), e.success_step);
    }
    return 0;
  }
  const auto& f = reader.single_skill_task().info().factors;
  std::printf("%-8s %-12s %-4s %12s %12s %6s %8s\n", "demo", "layout", "cell", f[0].name.c_str(),
              f[1].name.c_str(), "steps", "success");
  for (int k = 0; k < info.num_demos; ++k) {
    const data::DemoEpisode e = reader.Read(k);
    const tasks::Layout l = tasks::Layout::FromJson(e.layout);
    std::printf("demo_%-3d %-12s %-4s %12s %12s %6d %8d\n", k, l.Id().c_str(),
                std::string(tasks::CellName(l.cell)).c_str(), FormatFixed(l.factors[0], 5).c_str(),
                FormatFixed(l.factors[1], 5).c_str(), e.steps(), e.success_step);
  }
  return 0;
}

}  // namespace

Command MakeInspectCommand() {
  Command c;
  c.name = "inspect";
  c.summary = "validate a demonstration file and print its contents per episode";
  c.examples = {"appl inspect --demos runs/demos/drawer-open.h5"};
  c.flags = {{"demos", "FILE", "demonstration file written by appl demos", "", true}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
