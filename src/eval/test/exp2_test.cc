// The Exp. 2 runner on drawer-exchange with the reference planner skills (no training):
// methods on frozen cases, the cache and its key, the report files, the exact McNemar test,
// and the full-task methods (dp, single-prior) with stand-in policies.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <unistd.h>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/eval/exp2.h"
#include "appl/library/skill_data.h"
#include "appl/runtime/views.h"
#include "appl/runtime/planner_skills.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/expect_throws.h"
#include "appl/testing/hold_still.h"

namespace appl::eval {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

TEST(McNemarTest, ExactTwoSidedBinomialTail) {
  EXPECT_DOUBLE_EQ(ExactMcNemarP(0, 0), 1.0);
  EXPECT_DOUBLE_EQ(ExactMcNemarP(0, 5), 2.0 / 32);
  EXPECT_NEAR(ExactMcNemarP(1, 9), 2.0 * 11 / 1024, 1e-12);
  EXPECT_NEAR(ExactMcNemarP(9, 1), 2.0 * 11 / 1024, 1e-12);
  EXPECT_DOUBLE_EQ(ExactMcNemarP(3, 3), 1.0);
  EXPECT_NEAR(ExactMcNemarP(2, 12), 2.0 * (1 + 14 + 91) / 16384, 1e-12);
  APPL_EXPECT_THROWS_MESSAGE(ExactMcNemarP(-1, 2), Error, "must be >= 0");
}

std::vector<tasks::panda::CaseSpec> Cases(const std::vector<std::string>& ids) {
  const auto all = tasks::panda::ReadCaseFile(std::string(APPL_SOURCE_DIR) + "/cases/drawer-exchange.json");
  std::vector<tasks::panda::CaseSpec> out;
  for (const auto& id : ids)
    for (const auto& c : all)
      if (c.id == id) out.push_back(c);
  EXPECT_EQ(out.size(), ids.size());
  return out;
}

TEST(Exp2Test, MethodsOnCasesCachedAndReported) {
  const auto& task = tasks::panda::FindLongHorizonTask("drawer-exchange");
  const json seg = json::parse(ReadFile(std::string(APPL_SOURCE_DIR) + "/docs/results/exp2/drawer-exchange/segmentation.json"));
  const runtime::PlannerSkills lib = runtime::MakePlannerSkills(task, runtime::CatalogueFromSegmentation(seg));
  const auto cases = Cases({"task/red-to-pad", "composition/store-blue-keep-red"});
  const fs::path dir = fs::temp_directory_path() / ("appl_exp2_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Exp2Options o;
  o.methods = {"appl", "no-hl"};
  o.cache_dir = dir / "episodes";
  o.policies_identity = "planner-skills";
  const Exp2TaskResult r = RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", cases, o);
  ASSERT_EQ(r.outcomes.size(), 4u);
  EXPECT_EQ(r.reused, 0);
  // The composer keeps red in the drawer; the fixed demonstrated order takes it out.
  EXPECT_TRUE(r.Find("appl", "task/red-to-pad")->goal_reached);
  EXPECT_TRUE(r.Find("appl", "composition/store-blue-keep-red")->goal_reached);
  EXPECT_TRUE(r.Find("no-hl", "task/red-to-pad")->goal_reached);
  const Exp2Outcome* miss = r.Find("no-hl", "composition/store-blue-keep-red");
  EXPECT_FALSE(miss->goal_reached);
  EXPECT_EQ(miss->ran, (std::vector<std::string>{"drawer_open.planner", "red_to_pad.planner", "blue_to_drawer.planner"}));
  EXPECT_EQ(r.Successes("appl", "all"), std::make_pair(2, 2));
  EXPECT_EQ(r.Successes("no-hl", "composition"), std::make_pair(0, 1));
  const auto paired = r.PairedTests();
  ASSERT_EQ(paired.size(), 1u);
  EXPECT_EQ(paired[0].method, "no-hl");
  EXPECT_EQ(paired[0].both, 1);
  EXPECT_EQ(paired[0].only_against, 1);
  EXPECT_DOUBLE_EQ(paired[0].p, 1.0);
  EXPECT_TRUE(fs::exists(dir / "episodes/no-hl/composition_store-blue-keep-red.transcript.jsonl"));

  // A second run reads every episode back; other policies are not the cached ones.
  const Exp2TaskResult again = RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", cases, o);
  EXPECT_EQ(again.reused, 4);
  EXPECT_EQ(again.ToJson(), r.ToJson());
  Exp2Options other = o;
  other.methods = {"no-hl"};
  other.policies_identity = "other policies";
  EXPECT_EQ(RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", Cases({"task/red-to-pad"}), other).reused,
            0);

  WriteExp2Report(dir / "report", r);
  EXPECT_NE(ReadFile(dir / "report/table.md").find("| appl | - | 1/1 (100%) | 1/1 (100%) | 2/2 (100%) |"),
            std::string::npos)
      << ReadFile(dir / "report/table.md");
  EXPECT_NE(ReadFile(dir / "report/cases.md").find("| composition/store-blue-keep-red | yes | no |"), std::string::npos);
  const json doc = json::parse(ReadFile(dir / "report/results.json"));
  EXPECT_EQ(doc["format"], kExp2ResultsFormat);
  EXPECT_EQ(doc["table"]["no-hl"]["all"]["reached"], 1);

  Exp2Options bad = o;
  bad.methods = {"appl", "agent-vla"};
  APPL_EXPECT_THROWS_MESSAGE(RunExp2Task(task, lib.catalogue, lib.policies, "x", cases, bad), Error,
                             "Exp. 2 method 'agent-vla': unknown (known: appl, no-hl, no-interface, no-prior");
  auto foreign = cases;
  foreign[0].task = "buffer-exchange";
  APPL_EXPECT_THROWS_MESSAGE(RunExp2Task(task, lib.catalogue, lib.policies, "x", foreign, o), Error,
                             "case task/red-to-pad is of buffer-exchange");
  fs::remove_all(dir);
}

TEST(Exp2Test, FullTaskMethodsRunOnePolicyWithoutAnAgentUntilTheGoalOrTheCap) {
  // Stand-ins for the trained full-task packages: the planner pursuing the whole task,
  // and one pursuing only the lifted red block, which holds it there, short of the goal,
  // until the episode cap (about 40 s of simulation).
  const auto& task = tasks::panda::FindLongHorizonTask("drawer-exchange");
  const json seg = json::parse(ReadFile(std::string(APPL_SOURCE_DIR) + "/docs/results/exp2/drawer-exchange/segmentation.json"));
  const runtime::PlannerSkills lib = runtime::MakePlannerSkills(task, runtime::CatalogueFromSegmentation(seg));
  exec::PolicySet full;
  full.Add(runtime::MakeFixedGoalPlanner(task, "dp", {"success"}));
  full.Add(runtime::MakeFixedGoalPlanner(task, "single-prior", {"red_lifted"}));
  const fs::path dir = fs::temp_directory_path() / ("appl_exp2_full_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Exp2Options o;
  o.methods = {"dp", "single-prior"};
  o.cache_dir = dir / "episodes";
  o.policies_identity = "planner-skills";
  o.full_task = &full;
  o.full_task_identity = {{"dp", "planner"}, {"single-prior", "lift only"}};
  const auto cases = Cases({"motion/0"});
  const Exp2TaskResult r = RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", cases, o);
  const Exp2Outcome* dp = r.Find("dp", "motion/0");
  ASSERT_NE(dp, nullptr);
  EXPECT_TRUE(dp->goal_reached);
  EXPECT_EQ(dp->finish_reason, "the goal holds");
  EXPECT_GT(dp->episode_steps, 300);  // more than one call: each continued the last
  EXPECT_EQ(dp->calls, (dp->episode_steps + 299) / 300);
  EXPECT_EQ(dp->called, std::vector<std::string>(dp->calls, "dp"));
  EXPECT_EQ(dp->goal_step, dp->episode_steps);
  const Exp2Outcome* lift = r.Find("single-prior", "motion/0");
  EXPECT_FALSE(lift->goal_reached);
  EXPECT_EQ(lift->finish_reason, "the episode cap was reached");
  EXPECT_EQ(lift->episode_steps, 5000);
  EXPECT_EQ(lift->calls, 17);  // 16 x 300 + 200
  const std::string transcript = ReadFile(dir / "episodes/single-prior/motion_0.transcript.jsonl");
  EXPECT_EQ(std::count(transcript.begin(), transcript.end(), '\n'), lift->requests);
  EXPECT_EQ(lift->requests, lift->calls);
  // Cached by the package's identity.
  EXPECT_EQ(RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", cases, o).reused, 2);
  Exp2Options other = o;
  other.methods = {"dp"};
  other.full_task_identity["dp"] = "another package";
  EXPECT_EQ(RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", cases, other).reused, 0);
  // Without its package the method is refused before anything runs.
  Exp2Options missing = o;
  missing.full_task = nullptr;
  APPL_EXPECT_THROWS_MESSAGE(RunExp2Task(task, lib.catalogue, lib.policies, "x", cases, missing), Error,
                             "method dp needs its package");
  fs::remove_all(dir);
}

// A stand-in double for the multi-task package: one callable with an instruction argument,
// which pursues the criterion of the skill whose instruction it is given (with the
// task's planner) and records every instruction.
class InstructedPlanner : public exec::CallablePolicy {
 public:
  InstructedPlanner(const tasks::Task& task, const runtime::Catalogue& skills) : task_(task), skills_(skills) {}
  const std::string& name() const override { return name_; }
  const json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const json& args, const tasks::Env& env) const override {
    const std::string said = args.at("instruction");
    heard.push_back(said);
    for (const auto& s : skills_.skills)
      if (library::InstructionOfSkill(s.name) == said)
        return runtime::MakeFixedGoalPlanner(task_, "x", runtime::PlannerGoalOf(task_, s))->Bind(json::object(), env);
    throw Error("no skill is called '" + said + "'");
  }
  mutable std::vector<std::string> heard;

 private:
  const tasks::Task& task_;
  const runtime::Catalogue& skills_;
  std::string name_ = "standin";
  json schema_ = {{"type", "object"},
                  {"properties", {{"instruction", {{"type", "string"}}}}},
                  {"required", {"instruction"}}};
};

TEST(Exp2Test, StandInMethodCallsOnePackageThroughEachSkillsInstruction) {
  const auto& task = tasks::panda::FindLongHorizonTask("drawer-exchange");
  const json seg = json::parse(ReadFile(std::string(APPL_SOURCE_DIR) + "/docs/results/exp2/drawer-exchange/segmentation.json"));
  const runtime::PlannerSkills lib = runtime::MakePlannerSkills(task, runtime::CatalogueFromSegmentation(seg));
  exec::PolicySet packages;
  packages.Add(std::make_unique<InstructedPlanner>(task, lib.catalogue));
  const auto* standin = static_cast<const InstructedPlanner*>(packages.Find("standin"));
  Exp2Options o;
  o.methods = {"standin"};
  o.policies_identity = "planner-skills";
  o.full_task = &packages;
  o.full_task_identity = {{"standin", "instructed planner"}};
  o.standin_description = "# the stand-in";
  const Exp2TaskResult r = RunExp2Task(task, lib.catalogue, lib.policies, "planner skills", Cases({"task/red-to-pad"}), o);
  const Exp2Outcome* out = r.Find("standin", "task/red-to-pad");
  ASSERT_NE(out, nullptr);
  EXPECT_TRUE(out->goal_reached) << out->finish_reason;
  ASSERT_FALSE(out->called.empty());
  for (const auto& name : out->called) EXPECT_NE(name.find(".standin"), std::string::npos) << name;
  EXPECT_EQ(out->ran, std::vector<std::string>(out->called.size(), "standin"));
  EXPECT_NE(std::find(standin->heard.begin(), standin->heard.end(), "red to pad"), standin->heard.end());
  // The view: one policy per skill, taking no arguments, with the stand-in's description.
  const runtime::LibraryView view = runtime::MakeStandInView(lib.catalogue, *standin, "# the stand-in", nullptr);
  for (const auto& s : view.catalogue.skills) {
    ASSERT_EQ(s.policies.size(), 1u);
    EXPECT_EQ(s.policies[0].name, s.name + ".standin");
    EXPECT_EQ(s.policies[0].description, "# the stand-in");
    EXPECT_EQ(s.policies[0].runs, 0);
    EXPECT_EQ(view.policies.Find(s.name + ".standin")->args_schema().at("properties"), json::object());
  }
  Exp2Options missing = o;
  missing.full_task = nullptr;
  APPL_EXPECT_THROWS_MESSAGE(RunExp2Task(task, lib.catalogue, lib.policies, "x", Cases({"task/red-to-pad"}), missing),
                             Error, "method standin needs its package (the multi-task stand-in");
}

}  // namespace
}  // namespace appl::eval
