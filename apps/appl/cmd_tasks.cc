// appl tasks — the task list, or one task's factors, observation schema and metrics.
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/tasks/panda/registry.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

std::string IntervalText(const tasks::Interval& iv) {
  return "[" + FormatDouble(iv.lo) + ", " + FormatDouble(iv.hi) + "]";
}

nlohmann::json TaskJson(const tasks::Task& t) {
  const auto& info = t.info();
  nlohmann::json factors = nlohmann::json::array();
  for (const auto& f : info.factors) {
    factors.push_back({{"name", f.name}, {"unit", f.unit}, {"meaning", f.meaning},
                       {"L", {f.low.lo, f.low.hi}}, {"H", {f.high.lo, f.high.hi}},
                       {"E-L", {f.ext_low.lo, f.ext_low.hi}},
                       {"E-H", {f.ext_high.lo, f.ext_high.hi}}});
  }
  nlohmann::json metrics = nlohmann::json::array();
  for (const auto& m : info.metrics)
    metrics.push_back({{"name", m.name}, {"unit", m.unit}, {"meaning", m.meaning}});
  return {{"name", info.name},         {"native_id", info.native_id},
          {"summary", info.summary},   {"success_rule", info.success_rule},
          {"max_steps", info.max_steps}, {"factors", factors},
          {"schema", info.schema.ToJson()}, {"metrics", metrics},
          {"action", {{"dim", 4}, {"names", {"dx", "dy", "dz", "g"}},
                      {"range", {-1, 1}}, {"control_hz", 80},
                      {"meaning", "hand displacement of up to 1 cm per step per axis (world "
                                  "frame, clipped to the workspace); g > 0 closes the "
                                  "fingers, g < 0 opens them"}}}};
}

nlohmann::json LongHorizonJson(const tasks::panda::LongHorizonTask& t) {
  const auto& info = t.info();
  nlohmann::json metrics = nlohmann::json::array(), predicates = nlohmann::json::array(),
                 vars = nlohmann::json::array();
  for (const auto& m : info.metrics)
    metrics.push_back({{"name", m.name}, {"unit", m.unit}, {"meaning", m.meaning}});
  for (const auto& p : info.predicates) predicates.push_back({{"name", p.name}, {"meaning", p.meaning}});
  for (const auto& v : info.layout_vars)
    vars.push_back({{"name", v.name}, {"unit", v.unit}, {"meaning", v.meaning}, {"half_width", v.half_width}});
  return {{"name", info.name},       {"suite", "long-horizon"}, {"summary", info.summary},
          {"success_rule", info.success_rule}, {"max_steps", info.max_steps},
          {"schema", info.schema.ToJson()}, {"metrics", metrics}, {"predicates", predicates},
          {"layout_vars", vars}};
}

int ShowLongHorizon(const tasks::panda::LongHorizonTask& t, bool json) {
  const auto& info = t.info();
  if (json) {
    std::printf("%s\n", LongHorizonJson(t).dump(2).c_str());
    return 0;
  }
  std::printf("%s (long-horizon suite, Panda arm, 20 Hz)\n%s\nsuccess: %s\nepisode cap: %d control steps\n\n",
              info.name.c_str(), info.summary.c_str(), info.success_rule.c_str(), info.max_steps);
  std::printf("layout variables (demonstrated range [-b, b]):\n");
  for (const auto& v : info.layout_vars)
    std::printf("  %s b = %s %s — %s\n", Pad(v.name, 14).c_str(), FormatDouble(v.half_width).c_str(),
                v.unit.c_str(), v.meaning.c_str());
  std::printf("\nobservation schema '%s', D = %d:\n", info.schema.name().c_str(), info.schema.dim());
  for (const auto& f : info.schema.fields()) {
    std::printf("  %3d  %s %d  %-6s %-5s %s\n", info.schema.OffsetOf(f.name), Pad(f.name, 24).c_str(),
                f.dim, std::string(FieldKindName(f.kind)).c_str(), f.frame.c_str(), f.meaning.c_str());
  }
  std::printf("\nmetrics:\n");
  for (const auto& m : info.metrics)
    std::printf("  %s %-5s %s\n", Pad(m.name, 22).c_str(), m.unit.c_str(), m.meaning.c_str());
  std::printf("\npredicates:\n");
  for (const auto& p : info.predicates) std::printf("  %s %s\n", Pad(p.name, 22).c_str(), p.meaning.c_str());
  return 0;
}

int Run(const Args& args) {
  const bool json = args.Has("json");
  if (args.Has("names")) {
    const std::string suite = args.Get("suite");
    APPL_CHECK(suite == "single-skill" || suite == "long-horizon", "--suite: expected single-skill or long-horizon, got '",
               suite, "'");
    for (const auto& n : suite == "single-skill" ? tasks::TaskNames() : tasks::panda::LongHorizonTaskNames())
      std::printf("%s\n", n.c_str());
    return 0;
  }
  if (!args.Has("task")) {
    if (json) {
      nlohmann::json all = nlohmann::json::array();
      for (const auto* t : tasks::AllTasks()) all.push_back(TaskJson(*t));
      for (const auto* t : tasks::panda::LongHorizonTasks()) all.push_back(LongHorizonJson(*t));
      std::printf("%s\n", all.dump(2).c_str());
      return 0;
    }
    std::printf("single-skill suite (Exp. 1; mocap gripper, 80 Hz):\n");
    for (const auto* t : tasks::AllTasks()) {
      std::printf("  %s  D=%d  %s\n", Pad(t->name(), 17).c_str(), t->info().schema.dim(),
                  t->info().summary.c_str());
    }
    std::printf("long-horizon suite (Exp. 2; Panda arm, 20 Hz):\n");
    for (const auto* t : tasks::panda::LongHorizonTasks()) {
      std::printf("  %s  D=%d  %s\n", Pad(t->info().name, 17).c_str(), t->info().schema.dim(),
                  t->info().summary.c_str());
    }
    return 0;
  }
  const std::string name = args.Get("task");
  for (const auto* t : tasks::panda::LongHorizonTasks())
    if (t->info().name == name) return ShowLongHorizon(*t, json);
  const tasks::Task& t = tasks::FindTask(name);
  const auto& info = t.info();
  if (json) {
    std::printf("%s\n", TaskJson(t).dump(2).c_str());
    return 0;
  }
  std::printf("%s (adapts %s)\n%s\nsuccess: %s\nepisode cap: %d control steps at 80 Hz\n\n",
              info.name.c_str(), info.native_id.c_str(), info.summary.c_str(),
              info.success_rule.c_str(), info.max_steps);
  std::printf("factors:\n");
  for (const auto& f : info.factors) {
    std::printf("  %s (%s) L %s  H %s  E-L %s  E-H %s — %s\n", f.name.c_str(), f.unit.c_str(),
                IntervalText(f.low).c_str(), IntervalText(f.high).c_str(),
                IntervalText(f.ext_low).c_str(), IntervalText(f.ext_high).c_str(),
                f.meaning.c_str());
  }
  std::printf("\nobservation schema '%s', D = %d:\n", info.schema.name().c_str(), info.schema.dim());
  for (const auto& f : info.schema.fields()) {
    std::printf("  %3d  %s %d  %-6s %-5s %s\n", info.schema.OffsetOf(f.name),
                Pad(f.name, 24).c_str(), f.dim, std::string(FieldKindName(f.kind)).c_str(),
                f.frame.c_str(), f.meaning.c_str());
  }
  std::printf("\nmetrics:\n");
  for (const auto& m : info.metrics)
    std::printf("  %s %-5s %s\n", Pad(m.name, 22).c_str(), m.unit.c_str(), m.meaning.c_str());
  return 0;
}

}  // namespace

Command MakeTasksCommand() {
  Command c;
  c.name = "tasks";
  c.summary = "list the tasks of both suites, or show one task's factors or layout variables, schema and metrics";
  c.examples = {"appl tasks", "appl tasks --task door-open", "appl tasks --task assembly --json",
                "appl tasks --task drawer-exchange"};
  c.flags = {{"task", "NAME", "show this task in detail", "", false},
             {"json", "", "print JSON instead of text", "", false},
             {"names", "", "print only the task names of one suite, one per line", "", false},
             {"suite", "SUITE", "with --names: single-skill or long-horizon", "single-skill", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
