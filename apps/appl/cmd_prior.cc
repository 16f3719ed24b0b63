// appl prior compile|check|describe — prior programs: compile one against a task, check its
// interface on demonstrations, describe a trained policy's prior.
#include <cstdio>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/data/demos.h"
#include "appl/policy/package.h"
#include "appl/policy/prior_check.h"
#include "appl/prior/describe.h"
#include "appl/tasks/registry.h"
#include "common.h"

namespace appl::cli {
namespace {

// The observation and action schemas of a task of either suite.
std::pair<ObservationSchema, ObservationSchema> TaskSchemas(const std::string& name) {
  const tasks::TaskSpec& spec = tasks::FindTask(name).spec();
  return {spec.schema, *spec.action_schema};
}

nlohmann::json ReadProgramJson(const std::string& path) {
  try {
    return nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::parse_error& e) {
    throw prior::ProgramError({prior::Diagnostic{path, "", "byte " + std::to_string(e.byte), "syntax",
                                                 std::string("not valid JSON: ") + e.what()}});
  } catch (const std::exception& e) {
    throw Error("cannot read prior program '" + path + "': " + e.what());
  }
}

// Compiles, printing diagnostics as JSON when asked; rethrows so the exit code is 1.
prior::Program CompileOrReport(const nlohmann::json& j, const ObservationSchema& obs, const ObservationSchema& act,
                               const std::string& source, bool json) {
  try {
    return prior::Program::Compile(j, obs, act, source);
  } catch (const prior::ProgramError& e) {
    if (json) std::printf("%s\n", nlohmann::json({{"ok", false}, {"diagnostics", e.ToJson()}}).dump(2).c_str());
    throw;
  }
}

void PrintLayout(const prior::Program& p) {
  std::printf("prior %s for %s: %s\n", p.id().c_str(), p.task().c_str(), p.summary().c_str());
  std::printf("inputs (phi = %d values, condition %d):\n", p.input_dim(), p.cond_dim());
  for (const auto& in : p.inputs()) {
    std::printf("  %-16s %3d  [%d, %d)  %s\n", in.name.c_str(), in.dim, in.offset, in.offset + in.dim, in.canonical.c_str());
  }
  for (const auto& g : p.gates())
    std::printf("gate %s: %s %s until %s\n", g.name.c_str(), Join(g.apply_to, ", ").c_str(),
                g.mode == prior::GateMode::kZero ? "zeroed" : ("scaled by " + FormatDouble(g.factor)).c_str(), g.when.c_str());
  for (const auto& e : p.encoders())
    std::printf("encoder %s (%s%s): %s -> %d, %lld parameters\n", e.name.c_str(), prior::Name(e.type),
                e.pool == prior::Pool::kNone ? "" : (", " + std::string(prior::Name(e.pool))).c_str(), Join(e.inputs, ", ").c_str(), e.out,
                static_cast<long long>(e.Params()));
  for (const auto& a : p.aux())
    std::printf("aux %s on %s: %s (%s, weight %s)\n", a.name.c_str(), a.from.c_str(), a.target.c_str(), prior::Name(a.loss),
                FormatDouble(a.weight).c_str());
  for (const auto& c : p.codecs()) std::printf("action %s\n", prior::DescribeCodec(c).c_str());
  for (const auto& a : p.augment())
    std::printf("augment %s of %zu point fields within +-(%s, %s, %s) m\n", prior::Name(a.type), a.fields.size(),
                FormatDouble(a.range[0]).c_str(), FormatDouble(a.range[1]).c_str(), FormatDouble(a.range[2]).c_str());
  std::printf("reads %s\n", Join(p.fields_read(), ", ").c_str());
}

int Run(const Args& args) {
  const std::string action = args.Get("ACTION");
  const std::string target = args.Get("TARGET");
  const bool json = args.Has("json");
  if (action == "compile") {
    APPL_CHECK(args.Has("task"), "appl prior compile: --task is required (the schema to compile against)");
    const auto [obs, act] = TaskSchemas(args.Get("task"));
    const prior::Program p = CompileOrReport(ReadProgramJson(target), obs, act, target, json);
    if (json) {
      nlohmann::json inputs = nlohmann::json::array();
      for (const auto& in : p.inputs())
        inputs.push_back({{"name", in.name}, {"dim", in.dim}, {"offset", in.offset}, {"fields", in.fields}});
      std::printf("%s\n", nlohmann::json({{"ok", true}, {"id", p.id()}, {"sha256", p.Sha256()},
                                          {"input_dim", p.input_dim()}, {"cond_dim", p.cond_dim()},
                                          {"inputs", inputs}, {"fields_read", p.fields_read()}})
                              .dump(2)
                              .c_str());
    } else {
      PrintLayout(p);
    }
    return 0;
  }
  if (action == "check") {
    APPL_CHECK(args.Has("data"), "appl prior check: --data is required (the demonstrations to check on)");
    int n_demos = 0;
    {
      data::DemoReader reader(args.Get("data"));
      n_demos = args.Has("demos") ? static_cast<int>(args.GetInt("demos")) : reader.info().num_demos;
    }
    const policy::TrainingSet set = policy::LoadTrainingSet(args.Get("data"), n_demos);
    policy::Recipe recipe = policy::Recipe::Preset(args.Get("recipe"));
    for (const auto& o : args.GetAll("set")) recipe.Override(o);
    const prior::Program p = CompileOrReport(ReadProgramJson(target), set.schema, set.action_schema, target, json);
    const policy::InterfaceReport report = policy::CheckInterface(p, set, recipe);
    if (json) std::printf("%s\n", report.ToJson().dump(2).c_str());
    else std::printf("%s", report.ToTable().c_str());
    return report.ok() ? 0 : 1;
  }
  if (action == "describe") {
    const policy::Manifest m = policy::ReadManifest(target);
    policy::VerifyPackage(target, m);
    if (json) {
      std::printf("%s\n", nlohmann::json({{"prior", nlohmann::json::parse(ReadFile(target + "/prior.json"))},
                                          {"support", nlohmann::json::parse(ReadFile(target + "/SUPPORT.json"))},
                                          {"manifest", m.ToJson()}})
                              .dump(2)
                              .c_str());
    } else {
      std::printf("%s", ReadFile(target + "/PRIOR.md").c_str());
    }
    return 0;
  }
  throw Error("appl prior: unknown action '" + action + "' (known: compile, check, describe)");
}

}  // namespace

Command MakePriorCommand() {
  Command c;
  c.name = "prior";
  c.summary = "compile, check and describe prior programs";
  c.description =
      "compile PROGRAM --task T: check a prior program against a task's schemas and print its layout "
      "(inputs, gates, encoders, heads, action codecs).  check PROGRAM --data FILE: the interface check on "
      "demonstrations (finite values, encode/decode round trip, causality, gradient to every learned module, "
      "parameter budget, label-preserving augmentation); exit code 1 when a check fails.  describe PACKAGE: "
      "print a trained policy's PRIOR.md (or, with --json, its program, support and manifest).  Program errors "
      "name the JSON path, the value and the rule; --json prints them as data.  The language is documented in "
      "docs/prior-language.md.";
  c.examples = {"appl prior compile priors/drawer-open/B1.json --task drawer-open",
                "appl prior check priors/drawer-open/B1.json --data runs/demos/drawer-open.h5 --demos 5",
                "appl prior describe runs/policies/drawer-q5"};
  c.positionals = {{"ACTION", "compile, check or describe"},
                   {"TARGET", "a prior program file (compile, check) or a policy package directory (describe)"}};
  c.flags = {{"task", "NAME", "compile: the task whose schemas the program is compiled against", "", false},
             {"data", "FILE", "check: demonstration file", "", false},
             {"demos", "N", "check: use the first N demonstrations (default: all)", "", false},
             {"recipe", "NAME", "check: recipe whose windows and network are checked", "quick", false},
             {"set", "KEY=VALUE", "check: override a recipe field", "", false, true},
             {"json", "", "print JSON (for agents) instead of text", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
