// appl tasks — the task list, or one task's factors, observation schema and metrics.
#include <cstdio>

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

std::string IntervalText(const tasks::Interval& iv) {
  return "[" + FormatDouble(iv.lo) + ", " + FormatDouble(iv.hi) + "]";
}

const tasks::SingleSkillTask* AsSingleSkill(const tasks::Task& t) {
  return t.suite() == tasks::Suite::kSingleSkill ? static_cast<const tasks::SingleSkillTask*>(&t) : nullptr;
}
const tasks::panda::LongHorizonTask* AsLongHorizon(const tasks::Task& t) {
  return t.suite() == tasks::Suite::kLongHorizon ? static_cast<const tasks::panda::LongHorizonTask*>(&t)
                                                  : nullptr;
}

nlohmann::json TaskJson(const tasks::Task& t) {
  const tasks::TaskSpec& spec = t.spec();
  nlohmann::json metrics = nlohmann::json::array(), predicates = nlohmann::json::array();
  for (const auto& m : spec.metrics)
    metrics.push_back({{"name", m.name}, {"unit", m.unit}, {"meaning", m.meaning}});
  for (const auto& p : spec.predicates) predicates.push_back({{"name", p.name}, {"meaning", p.meaning}});
  nlohmann::json j = {{"name", spec.name},
                      {"suite", std::string(tasks::SuiteName(spec.suite))},
                      {"summary", spec.summary},
                      {"success_rule", spec.success_rule},
                      {"max_steps", spec.max_steps},
                      {"control_hz", spec.control_hz},
                      {"schema", spec.schema.ToJson()},
                      {"metrics", metrics},
                      {"predicates", predicates},
                      {"action", {{"dim", spec.action_schema->dim()},
                                  {"names", spec.action_names},
                                  {"schema", spec.action_schema->ToJson()},
                                  {"meaning", spec.action_description}}}};
  if (const auto* single = AsSingleSkill(t)) {
    nlohmann::json factors = nlohmann::json::array();
    for (const auto& f : single->info().factors) {
      factors.push_back({{"name", f.name}, {"unit", f.unit}, {"meaning", f.meaning},
                         {"L", {f.low.lo, f.low.hi}}, {"H", {f.high.lo, f.high.hi}},
                         {"E-L", {f.ext_low.lo, f.ext_low.hi}},
                         {"E-H", {f.ext_high.lo, f.ext_high.hi}}});
    }
    j["native_id"] = single->info().native_id;
    j["factors"] = factors;
  } else if (const auto* lh = AsLongHorizon(t)) {
    nlohmann::json vars = nlohmann::json::array();
    for (const auto& v : lh->info().layout_vars)
      vars.push_back({{"name", v.name}, {"unit", v.unit}, {"meaning", v.meaning}, {"half_width", v.half_width}});
    j["layout_vars"] = vars;
  }
  return j;
}

int Show(const tasks::Task& t, bool json) {
  if (json) {
    std::printf("%s\n", TaskJson(t).dump(2).c_str());
    return 0;
  }
  const tasks::TaskSpec& spec = t.spec();
  if (const auto* single = AsSingleSkill(t)) {
    const auto& info = single->info();
    std::printf("%s (adapts %s)\n%s\nsuccess: %s\nepisode cap: %d control steps at %s Hz\n\n",
                info.name.c_str(), info.native_id.c_str(), info.summary.c_str(),
                info.success_rule.c_str(), info.max_steps, FormatDouble(info.control_hz).c_str());
    std::printf("factors:\n");
    for (const auto& f : info.factors) {
      std::printf("  %s (%s) L %s  H %s  E-L %s  E-H %s — %s\n", f.name.c_str(), f.unit.c_str(),
                  IntervalText(f.low).c_str(), IntervalText(f.high).c_str(),
                  IntervalText(f.ext_low).c_str(), IntervalText(f.ext_high).c_str(),
                  f.meaning.c_str());
    }
  } else if (const auto* lh = AsLongHorizon(t)) {
    const auto& info = lh->info();
    std::printf("%s (long-horizon suite, Panda arm, %s Hz)\n%s\nsuccess: %s\nepisode cap: %d control steps\n\n",
                info.name.c_str(), FormatDouble(info.control_hz).c_str(), info.summary.c_str(),
                info.success_rule.c_str(), info.max_steps);
    std::printf("layout variables (demonstrated range [-b, b]):\n");
    for (const auto& v : info.layout_vars)
      std::printf("  %s b = %s %s — %s\n", Pad(v.name, 14).c_str(), FormatDouble(v.half_width).c_str(),
                  v.unit.c_str(), v.meaning.c_str());
  }
  std::printf("\naction (%s):\n  %s\n", spec.action_schema->name().c_str(), spec.action_description.c_str());
  std::printf("\nobservation schema '%s', D = %d:\n", spec.schema.name().c_str(), spec.schema.dim());
  for (const auto& f : spec.schema.fields()) {
    std::printf("  %3d  %s %d  %-6s %-5s %s\n", spec.schema.OffsetOf(f.name), Pad(f.name, 24).c_str(),
                f.dim, std::string(FieldKindName(f.kind)).c_str(), f.frame.c_str(), f.meaning.c_str());
  }
  std::printf("\nmetrics:\n");
  for (const auto& m : spec.metrics)
    std::printf("  %s %-5s %s\n", Pad(m.name, 22).c_str(), m.unit.c_str(), m.meaning.c_str());
  std::printf("\npredicates:\n");
  for (const auto& p : spec.predicates) std::printf("  %s %s\n", Pad(p.name, 22).c_str(), p.meaning.c_str());
  return 0;
}

int Run(const Args& args) {
  const bool json = args.Has("json");
  if (args.Has("names")) {
    for (const auto& n : tasks::TaskNames(tasks::ParseSuite(args.Get("suite")))) std::printf("%s\n", n.c_str());
    return 0;
  }
  if (args.Has("task")) return Show(tasks::FindTask(args.Get("task")), json);
  if (json) {
    nlohmann::json all = nlohmann::json::array();
    for (const auto* t : tasks::AllTasks()) all.push_back(TaskJson(*t));
    std::printf("%s\n", all.dump(2).c_str());
    return 0;
  }
  for (const tasks::Suite suite : {tasks::Suite::kSingleSkill, tasks::Suite::kLongHorizon}) {
    std::printf(suite == tasks::Suite::kSingleSkill ? "single-skill suite (Exp. 1; mocap gripper, 80 Hz):\n"
                                                    : "long-horizon suite (Exp. 2; Panda arm, 20 Hz):\n");
    for (const auto* t : tasks::AllTasks()) {
      if (t->suite() != suite) continue;
      std::printf("  %s  D=%d  %s\n", Pad(t->name(), 17).c_str(), t->spec().schema.dim(),
                  t->spec().summary.c_str());
    }
  }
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
