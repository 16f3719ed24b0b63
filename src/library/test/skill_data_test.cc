// A skill's training data and its verification, on planner demonstrations of
// drawer-exchange segmented by the embedded segmenter: segment rows with their context
// rows, windows that never execute a context row, the episode memory an exact replay
// rebuilds, and the verifier's scoring (the task's planner pursuing the skill's criterion
// passes from every demonstrated entry state; a policy that holds still passes none).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <unistd.h>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/data/replay.h"
#include "appl/exec/policy.h"
#include "appl/library/prior_design.h"
#include "appl/library/segmenter.h"
#include "appl/library/skill_data.h"
#include "appl/library/verify.h"
#include "appl/policy/controller.h"
#include "appl/policy/trainer.h"
#include "appl/testing/hold_still.h"
#include "appl/testing/tiny_recipe.h"
#include "recorded.h"

namespace appl::library {
namespace {

using nlohmann::json;

constexpr int kDemos = 3;

// `f` throws appl::Error whose message holds every piece of `expected`.
template <typename F>
void ExpectError(F&& f, const std::vector<std::string>& expected) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one containing " << expected.front();
  } catch (const Error& e) {
    for (const auto& piece : expected)
      EXPECT_NE(std::string(e.what()).find(piece), std::string::npos) << "message: " << e.what() << "\nmissing: " << piece;
  }
}

const std::filesystem::path& Demos() { return testing::RecordedDemos("drawer-exchange", kDemos); }

json Seg() {
  static const json seg = SegmentDemoFile(Demos().string(), "drawer-exchange").ToJson();
  return seg;
}

TEST(SkillDataTest, SegmentRowsAreTheDemonstratedRowsLedByTheirContext) {
  const data::DemoReader reader(Demos());
  const json seg = Seg();
  ASSERT_EQ(seg["skills"].size(), 3u);
  for (size_t k = 0; k < seg["skills"].size(); ++k) {
    const std::string skill = seg["skills"][k]["name"];
    for (int context : {0, 1, 3}) {
      const policy::TrainingSet set = SkillTrainingSet(reader, seg, skill, {context, -1});
      ASSERT_EQ(set.episodes.size(), static_cast<size_t>(kDemos)) << skill;
      EXPECT_NE(set.source.find(skill), std::string::npos);
      for (int i = 0; i < kDemos; ++i) {
        const json& r = seg["demos"][i]["ranges"][k]["range"];
        const int start = r[0], stop = r[1];
        const policy::Episode& ep = set.episodes[static_cast<size_t>(i)];
        const data::DemoEpisode demo = reader.Read(i);
        EXPECT_EQ(set.demo_indices[static_cast<size_t>(i)], i);
        EXPECT_EQ(ep.context, std::min(context, start)) << skill << " demo " << i;
        ASSERT_EQ(ep.length, stop - start + ep.context);
        const int first = start - ep.context;
        const size_t d = static_cast<size_t>(set.obs_dim), a = static_cast<size_t>(set.action_dim);
        for (int t = 0; t < ep.length; ++t) {
          for (size_t j = 0; j < d; ++j)
            ASSERT_EQ(ep.obs[t * d + j], static_cast<float>(demo.obs.values[(first + t) * d + j]));
          for (size_t j = 0; j < a; ++j)
            ASSERT_EQ(ep.actions[t * a + j], static_cast<float>(demo.actions.values[(first + t) * a + j]));
        }
      }
      // No window executes an action of a context row: its first executed row, s + To - 1,
      // is at or after the context; with one context row and To = 2 the first window of a
      // segment starting mid-demonstration reads the true previous observation.
      const policy::WindowSampler windows(set, 2, 16, 4);
      std::vector<int> first_start(set.episodes.size(), 1 << 30);
      for (size_t w = 0; w < windows.size(); ++w) {
        const auto& win = windows.window(w);
        EXPECT_GE(win.start + 1, set.episodes[static_cast<size_t>(win.episode)].context);
        first_start[static_cast<size_t>(win.episode)] = std::min(first_start[static_cast<size_t>(win.episode)], win.start);
      }
      for (size_t e = 0; e < set.episodes.size(); ++e)
        EXPECT_EQ(first_start[e], set.episodes[e].context - 1) << skill << " episode " << e;
    }
  }
  // Context changes the windows, hence the data hash; a first skill (starting at step 0)
  // has no rows before it, so its hash does not change.
  EXPECT_NE(SkillTrainingSet(reader, seg, "red_to_pad", {0, -1}).data_sha256,
            SkillTrainingSet(reader, seg, "red_to_pad", {1, -1}).data_sha256);
  EXPECT_EQ(SkillTrainingSet(reader, seg, "drawer_open", {0, -1}).data_sha256,
            SkillTrainingSet(reader, seg, "drawer_open", {1, -1}).data_sha256);
  EXPECT_EQ(SkillTrainingSet(reader, seg, "red_to_pad", {1, 2}).episodes.size(), 2u);
}

TEST(SkillDataTest, BadRequestsNameWhatIsWrong) {
  const data::DemoReader reader(Demos());
  const json seg = Seg();
  ExpectError([&] { SkillTrainingSet(reader, seg, "open_drawer", {}); }, {"'open_drawer'", "its skills: drawer_open, red_to_pad, blue_to_drawer"});
  ExpectError([&] { SkillTrainingSet(reader, seg, "drawer_open", {1, 4}); }, {"n_demos = 4", "[1, 3]"});
  ExpectError([&] { SkillTrainingSet(reader, seg, "drawer_open", {-1, -1}); }, {"context_rows = -1"});
  // A file that breaks a rule is refused by the checker before any row is read.
  json broken = seg;
  broken["demos"][1]["ranges"][0]["range"][1] = broken["demos"][1]["ranges"][0]["core"][1];
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  ("appl_skill_data_broken_" + std::to_string(::getpid()) + ".json");
  WriteFileAtomic(p, broken.dump());
  ExpectError([&] { LoadSkillTrainingSet(Demos(), p, "drawer_open", {}); }, {"demos[1].ranges[0].range", "overlap"});
  std::filesystem::remove(p);
}

TEST(SkillVerifyTest, ReplayedEntriesRememberThePastAndTheCriterionIsScoredAtTheEnd) {
  const data::DemoReader reader(Demos());
  const json seg = Seg();
  const int k = SkillIndex(seg, "red_to_pad");
  // The entry state reached by exact replay carries the demonstrated observation history.
  {
    const data::DemoEpisode demo = reader.Read(0);
    const int entry = seg["demos"][0]["ranges"][k]["core"][0];
    ASSERT_GT(entry, tasks::Env::kHistoryRows);
    EXPECT_EQ(data::ReplayToStep(reader.task(), demo, 0)->history_rows(), 1);
    ExpectError([&] { data::ReplayToStep(reader.task(), demo, demo.steps() + 1); }, {"to step", "must lie in [0, "});
    const auto env = data::ReplayToStep(reader.task(), demo, entry);
    const size_t d = demo.obs.cols;
    const std::vector<double> rows = env->RecentObservations(100);
    ASSERT_EQ(rows.size(), tasks::Env::kHistoryRows * d);
    for (size_t j = 0; j < rows.size(); ++j)
      ASSERT_EQ(rows[j], demo.obs.values[(entry + 1 - tasks::Env::kHistoryRows) * d + j]) << j;
    env->SetState(env->GetState());  // restoring a state forgets the past
    EXPECT_EQ(env->history_rows(), 1);
    EXPECT_EQ(env->RecentObservations(2), env->observation());
  }
  const auto planner = exec::MakePlannerPolicy(reader.task());
  const json criterion = seg["skills"][k]["criterion"];
  const Verification pass = VerifySkill(reader, seg, "red_to_pad", *planner, {{"goal", criterion}}, {});
  ASSERT_EQ(pass.runs.size(), static_cast<size_t>(kDemos));
  EXPECT_EQ(pass.passed(), kDemos) << pass.Table();
  EXPECT_EQ(pass.inexact_entries(), 0);
  for (const auto& r : pass.runs) {
    EXPECT_EQ(r.entry_step, seg["demos"][r.demo]["ranges"][k]["core"][0].get<int>());
    EXPECT_EQ(r.budget, static_cast<int>(std::ceil(1.5 * r.core_steps)));
    EXPECT_EQ(r.steps, r.budget);
    EXPECT_GT(r.first_hold, 0);
    EXPECT_FALSE(r.transient);
    EXPECT_NE(std::find(r.end_predicates.begin(), r.end_predicates.end(), "red_on_pad"), r.end_predicates.end());
  }
  const appl::testing::HoldStill still;
  const Verification fail = VerifySkill(reader, seg, "red_to_pad", still, json::object(), {});
  EXPECT_EQ(fail.passed(), 0) << fail.Table();
  EXPECT_EQ(fail.transient(), 0);
  const json doc = fail.ToJson();
  EXPECT_EQ(doc["format"], kVerificationFormat);
  EXPECT_EQ(doc["summary"]["runs"], kDemos);
  EXPECT_EQ(doc["summary"]["passed"], 0);
  EXPECT_EQ(doc["criterion"], criterion);
  VerifyOptions zero;
  zero.duration_factor = 0;
  ExpectError([&] { VerifySkill(reader, seg, "red_to_pad", still, json::object(), zero); }, {"duration_factor = 0"});

  // A trace of the first demonstration only: one row per step, the demonstration's actions
  // beside the policy's.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("appl_trace_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  VerifyOptions traced;
  traced.n_demos = 1;
  traced.trace_dir = dir;
  const Verification one = VerifySkill(reader, seg, "red_to_pad", still, json::object(), traced);
  ASSERT_EQ(one.runs.size(), 1u);
  const std::string csv = ReadFile(dir / "trace-demo00.csv");
  std::vector<std::string> lines;
  for (size_t a = 0, b; (b = csv.find('\n', a)) != std::string::npos; a = b + 1) lines.push_back(csv.substr(a, b - a));
  ASSERT_EQ(lines.size(), static_cast<size_t>(one.runs[0].budget) + 1);
  EXPECT_EQ(lines[0].rfind("step,act_tcp_x,act_tcp_y,act_tcp_z,", 0), 0u) << lines[0];
  EXPECT_NE(lines[0].find(",demo_gripper,exact,drawer_disp,"), std::string::npos) << lines[0];
  EXPECT_EQ(lines[0].substr(lines[0].size() - 11), ",predicates");
  // Row 0's demo_tcp_x is the demonstration's action at the entry step.
  const std::vector<std::string> head = Split(lines[0], ','), row = Split(lines[1], ',');
  ASSERT_EQ(head.size(), row.size());
  const size_t col = static_cast<size_t>(std::find(head.begin(), head.end(), "demo_tcp_x") - head.begin());
  ASSERT_LT(col, head.size());
  const data::DemoEpisode demo0 = reader.Read(0);
  EXPECT_NEAR(std::stod(row[col]), demo0.actions.Row(one.runs[0].entry_step)[0], 1e-5);
  EXPECT_EQ(row[0], "0");
  std::filesystem::remove_all(dir);
}

// A skill policy whose prior takes the grasped block as an argument: training binds each
// segment's grasped block (red), the package's args.schema.json and PRIOR.md declare the
// argument, and a call may name blue (the controller then reads blue where it read red:
// other actions at the same state) but not an object outside the declaration.
TEST(SkillArgsTest, APackageTrainedOnRedIsCallableOnBlueAndRefusesOthers) {
  const data::DemoReader reader(Demos());
  const json seg = Seg();
  const policy::TrainingSet set = SkillTrainingSet(reader, seg, "red_to_pad", {1, -1});
  ASSERT_EQ(set.episodes[0].roles, json({{"grasped", "red"}}));
  const policy::Recipe recipe = appl::testing::TinyRecipe();
  const int k = SkillIndex(seg, "red_to_pad");
  const auto designed = DesignSkillPriors("drawer-exchange", seg["skills"][k], set, recipe);
  const json& a2 = designed.at(1).program;
  ASSERT_TRUE(a2.contains("args")) << a2.dump();
  const prior::Program program = prior::Program::Compile(a2, set.schema, set.action_schema, "a2");
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("appl_skill_args_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  policy::TrainOptions to;
  to.out_dir = dir;
  to.progress = false;
  to.threads = 1;
  ASSERT_TRUE(policy::Train(set, program, recipe, to).complete);

  const json schema = json::parse(ReadFile(dir / "args.schema.json"));
  EXPECT_EQ(schema.at("properties").at("object").at("enum"), json({"red", "blue"}));
  EXPECT_NE(ReadFile(dir / "PRIOR.md").find("## Call arguments"), std::string::npos);
  EXPECT_EQ(json::parse(ReadFile(dir / "run.json")).at("training_args"),
            json::array({{{"object", "red"}}, {{"object", "red"}}, {{"object", "red"}}}));

  const auto callable = exec::LoadPackagePolicy(dir, "red_to_pad.A2", 0);
  EXPECT_EQ(callable->args_schema(), schema);
  const auto env = data::ReplayToStep(reader.task(), reader.Read(0), seg["demos"][0]["ranges"][k]["core"][0].get<int>());
  ExpectError([&] { callable->Bind({{"object", "drawer"}}, *env); }, {"argument 'object' = 'drawer' is not one of red, blue"});
  std::vector<std::vector<double>> acts;
  for (const char* object : {"red", "blue", "red"}) {
    const auto c = callable->Bind({{"object", object}}, *env);
    c->Reset(*env);
    acts.push_back(c->Act(*env));
  }
  EXPECT_EQ(acts[0], acts[2]);  // the same binding and noise: the same action
  EXPECT_NE(acts[0], acts[1]);  // blue stands elsewhere: other inputs, another action
  // The applicability check reads the object the call names: at red's entry state, red
  // (trained) lies nearer its training support than blue, which stands elsewhere.
  const json on_red = callable->Applicability(*env, {{"object", "red"}});
  const json on_blue = callable->Applicability(*env, {{"object", "blue"}});
  EXPECT_EQ(on_red, callable->Applicability(*env));
  EXPECT_LT(on_red.at("distance").get<double>(), on_blue.at("distance").get<double>()) << on_red.dump() << on_blue.dump();
  std::filesystem::remove_all(dir);
}

// The stand-in's data and program: every skill's segments, each bound to its skill's
// instruction, and the state history with an instruction argument over those words.
TEST(SkillArgsTest, TheStandInTrainsOnEverySkillWithItsInstruction) {
  const data::DemoReader reader(Demos());
  const json seg = Seg();
  const policy::TrainingSet all = AllSkillsTrainingSet(reader, seg, {1, -1});
  ASSERT_EQ(all.episodes.size(), 3u * kDemos);
  EXPECT_NE(all.source.find("every skill"), std::string::npos);
  const prior::Program p =
      prior::Program::Compile(StandInProgram("drawer-exchange", seg, 2), all.schema, all.action_schema, "standin");
  EXPECT_EQ(p.ArgsSchema().at("properties").at("instruction").at("examples"),
            json({"drawer open", "red to pad", "blue to drawer"}));
  for (size_t e = 0; e < all.episodes.size(); ++e) {
    const int k = static_cast<int>(e) / kDemos;
    const policy::TrainingSet one = SkillTrainingSet(reader, seg, seg["skills"][k]["name"], {1, -1});
    EXPECT_EQ(all.episodes[e].obs, one.episodes[e % kDemos].obs) << e;
    EXPECT_EQ(p.TrainingArgs(all.episodes[e].roles).at("instruction"), SkillInstruction(seg, k));
  }
  // The instruction reaches the input vector as its bag of words.
  const std::vector<double> row(static_cast<size_t>(all.obs_dim), 0.0);
  std::vector<double> phi(p.input_dim()), gate(p.input_dim());
  const prior::ArgBinding red = p.Bind({{"instruction", "red to pad"}});
  p.Inputs(prior::Timeline{row.data(), 1, all.obs_dim, nullptr, &red}, 0, phi.data(), gate.data());
  const auto& words = p.args()[0].vocabulary;  // blue, drawer, open, pad, red, to
  ASSERT_EQ(words.size(), 6u);
  const double* bag = phi.data() + p.input_dim() - 6;
  for (size_t i = 0; i < words.size(); ++i)
    EXPECT_NEAR(bag[i], (words[i] == "red" || words[i] == "to" || words[i] == "pad") ? 1 / std::sqrt(3.0) : 0, 1e-12)
        << words[i];
}

}  // namespace
}  // namespace appl::library
