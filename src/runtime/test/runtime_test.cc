// The runtime module on drawer-exchange and buffer-exchange: the catalogue read from a
// library directory, the runtime tools (request cap, malformed requests, transcript), and
// the embedded composer on frozen task-level and composition cases, and the LLM runtime
// agent against a scripted local endpoint.  The skill policies
// are the reference planner skills (planner_skills.h: the task's planner pursuing each
// skill's exit criterion, named like library policies), plus deliberately bad ones.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <set>
#include <unistd.h>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/library/segmentation.h"
#include "appl/runtime/composer.h"
#include "appl/runtime/llm_agent.h"
#include "appl/runtime/planner_skills.h"
#include "appl/runtime/views.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/registry.h"
#include "appl/test_config.h"
#include "appl/testing/expect_throws.h"
#include "appl/testing/hold_still.h"
#include "../../agent/test/llm_wire.h"

namespace appl::runtime {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using tasks::panda::CaseSpec;
using tasks::panda::LongHorizonTask;
using tasks::panda::PandaEnv;

const LongHorizonTask& Task(const std::string& name) { return tasks::panda::FindLongHorizonTask(name); }

fs::path Results(const std::string& task) { return fs::path(APPL_SOURCE_DIR) / "docs/results/exp2" / task; }

json ReadJson(const fs::path& p) { return json::parse(ReadFile(p)); }

// A catalogue of the task's segmented skills (its committed segmentation.json), each with
// one planner double "<skill>.planner" verified 10/12, and the policies it names.
struct TestLibrary {
  Catalogue catalogue;
  exec::PolicySet policies;
};

TestLibrary PlannerLibrary(const std::string& task) {
  PlannerSkills ps = MakePlannerSkills(Task(task), CatalogueFromSegmentation(ReadJson(Results(task) / "segmentation.json")));
  TestLibrary lib{std::move(ps.catalogue), std::move(ps.policies)};
  for (auto& s : lib.catalogue.skills) {
    s.policies.at(0).passed = 10;
    s.policies.at(0).runs = 12;
  }
  return lib;
}

// Puts a bad policy first in `skill`'s list with a better verification record.
void AddBadPolicyFirst(TestLibrary& lib, const std::string& skill, std::unique_ptr<exec::CallablePolicy> bad) {
  for (auto& s : lib.catalogue.skills) {
    if (s.name != skill) continue;
    CataloguePolicy p;
    p.name = bad->name();
    p.prior = "bad";
    p.passed = 12;
    p.runs = 12;
    s.policies.insert(s.policies.begin(), p);
  }
  lib.policies.Add(std::move(bad));
}

CaseSpec FindCase(const std::string& task, const std::string& id) {
  for (const auto& c : tasks::panda::ReadCaseFile((fs::path(APPL_SOURCE_DIR) / "cases" / (task + ".json")).string()))
    if (c.id == id) return c;
  throw Error("no case " + id + " of " + task);
}

// One prepared case with its executor.
struct Episode {
  Episode(const std::string& task, const std::string& case_id, const exec::PolicySet& policies)
      : spec(FindCase(task, case_id)), env(Task(task), spec.layout) {
    tasks::panda::PrepareCase(env, spec);
    executor = std::make_unique<exec::Executor>(env, policies, spec.goal);
  }
  CaseSpec spec;
  PandaEnv env;
  std::unique_ptr<exec::Executor> executor;
};

TEST(CatalogueTest, ReadsALibrarysInterfaceFiles) {
  // The committed quick library of drawer-exchange holds every interface file but not
  // the weights; a copy whose catalogue lists only the files present loads.
  const fs::path src = Results("drawer-exchange") / "library-quick";
  const fs::path dir = fs::temp_directory_path() / ("appl_runtime_catalogue_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "policies");
  fs::copy_file(Results("drawer-exchange") / "segmentation.json", dir / "segmentation.json");
  json cat = ReadJson(src / "catalogue.json");
  cat["segmentation_sha256"] = library::FileSha256(dir / "segmentation.json");
  for (auto& s : cat["skills"])
    for (auto& p : s["policies"]) {
      const std::string name = p["name"];
      fs::copy(src / name, dir / "policies" / name);
      json files = json::object();
      for (const auto& f : fs::directory_iterator(dir / "policies" / name))
        files[f.path().filename().string()] = library::FileSha256(f.path());
      p["files"] = files;
    }
  WriteFileAtomic(dir / "catalogue.json", cat.dump(1));
  const Catalogue c = CatalogueFromLibrary(library::LoadLibrary(dir));
  c.Validate(Task("drawer-exchange").spec());
  ASSERT_EQ(c.skills.size(), 3u);
  EXPECT_EQ(c.skills[0].name, "drawer_open");
  EXPECT_EQ(c.skills[1].name, "red_to_pad");
  EXPECT_EQ(c.skills[2].name, "blue_to_drawer");
  const CatalogueSkill& r = c.skills[1];
  EXPECT_EQ(r.order, 1);
  EXPECT_EQ(r.entry, (std::vector<std::string>{"drawer_open", "red_in_drawer"}));
  EXPECT_EQ(r.criterion, (std::vector<std::string>{"red_on_pad"}));
  EXPECT_EQ(r.Undoes(), (std::vector<std::string>{"red_in_drawer"}));
  // The catalogue tool's form reads back to the same skills and verification.
  const Catalogue back = Catalogue::FromJson(c.ToJson());
  EXPECT_EQ(back.ToJson(), c.ToJson());
  APPL_EXPECT_THROWS_MESSAGE(Catalogue::FromJson(json{{"task", "t"}, {"skills", {{{"name", "x"}}}}}), Error,
                             "catalogue.skills[0].description = (missing): required");
  EXPECT_EQ(r.max_steps, 177);
  EXPECT_NE(r.handoff.find("blue_to_drawer"), std::string::npos);
  ASSERT_EQ(r.policies.size(), 4u);  // B0 and the embedded designer's A1-A3
  for (size_t i = 1; i < 4; ++i) EXPECT_EQ(r.policies[i].name, "red_to_pad.A" + std::to_string(i));
  const CataloguePolicy& p = r.policies[0];
  EXPECT_EQ(p.name, "red_to_pad.B0");
  EXPECT_EQ(p.prior, "B0");
  EXPECT_EQ(p.passed, 0);
  EXPECT_EQ(p.runs, 12);
  EXPECT_EQ(p.usage.rfind("# red_to_pad.B0", 0), 0u);
  EXPECT_NE(p.description.find("Prior `drawer-exchange.B0`"), std::string::npos);
  EXPECT_EQ(p.args_schema.at("type"), "object");
  EXPECT_EQ(c.FindPolicy("blue_to_drawer.B0").first, &c.skills[2]);
  ASSERT_NE(c.FindPolicy("drawer_open.A1").second, nullptr);  // the verified one
  EXPECT_EQ(c.FindPolicy("drawer_open.A1").second->passed, 12);
  EXPECT_EQ(c.FindPolicy("nope").second, nullptr);
  fs::remove_all(dir);
}

TEST(CatalogueTest, ValidateNamesTheProblem) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  const auto& spec = Task("drawer-exchange").spec();
  Catalogue c = lib.catalogue;
  c.skills[1].entry.push_back("drawer_ajar");
  APPL_EXPECT_THROWS_MESSAGE(c.Validate(spec), Error, "drawer_ajar");
  c = lib.catalogue;
  c.skills[2].policies[0].name = c.skills[0].policies[0].name;
  APPL_EXPECT_THROWS_MESSAGE(c.Validate(spec), Error, "catalogue.skills[2].policies[0].name = \"drawer_open.planner\": must be unique");
  c = lib.catalogue;
  c.skills[0].policies[0].passed = 13;
  APPL_EXPECT_THROWS_MESSAGE(c.Validate(spec), Error, "passed + transient <= runs");
  APPL_EXPECT_THROWS_MESSAGE(SkillFromCues(json{{"name", "x"}}, 0, "cues"), Error, "cues.description = (missing)");
}

TEST(CatalogueTest, PlannerSkillsPursueWhatThePlannerCanOfEachCriterion) {
  const Catalogue d = PlannerLibrary("drawer-exchange").catalogue;
  EXPECT_EQ(PlannerGoalOf(Task("drawer-exchange"), d.skills[2]), (std::vector<std::string>{"blue_in_drawer"}));
  const Catalogue b = PlannerLibrary("buffer-exchange").catalogue;
  ASSERT_EQ(b.skills[2].criterion, (std::vector<std::string>{"red_in_blue_region", "buffer_free", "success"}));
  EXPECT_EQ(PlannerGoalOf(Task("buffer-exchange"), b.skills[2]), (std::vector<std::string>{"red_in_blue_region"}));
  CatalogueSkill only_free = b.skills[2];
  only_free.criterion = {"buffer_free"};
  APPL_EXPECT_THROWS_MESSAGE(PlannerGoalOf(Task("buffer-exchange"), only_free), Error, "pursues none of its criterion");
  CatalogueSkill only_success = b.skills[2];
  only_success.criterion = {"success"};
  EXPECT_EQ(PlannerGoalOf(Task("buffer-exchange"), only_success), (std::vector<std::string>{"success"}));
}

TEST(RuntimeToolsTest, ToolsAnswerFromTheCatalogueAndTheEpisode) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  Episode ep("drawer-exchange", "task/open-drawer", lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  const json tools = session.DescribeTools();
  ASSERT_EQ(tools.size(), 6u);
  for (const auto& t : tools) EXPECT_TRUE(t.at("schema").is_object()) << t.at("name");

  const auto cat = session.Request("catalogue", json::object());
  ASSERT_TRUE(cat.ok);
  EXPECT_EQ(cat.value.at("skills").at(1).at("name"), "red_to_pad");
  EXPECT_EQ(cat.value.at("skills").at(1).at("policies").at(0).at("verification").at("passed"), 10);

  const auto contract = session.Request("read_contract", {{"policy", "red_to_pad.planner"}});
  ASSERT_TRUE(contract.ok);
  for (const char* key : {"d", "h", "s", "v", "usage", "args_schema"}) EXPECT_TRUE(contract.value.contains(key)) << key;
  EXPECT_EQ(contract.value.at("h").at("predecessor"), "drawer_open");
  EXPECT_EQ(contract.value.at("h").at("successor"), "blue_to_drawer");

  const auto obs = session.Request("observe", {{"observation", false}});
  ASSERT_TRUE(obs.ok);
  EXPECT_FALSE(obs.value.contains("observation"));
  EXPECT_EQ(obs.value.at("goal"), json::array({"drawer_open"}));
  EXPECT_FALSE(obs.value.at("predicates").at("drawer_open").get<bool>());

  const json call = {{"policy", "drawer_open.planner"},
                     {"duration", 300},
                     {"stop_when", json::parse(R"([[{"metric":"drawer_open","op":"==","value":1}]])")}};
  const auto out = session.Request("call_policy", call);
  ASSERT_TRUE(out.ok) << out.error.ToString();
  EXPECT_EQ(out.value.at("stop_reason"), "goal");  // the case's goal is the stop condition
  EXPECT_TRUE(out.value.at("goal_holds").get<bool>());
  const auto refused = session.Request("call_policy", call);
  ASSERT_FALSE(refused.ok);
  EXPECT_EQ(refused.error.rule, "episode-finished");

  EXPECT_TRUE(session.Request("notebook", {{"append", "first"}}).ok);
  const auto notes = session.Request("notebook", {{"append", "second"}});
  EXPECT_EQ(notes.value.at("notes"), json::array({"first", "second"}));
  const auto fin = session.Request("finish", {{"reason", "done"}});
  ASSERT_TRUE(fin.ok);
  EXPECT_TRUE(fin.value.at("goal_reached").get<bool>());
  EXPECT_TRUE(session.finished());
  const auto after = session.Request("observe", json::object());
  EXPECT_EQ(after.error.rule, "session-finished");
  EXPECT_EQ(session.requests(), 9);
}

TEST(RuntimeToolsTest, TheRequestCapHolds) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  Episode ep("drawer-exchange", "task/open-drawer", lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  for (int i = 0; i < 200; ++i) {
    const auto r = session.Request(i % 2 ? "observe" : "notebook", i % 2 ? json::object() : json{{"append", "n"}});
    if (i < 128) {
      EXPECT_TRUE(r.ok) << i << ": " << r.error.ToString();
    } else {
      ASSERT_FALSE(r.ok) << i;
      EXPECT_EQ(r.error.rule, "request-limit");
      EXPECT_NE(r.error.message.find("128"), std::string::npos);
    }
  }
  EXPECT_EQ(session.requests(), 200);  // every request is in the transcript
  EXPECT_EQ(session.notes().size(), 64u);
  EXPECT_EQ(session.requests_left(), 0);

  // The composer stops when its budget cannot hold another call.
  Episode ep2("drawer-exchange", "task/red-to-pad", lib.policies);
  SessionOptions small;
  small.max_requests = 6;
  RuntimeSession s2(*ep2.executor, lib.catalogue, small);
  const ComposerResult r = Compose(s2);
  EXPECT_FALSE(r.goal_reached);
  EXPECT_LE(s2.requests(), 6);
  EXPECT_EQ(r.calls, 1);
  EXPECT_EQ(r.finish_reason.rfind("request budget spent", 0), 0u) << r.finish_reason;
  APPL_EXPECT_THROWS_MESSAGE(RuntimeSession(*ep2.executor, lib.catalogue, SessionOptions{0}), Error,
                             "max_requests = 0: must be >= 1");
}

// A request that breaks exactly one rule (or names no tool), drawn at random.
std::pair<std::string, json> MalformedRequest(std::mt19937& rng) {
  auto pick = [&](int n) { return static_cast<int>(rng() % n); };
  const json good_call = {{"policy", "drawer_open.planner"},
                          {"args", json::object()},
                          {"duration", 50},
                          {"stop_when", json::parse(R"([[{"metric":"drawer_disp","op":">","value":0.01}]])")}};
  const std::vector<json> junk = {nullptr, 1, -3.5, "x", json::array(), json::array({1, 2}), true, json::object()};
  switch (pick(9)) {
    case 0: {
      const std::vector<std::string> names = {"", "Observe", "call", "catalogue ", "rm -rf", "finish\n", "notebooks"};
      return {names[pick(names.size())], json::object()};
    }
    case 1: {  // arguments that are not an object, or with an unknown key
      const std::vector<std::string> tools = {"catalogue", "read_contract", "observe", "call_policy", "notebook", "finish"};
      const std::string t = tools[pick(tools.size())];
      if (pick(2)) return {t, json{{"zzz", junk[pick(junk.size())]}}};
      json j = junk[pick(junk.size() - 1)];  // never {} (valid for some tools)
      return {t, j};
    }
    case 2:
      return {"read_contract", pick(2) ? json{{"policy", "drawer_open.B0"}} : json{{"policy", junk[pick(4)]}}};
    case 3:
      return {"observe", json{{"observation", pick(2) ? json("yes") : json(1)}}};
    case 4:
      return {"notebook", pick(2) ? json{{"append", ""}} : json{{"append", std::string(2001, 'a')}}};
    case 5:
      return {"finish", pick(2) ? json::object() : json{{"reason", pick(2) ? junk[pick(3)] : json("")}}};
    default: {  // a call with one field broken
      json c = good_call;
      switch (pick(9)) {
        case 0: c["policy"] = pick(2) ? json("planner") : json("red_to_pad.B0"); break;
        case 1: c["duration"] = std::vector<int>{0, -1, 301, 100000}[pick(4)]; break;
        case 2: c["duration"] = std::vector<json>{nullptr, -3.5, 2.5, "50", json::array(), true}[pick(6)]; break;
        case 3: c["args"] = json{{"goal", {"drawer_open"}}}; break;
        case 4: c["stop_when"][0][0]["metric"] = "drawer_speed"; break;
        case 5: c["stop_when"][0][0]["op"] = "=>"; break;
        case 6: c["stop_when"][0][0]["reference"] = "call_start"; break;
        case 7: c.erase("duration"); break;
        default: c["extra"] = junk[pick(junk.size())]; break;
      }
      return {"call_policy", c};
    }
  }
}

TEST(RuntimeToolsTest, MalformedRequestsAreAnsweredAndLeaveTheEpisodeUntouched) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  Episode ep("drawer-exchange", "task/red-to-pad", lib.policies);
  SessionOptions opt;
  opt.max_requests = 1000;
  RuntimeSession session(*ep.executor, lib.catalogue, opt);
  // Move the episode first, so a refused call could disturb a running controller.
  const json call = {{"policy", "drawer_open.planner"}, {"duration", 20}};
  ASSERT_TRUE(session.Request("call_policy", call).ok);
  const std::vector<double> state = ep.env.GetState();
  const int steps = ep.executor->steps();
  std::mt19937 rng(1234);
  std::set<std::string> rules;
  for (int i = 0; i < 600; ++i) {
    const auto [tool, args] = MalformedRequest(rng);
    const agent::ToolResult r = session.Request(tool, args);
    ASSERT_FALSE(r.ok) << i << ": " << tool << " " << args.dump();
    EXPECT_FALSE(r.error.field.empty());
    EXPECT_FALSE(r.error.rule.empty());
    EXPECT_FALSE(r.error.message.empty());
    rules.insert(r.error.rule);
    ASSERT_EQ(ep.env.GetState(), state) << i << ": " << tool << " " << args.dump();  // bit for bit
  }
  EXPECT_EQ(ep.executor->steps(), steps);
  EXPECT_TRUE(session.notes().empty());
  EXPECT_FALSE(session.finished());
  for (const char* rule : {"unknown-tool", "unknown-policy", "unknown-metric", "schema-additional-property", "schema-enum",
                           "schema-type", "schema-maximum", "schema-required", "schema-max-length", "schema-min-length"})
    EXPECT_TRUE(rules.count(rule)) << rule << " not among " << ::testing::PrintToString(rules);
  // The running controller survived the refusals: the same call continues it.
  const auto again = session.Request("call_policy", call);
  ASSERT_TRUE(again.ok);
  EXPECT_TRUE(again.value.at("continued").get<bool>());
}

TEST(RuntimeToolsTest, TheTranscriptRoundTrips) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  Episode ep("drawer-exchange", "task/open-drawer", lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  const ComposerResult r = Compose(session);
  ASSERT_TRUE(r.goal_reached);
  session.Request("observe", json{{"bad", 1}});  // a refusal is recorded too
  const std::string text = TranscriptToJsonl(session.transcript());
  const std::vector<TranscriptEntry> back = TranscriptFromJsonl(text);
  ASSERT_EQ(back.size(), session.transcript().size());
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].turn, static_cast<int>(i) + 1);
    EXPECT_EQ(back[i].ToJson(), session.transcript()[i].ToJson()) << i;
  }
  EXPECT_EQ(TranscriptToJsonl(back), text);
  EXPECT_EQ(back.front().tool, "catalogue");
  EXPECT_EQ(back[back.size() - 2].tool, "finish");
  EXPECT_FALSE(back.back().result.ok);
  APPL_EXPECT_THROWS_MESSAGE(TranscriptFromJsonl(text + "{\"turn\": 1}\n"), Error,
                             "transcript line " + std::to_string(back.size() + 1));
}

struct Composed {
  ComposerResult result;
  std::vector<std::string> notes;
};

Composed ComposeCase(const std::string& task, const std::string& case_id, const TestLibrary& lib) {
  Episode ep(task, case_id, lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  Composed c{Compose(session), session.notes()};
  EXPECT_TRUE(session.finished());
  EXPECT_EQ(c.result.goal_reached, tasks::panda::GoalHolds(ep.env, ep.spec.goal)) << case_id;
  EXPECT_EQ(static_cast<int>(c.notes.size()), c.result.calls) << "one reasoning note per call";
  return c;
}

using Calls = std::vector<std::string>;

TEST(ComposerTest, ReachesDrawerExchangeGoals) {
  const TestLibrary lib = PlannerLibrary("drawer-exchange");
  // Sub-goals in dependency order: the drawer first, then the block that needs it.
  Composed c = ComposeCase("drawer-exchange", "task/red-to-pad", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"drawer_open.planner", "red_to_pad.planner"}));
  EXPECT_NE(c.notes[1].find("red_to_pad achieves {red_on_pad}"), std::string::npos) << c.notes[1];
  // success is blue_to_drawer's criterion; its entry needs red_on_pad, which holds here.
  c = ComposeCase("drawer-exchange", "task/resume-red-on-pad", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"blue_to_drawer.planner"}));
  // red_lifted is no skill's criterion: red_to_pad passes through it.
  c = ComposeCase("drawer-exchange", "task/lift-red", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"drawer_open.planner", "red_to_pad.planner"}));
  // A new composition: red_to_pad would undo red_in_drawer, so blue_to_drawer is called
  // without its demonstrated predecessor.
  c = ComposeCase("drawer-exchange", "composition/store-blue-keep-red", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"drawer_open.planner", "blue_to_drawer.planner"}));
}

TEST(ComposerTest, SwitchesFromAFailingPolicyAndRestoresRegressions) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  AddBadPolicyFirst(lib, "drawer_open", std::make_unique<appl::testing::HoldStill>("drawer_open.still"));
  // A policy of red_to_pad that closes the drawer instead: a regression of drawer_open.
  AddBadPolicyFirst(lib, "red_to_pad",
                    MakeFixedGoalPlanner(Task("drawer-exchange"), "red_to_pad.closer", {"drawer_closed"}));
  const Composed c = ComposeCase("drawer-exchange", "task/red-to-pad", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"drawer_open.still", "drawer_open.still", "drawer_open.planner",
                                    "red_to_pad.closer", "drawer_open.planner", "red_to_pad.closer",
                                    "drawer_open.planner", "red_to_pad.planner"}));
  EXPECT_EQ(c.result.switches, 2);
  EXPECT_EQ(c.result.regressions, 2);
  EXPECT_NE(c.notes[2].find("switching to drawer_open.planner"), std::string::npos) << c.notes[2];
  EXPECT_NE(c.notes[4].find("regression: drawer_open held and was lost"), std::string::npos) << c.notes[4];
}

TEST(ComposerTest, ReachesBufferExchangeGoals) {
  const TestLibrary lib = PlannerLibrary("buffer-exchange");
  Composed c = ComposeCase("buffer-exchange", "task/resume-blue-placed", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"red_to_blue_region.planner"}));
  c = ComposeCase("buffer-exchange", "task/prefix-hold-blue", lib);
  EXPECT_TRUE(c.result.goal_reached);
  EXPECT_EQ(c.result.called, (Calls{"red_to_buffer.planner", "blue_to_red_region.planner"}));
  c = ComposeCase("buffer-exchange", "composition/red-to-blue-region", lib);
  EXPECT_TRUE(c.result.goal_reached) << c.result.finish_reason;
}

TEST(ComposerTest, FinishesWhenNothingIsLeftToTry) {
  // drawer_closed is no skill's criterion and no skill passes through it.
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  const Composed c = ComposeCase("drawer-exchange", "composition/store-blue-keep-red-close", lib);
  EXPECT_FALSE(c.result.goal_reached);
  EXPECT_EQ(c.result.finish_reason.rfind("nothing left to try for {drawer_closed}", 0), 0u) << c.result.finish_reason;
}

// drawer-exchange's planner library with four policies for drawer_open, like a built
// library's B0 and A1-A3: the planner and three that hold still.
TestLibrary FourPolicyLibrary() {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  for (const char* name : {"drawer_open.A3", "drawer_open.A2", "drawer_open.B0"})
    AddBadPolicyFirst(lib, "drawer_open", std::make_unique<appl::testing::HoldStill>(name));
  for (auto& s : lib.catalogue.skills)
    for (auto& p : s.policies) {
      p.passed = p.name == "drawer_open.planner" ? 11 : 3;
      p.usage = "usage of " + p.name;
      p.description = "prior of " + p.name;
    }
  return lib;
}

const CatalogueSkill& SkillOf(const Catalogue& c, const std::string& name) {
  const CatalogueSkill* s = c.FindSkill(name);
  if (s == nullptr) throw Error("no skill " + name);
  return *s;
}

TEST(ViewsTest, EachViewShowsWhatItShouldAndItsPoliciesRunTheLibrarys) {
  const TestLibrary lib = FourPolicyLibrary();
  const CatalogueSkill& full_open = SkillOf(lib.catalogue, "drawer_open");
  ASSERT_EQ(full_open.policies.size(), 4u);

  const LibraryView full = MakeView(lib.catalogue, lib.policies, InterfaceView::kFull);
  EXPECT_EQ(full.catalogue.ToJson(), lib.catalogue.ToJson());
  for (const auto& [view_name, real] : full.stands_for) EXPECT_EQ(view_name, real);

  const LibraryView blind = MakeView(lib.catalogue, lib.policies, InterfaceView::kNoInterface, 7);
  const CatalogueSkill& open = SkillOf(blind.catalogue, "drawer_open");
  EXPECT_TRUE(open.criterion.empty() && open.entry.empty() && open.exit.empty() && open.description.empty() &&
              open.handoff.empty());
  EXPECT_EQ(open.order, full_open.order);
  std::set<std::string> real;
  for (size_t i = 0; i < open.policies.size(); ++i) {
    const CataloguePolicy& p = open.policies[i];
    EXPECT_EQ(p.name, std::string("drawer_open.") + static_cast<char>('A' + i));
    EXPECT_EQ(p.runs, 0);
    EXPECT_TRUE(p.prior.empty() && p.usage.empty() && p.description.empty());
    real.insert(blind.stands_for.at(p.name));
  }
  EXPECT_EQ(real, (std::set<std::string>{"drawer_open.B0", "drawer_open.A2", "drawer_open.A3", "drawer_open.planner"}));
  // The labels are drawn from the seed: the same seed, the same labels.
  EXPECT_EQ(MakeView(lib.catalogue, lib.policies, InterfaceView::kNoInterface, 7).stands_for, blind.stands_for);
  EXPECT_NE(MakeView(lib.catalogue, lib.policies, InterfaceView::kNoInterface, 8).stands_for, blind.stands_for);

  const LibraryView no_prior = MakeView(lib.catalogue, lib.policies, InterfaceView::kNoPrior, 7);
  const CatalogueSkill& np = SkillOf(no_prior.catalogue, "drawer_open");
  EXPECT_EQ(np.criterion, full_open.criterion);
  EXPECT_TRUE(np.entry.empty() && np.description.empty() && np.handoff.empty());
  for (const auto& p : np.policies) {
    const auto [skill, original] = lib.catalogue.FindPolicy(no_prior.stands_for.at(p.name));
    ASSERT_NE(original, nullptr);
    EXPECT_EQ(p.passed, original->passed) << p.name;
    EXPECT_EQ(p.runs, original->runs) << p.name;
    EXPECT_TRUE(p.usage.empty() && p.description.empty());
  }

  const LibraryView unverified = MakeView(lib.catalogue, lib.policies, InterfaceView::kNoVerification);
  const CatalogueSkill& nv = SkillOf(unverified.catalogue, "drawer_open");
  ASSERT_EQ(nv.policies.size(), 3u);  // B0 left out
  for (const auto& p : nv.policies) {
    EXPECT_NE(p.name, "drawer_open.B0");
    EXPECT_EQ(p.runs, 0);
    EXPECT_TRUE(p.usage.empty());
    EXPECT_EQ(p.description, "prior of " + p.name);
  }
  EXPECT_EQ(nv.entry, full_open.entry);
  EXPECT_EQ(SkillOf(unverified.catalogue, "red_to_pad").policies.size(), 1u);

  // A view's label runs the library policy it stands for: the composer reaches the goal
  // through the labels (no-prior keeps criteria and verification, so it picks the planner).
  Episode ep("drawer-exchange", "task/open-drawer", no_prior.policies);
  RuntimeSession session(*ep.executor, no_prior.catalogue);
  const ComposerResult r = Compose(session);
  EXPECT_TRUE(r.goal_reached) << r.finish_reason;
  ASSERT_EQ(r.called.size(), 1u);
  EXPECT_EQ(no_prior.stands_for.at(r.called[0]), "drawer_open.planner");

  APPL_EXPECT_THROWS_MESSAGE(ParseView("no-hl"), Error,
                             "interface view 'no-hl': unknown (known: full, no-interface, no-prior, no-verification)");
  exec::PolicySet missing;
  APPL_EXPECT_THROWS_MESSAGE(MakeView(lib.catalogue, missing, InterfaceView::kFull), Error,
                             "the catalogue's policy 'drawer_open.B0' is not among the callables");
}

TEST(ComposerTest, WithoutCriteriaItCallsEachSkillOnceInOrder) {
  // The no-interface view: nothing to plan with, so rule 8 calls the skills in order.
  const TestLibrary lib = PlannerLibrary("drawer-exchange");
  const LibraryView blind = MakeView(lib.catalogue, lib.policies, InterfaceView::kNoInterface);
  Episode ep("drawer-exchange", "task/red-to-pad", blind.policies);
  RuntimeSession session(*ep.executor, blind.catalogue);
  const ComposerResult r = Compose(session);
  EXPECT_TRUE(r.goal_reached) << r.finish_reason;
  EXPECT_EQ(r.called, (Calls{"drawer_open.A", "red_to_pad.A"}));
  EXPECT_NE(session.notes()[0].find("exit criterion is unknown"), std::string::npos) << session.notes()[0];
  EXPECT_NE(session.notes()[0].find("no stop condition"), std::string::npos) << session.notes()[0];
}

TEST(ComposerTest, TheFixedOrderRuleFollowsTheDemonstrationAndMissesNewCompositions) {
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  AddBadPolicyFirst(lib, "drawer_open", std::make_unique<appl::testing::HoldStill>("drawer_open.still"));
  // Skills whose criterion holds end their call after one step; the failing policy is
  // called twice, then the skill's next one.
  Episode ep("drawer-exchange", "task/red-to-pad", lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  ComposerResult r = ComposeFixedOrder(session);
  EXPECT_TRUE(r.goal_reached) << r.finish_reason;
  EXPECT_EQ(r.called, (Calls{"drawer_open.still", "drawer_open.still", "drawer_open.planner", "red_to_pad.planner"}));
  EXPECT_EQ(r.switches, 1);
  EXPECT_EQ(r.finish_reason, "the goal holds");
  // Keeping red in the drawer is no demonstrated order: red_to_pad takes it out.
  const TestLibrary plain = PlannerLibrary("drawer-exchange");
  Episode ep2("drawer-exchange", "composition/store-blue-keep-red", plain.policies);
  RuntimeSession s2(*ep2.executor, plain.catalogue);
  r = ComposeFixedOrder(s2);
  EXPECT_FALSE(r.goal_reached);
  EXPECT_EQ(r.called, (Calls{"drawer_open.planner", "red_to_pad.planner", "blue_to_drawer.planner"}));
  EXPECT_EQ(r.finish_reason, "every skill was called in demonstrated order");
  FixedOrderOptions bad;
  bad.duration = 301;
  APPL_EXPECT_THROWS_MESSAGE(bad.Validate(), Error, "fixed order: duration = 301: must lie in [1, 300]");
}

// A callable that reports a fixed applicability verdict and otherwise acts as `inner`.
class FixedApplicability final : public exec::CallablePolicy {
 public:
  FixedApplicability(std::unique_ptr<exec::CallablePolicy> inner, bool inside)
      : inner_(std::move(inner)), inside_(inside) {}
  const std::string& name() const override { return inner_->name(); }
  const json& args_schema() const override { return inner_->args_schema(); }
  std::unique_ptr<tasks::Controller> Bind(const json& args, const tasks::Env& env) const override {
    return inner_->Bind(args, env);
  }
  json Applicability(const tasks::Env&, const json& args) const override {
    // A call naming another object flips the verdict (what read_contract's args ask).
    const bool other = args.is_object() && args.contains("object");
    return {{"inside", other ? !inside_ : inside_}, {"worst_name", "tcp_to_handle[0]"}};
  }

 private:
  std::unique_ptr<exec::CallablePolicy> inner_;
  bool inside_;
};

TEST(ComposerTest, PrefersAVerifiedPolicyWhoseApplicabilityCheckAdmitsTheState) {
  // drawer_open: a hold-still policy verified 12/12 whose check says outside, and the
  // planner (10/12) whose check says inside.  Both show a support in the catalogue.
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  exec::PolicySet policies;
  for (const auto& s : lib.catalogue.skills)
    for (const auto& p : s.policies)
      policies.Add(std::make_unique<FixedApplicability>(
          MakeFixedGoalPlanner(Task("drawer-exchange"), p.name, PlannerGoalOf(Task("drawer-exchange"), s)), true));
  lib.policies = std::move(policies);
  AddBadPolicyFirst(lib, "drawer_open",
                    std::make_unique<FixedApplicability>(std::make_unique<appl::testing::HoldStill>("drawer_open.still"),
                                                         false));
  for (auto& s : lib.catalogue.skills)
    for (auto& p : s.policies) p.support = json::object();
  Episode ep("drawer-exchange", "task/open-drawer", lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  const ComposerResult r = Compose(session);
  EXPECT_TRUE(r.goal_reached) << r.finish_reason;
  EXPECT_EQ(r.called, (Calls{"drawer_open.planner"}));
  EXPECT_NE(session.notes()[0].find("applicability now: drawer_open.still outside (worst tcp_to_handle[0]), "
                                    "drawer_open.planner inside"),
            std::string::npos)
      << session.notes()[0];
  // read_contract reports the check; a catalogue that shows no support reports null.
  EXPECT_EQ(session.transcript()[2].tool, "read_contract");
  EXPECT_FALSE(session.transcript()[2].result.value.at("applicability").at("inside").get<bool>());
  // read_contract's args reach the check; a non-object is refused by the tool's schema.
  Episode again("drawer-exchange", "task/open-drawer", lib.policies);
  RuntimeSession fresh(*again.executor, lib.catalogue);
  const auto asked = fresh.Request("read_contract", {{"policy", "drawer_open.still"}, {"args", {{"object", "blue"}}}});
  ASSERT_TRUE(asked.ok) << asked.ToJson().dump();
  EXPECT_TRUE(asked.value.at("applicability").at("inside").get<bool>()) << asked.value.dump();
  EXPECT_FALSE(fresh.Request("read_contract", {{"policy", "drawer_open.still"}, {"args", 3}}).ok);
}

TEST(SummarizeSessionTest, ReadsTheComposersCountsBackFromTheTranscript) {
  // What the LLM agent's outcomes are built from, checked against the composer's own
  // bookkeeping on an episode with two switches and two regressions.
  TestLibrary lib = PlannerLibrary("drawer-exchange");
  AddBadPolicyFirst(lib, "drawer_open", std::make_unique<appl::testing::HoldStill>("drawer_open.still"));
  AddBadPolicyFirst(lib, "red_to_pad",
                    MakeFixedGoalPlanner(Task("drawer-exchange"), "red_to_pad.closer", {"drawer_closed"}));
  Episode ep("drawer-exchange", "task/red-to-pad", lib.policies);
  RuntimeSession session(*ep.executor, lib.catalogue);
  const ComposerResult composed = Compose(session);
  const ComposerResult read = SummarizeSession(session);
  EXPECT_EQ(read.called, composed.called);
  EXPECT_EQ(read.calls, composed.calls);
  EXPECT_EQ(read.switches, 2);
  EXPECT_EQ(read.regressions, 2);
  EXPECT_EQ(read.goal_reached, composed.goal_reached);
  EXPECT_EQ(read.episode_steps, composed.episode_steps);
  EXPECT_EQ(read.finish_reason, composed.finish_reason);
}

// The LLM runtime agent against a scripted local endpoint (agent/test/llm_wire.h).
class LlmAgentTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("appl_llm_agent_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  LlmAgentOptions Options(const std::string& base_url, const std::string& name) {
    LlmAgentOptions o;
    o.llm.base_url = base_url;
    o.llm.model = "test-model";
    o.llm.request_timeout_s = 5;
    o.llm.connect_timeout_s = 2;
    o.llm.max_retries = 0;
    o.transcript = root_ / (name + ".llm.jsonl");
    return o;
  }

  fs::path root_;
  TestLibrary lib_ = PlannerLibrary("drawer-exchange");
};

namespace wire = agent::llm_testing;

json Step(const std::string& tool, const json& args, int k) {
  return wire::Call("call_" + std::to_string(k), tool, args);
}

// catalogue, observe, one call of the drawer's policy until the drawer is open, finish.
std::vector<wire::Scripted> OpenDrawerScript() {
  const json call = {{"policy", "drawer_open.planner"},
                     {"duration", 200},
                     {"stop_when", {{{{"metric", "drawer_open"}, {"op", "=="}, {"value", 1}}}}}};
  return {wire::Reply({Step("catalogue", json::object(), 0), Step("observe", {{"observation", false}}, 1)}),
          wire::Reply({Step("read_contract", {{"policy", "drawer_open.planner"}}, 2)}),
          wire::Text("The drawer must be opened first."),
          wire::Reply({Step("call_policy", call, 3)}),
          wire::Reply({Step("finish", {{"reason", "the drawer is open"}}, 4)})};
}

TEST_F(LlmAgentTest, ComposesThroughTheToolsAndReplaysOffline) {
  std::vector<TranscriptEntry> live_tools;
  ComposerResult live;
  {
    wire::ScriptServer server(OpenDrawerScript());
    Episode ep("drawer-exchange", "task/open-drawer", lib_.policies);
    RuntimeSession session(*ep.executor, lib_.catalogue);
    const LlmAgentRun run =
        ComposeWithLlm(session, "drawer-exchange", ep.spec.description, Options(server.base_url(), "live"));
    EXPECT_EQ(run.stop_reason, "finish") << run.stop_detail;
    EXPECT_TRUE(run.result.goal_reached);
    EXPECT_EQ(run.result.called, (Calls{"drawer_open.planner"}));
    EXPECT_EQ(run.result.finish_reason, "the drawer is open");
    EXPECT_EQ(run.model_requests, 5);
    EXPECT_EQ(run.tool_calls, 5);
    EXPECT_EQ(session.requests(), 5);
    const auto received = server.received();
    ASSERT_EQ(received.size(), 5u);
    for (const auto& r : received) {
      const json body = r.Json();
      wire::ExpectPaired(body.at("messages"));
      EXPECT_EQ(body.at("messages")[0].at("content"), RuntimePrompt());
      const std::string facts = body.at("messages")[1].at("content");
      EXPECT_NE(facts.find("Instruction: " + ep.spec.description), std::string::npos) << facts;
      EXPECT_NE(facts.find("must all hold at once: drawer_open"), std::string::npos) << facts;
      EXPECT_EQ(body.at("tools").size(), 6u);
    }
    // The reply without a tool call was answered with a nudge naming the requests left.
    const json third = received[3].Json().at("messages");
    EXPECT_NE(third.back().at("content").get<std::string>().find("125 requests are left"), std::string::npos)
        << third.back();
    EXPECT_NE(received[4].Json().at("messages")[1].at("content").get<std::string>().find("goal holds: yes"),
              std::string::npos);
    live_tools = session.transcript();
    live = run.result;
    EXPECT_FALSE(fs::exists(root_ / "live.llm.jsonl.partial"));
  }
  // Offline: the recording answers every request; the episode is the same one.
  Episode ep("drawer-exchange", "task/open-drawer", lib_.policies);
  RuntimeSession session(*ep.executor, lib_.catalogue);
  LlmAgentOptions o = Options("http://127.0.0.1:9/v1", "replayed");
  o.replay = root_ / "live.llm.jsonl";
  const LlmAgentRun run = ComposeWithLlm(session, "drawer-exchange", ep.spec.description, o);
  EXPECT_EQ(run.replayed, 5);
  EXPECT_EQ(run.attempts, 0);
  EXPECT_EQ(run.result.called, live.called);
  EXPECT_EQ(run.result.episode_steps, live.episode_steps);
  EXPECT_EQ(TranscriptToJsonl(session.transcript()), TranscriptToJsonl(live_tools));
  // Another episode's requests differ from the recording: a loud divergence.
  Episode other("drawer-exchange", "task/lift-red", lib_.policies);
  RuntimeSession other_session(*other.executor, lib_.catalogue);
  o.transcript = root_ / "diverged.llm.jsonl";
  APPL_EXPECT_THROWS_MESSAGE(ComposeWithLlm(other_session, "drawer-exchange", other.spec.description, o),
                     agent::LlmReplayDivergence, "request");
}

TEST_F(LlmAgentTest, AnIdleModelEndsTheConversationAndTheAgentFinishes) {
  wire::ScriptServer server({wire::Text("thinking"), wire::Text("still thinking"), wire::Text("done?")});
  Episode ep("drawer-exchange", "task/open-drawer", lib_.policies);
  RuntimeSession session(*ep.executor, lib_.catalogue);
  const LlmAgentRun run = ComposeWithLlm(session, "drawer-exchange", ep.spec.description, Options(server.base_url(), "idle"));
  EXPECT_EQ(run.stop_reason, "idle");
  EXPECT_TRUE(session.finished());
  EXPECT_EQ(run.result.calls, 0);
  EXPECT_FALSE(run.result.goal_reached);
  EXPECT_NE(session.finish_reason().find("the agent stopped (idle)"), std::string::npos) << session.finish_reason();
  ASSERT_EQ(session.requests(), 1);  // only the finish the agent made itself
}

TEST_F(LlmAgentTest, TheEpisodesRequestCapEndsTheConversationAndOnlyTheLastTurnsAreSent) {
  std::vector<wire::Scripted> script;
  for (int k = 0; k < 12; ++k) script.push_back(wire::Reply({Step("observe", {{"observation", false}}, k)}));
  wire::ScriptServer server(script);
  Episode ep("drawer-exchange", "task/open-drawer", lib_.policies);
  SessionOptions so;
  so.max_requests = 9;
  RuntimeSession session(*ep.executor, lib_.catalogue, so);
  const LlmAgentRun run = ComposeWithLlm(session, "drawer-exchange", ep.spec.description, Options(server.base_url(), "cap"));
  EXPECT_EQ(run.stop_reason, "request-limit");
  EXPECT_EQ(run.model_requests, 9);
  EXPECT_EQ(session.requests(), 9);
  EXPECT_FALSE(session.finished());  // no request was left for finish
  // The ninth request: system, facts, and the last six turns (one call and its result each).
  const json last = server.received().back().Json().at("messages");
  EXPECT_EQ(last.size(), 2u + 6 * 2);
  EXPECT_NE(last[1].at("content").get<std::string>().find("2 earlier turns were left out"), std::string::npos);
}

}  // namespace
}  // namespace appl::runtime
