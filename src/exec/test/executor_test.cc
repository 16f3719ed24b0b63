// The executor's call semantics on a long-horizon task (drawer-exchange) with the task's
// planner as the called policy: queue continuation and replanning, stop groups with both
// references, the goal interrupt, the episode cap, policy failures, every kind of bad
// call, and a fuzz run of 10,000 random and malformed calls.
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <random>
#include <set>

#include "appl/core/error.h"
#include "appl/exec/executor.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"
#include "appl/testing/tiny_policy.h"

namespace appl::exec {
namespace {
using json = nlohmann::json;
using tasks::panda::LongHorizonTask;
using tasks::panda::PandaEnv;

const LongHorizonTask& T() { return tasks::panda::FindLongHorizonTask("drawer-exchange"); }

PolicySet Planners() {
  PolicySet set;
  set.Add(MakePlannerPolicy(T()));
  return set;
}

json PlannerCall(std::vector<std::string> goal, int duration, json stop_when = json::array()) {
  return {{"policy", "planner"}, {"args", {{"goal", goal}}}, {"duration", duration}, {"stop_when", stop_when}};
}

TEST(ExecutorTest, RepeatedCallsContinueOneControllerBitForBit) {
  // The planner driven directly until its goal holds ...
  PandaEnv direct(T(), T().NominalLayout());
  auto planner = T().MakePlanner({"drawer_open"});
  planner->Reset(direct);
  while (!direct.Predicate("drawer_open") && direct.step_count() < 2000) direct.Step(planner->Act(direct));
  ASSERT_TRUE(direct.Predicate("drawer_open"));

  // ... and through the executor in calls of 37 steps with the same arguments.
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  Executor ex(env, policies, {"drawer_open"});
  int calls = 0;
  CallOutcome o;
  do {
    o = ex.Call(PlannerCall({"drawer_open"}, 37));
    ASSERT_TRUE(o.ok) << o.error.ToString();
    EXPECT_EQ(o.continued, calls > 0);
    ++calls;
  } while (o.reason == StopReason::kDuration);
  EXPECT_EQ(o.reason, StopReason::kGoal);
  EXPECT_TRUE(ex.goal_reached());
  EXPECT_EQ(ex.goal_step(), direct.step_count());
  EXPECT_EQ(ex.steps(), direct.step_count());
  EXPECT_GT(calls, 1);
  EXPECT_EQ(env.GetState(), direct.GetState());  // bit for bit
}

TEST(ExecutorTest, OtherArgumentsReplanAndTheSameContinue) {
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  Executor ex(env, policies, {"success"});
  EXPECT_FALSE(ex.Call(PlannerCall({"drawer_open"}, 5)).continued);
  EXPECT_TRUE(ex.Call(PlannerCall({"drawer_open"}, 5)).continued);
  // another duration or stop condition is still the same policy call
  EXPECT_TRUE(ex.Call(PlannerCall({"drawer_open"}, 3, json::parse(R"([[{"metric":"red_lift","op":">","value":1}]])")))
                  .continued);
  EXPECT_FALSE(ex.Call(PlannerCall({"drawer_open", "red_lifted"}, 5)).continued);
  EXPECT_FALSE(ex.Call(PlannerCall({"drawer_open"}, 5)).continued);
  EXPECT_EQ(ex.steps(), 23);
  EXPECT_EQ(ex.calls(), 5);
}

TEST(ExecutorTest, StopGroupsFireWhenAllTheirConditionsHold) {
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  Executor ex(env, policies, {"success"});
  // An absolute condition that already holds fires after the first step.
  CallOutcome o = ex.Call(PlannerCall({"drawer_open"}, 100, json::parse(R"([[{"metric":"drawer_disp","op":">=","value":-1}]])")));
  ASSERT_TRUE(o.ok) << o.error.ToString();
  EXPECT_EQ(o.reason, StopReason::kStopGroup);
  EXPECT_EQ(o.group, 0);
  EXPECT_EQ(o.steps, 1);

  // A group fires only when all of its conditions hold: group 0 never does (red_lift
  // stays far below 1 m while the drawer opens), group 1 fires once the drawer has moved
  // 1 cm since the call began.
  const json groups = json::parse(R"([
      [{"metric":"drawer_disp","op":">","value":0.0},{"metric":"red_lift","op":">","value":1.0}],
      [{"metric":"drawer_disp","op":">","value":0.01,"reference":"invocation_start"}]])");
  o = ex.Call(PlannerCall({"drawer_open"}, 300, groups));
  ASSERT_TRUE(o.ok) << o.error.ToString();
  ASSERT_EQ(o.reason, StopReason::kStopGroup);
  EXPECT_EQ(o.group, 1);
  const MetricRange& disp = o.metric_ranges.at("drawer_disp");
  EXPECT_GT(disp.end - disp.start, 0.01);
  EXPECT_LE(disp.min, disp.start);
  EXPECT_GE(disp.max, disp.end);
  EXPECT_DOUBLE_EQ(disp.end, env.Metric("drawer_disp"));
  EXPECT_DOUBLE_EQ(o.state.at("metrics").at("drawer_disp").get<double>(), env.Metric("drawer_disp"));

  // Now the same 1 cm again, measured from this call's start: more steps than an
  // absolute 1 cm (which already holds and fires at once).
  const int before = ex.steps();
  o = ex.Call(PlannerCall({"drawer_open"}, 300, json::parse(R"([[{"metric":"drawer_disp","op":">","value":0.01,"reference":"invocation_start"}]])")));
  ASSERT_EQ(o.reason, StopReason::kStopGroup);
  EXPECT_GT(o.steps, 1);
  EXPECT_EQ(ex.steps(), before + o.steps);
  o = ex.Call(PlannerCall({"drawer_open"}, 300, json::parse(R"([[{"metric":"drawer_disp","op":">","value":0.01}]])")));
  EXPECT_EQ(o.steps, 1);

  // Predicates read as 1/0.
  o = ex.Call(PlannerCall({"drawer_open"}, 300, json::parse(R"([[{"metric":"drawer_open","op":"==","value":1}]])")));
  ASSERT_EQ(o.reason, StopReason::kStopGroup);
  EXPECT_TRUE(env.Predicate("drawer_open"));
}

TEST(ExecutorTest, TheGoalEndsTheEpisodeAndLaterCallsAreRefused) {
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  Executor ex(env, policies, {"drawer_open"});
  CallOutcome o;
  for (int k = 0; k < 20 && !ex.finished(); ++k) o = ex.Call(PlannerCall({"drawer_open", "red_lifted"}, 300));
  ASSERT_EQ(o.reason, StopReason::kGoal);  // the case's goal, not the planner's
  EXPECT_TRUE(o.goal_holds);
  EXPECT_FALSE(env.Predicate("red_lifted"));
  const auto state = env.GetState();
  const CallOutcome refused = ex.Call(PlannerCall({"drawer_open"}, 10));
  EXPECT_FALSE(refused.ok);
  EXPECT_EQ(refused.error.rule, "episode-finished");
  EXPECT_EQ(env.GetState(), state);
}

TEST(ExecutorTest, TheEpisodeCapCutsTheLastCall) {
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  ExecutorOptions opt;
  opt.episode_cap = 25;
  Executor ex(env, policies, {"success"}, opt);
  EXPECT_EQ(ex.Call(PlannerCall({"drawer_open"}, 10)).steps, 10);
  EXPECT_EQ(ex.Call(PlannerCall({"drawer_open"}, 10)).steps, 10);
  const CallOutcome last = ex.Call(PlannerCall({"drawer_open"}, 10));
  EXPECT_EQ(last.steps, 5);
  EXPECT_EQ(last.reason, StopReason::kEpisodeCap);
  EXPECT_TRUE(ex.finished());
  EXPECT_EQ(ex.Call(PlannerCall({"drawer_open"}, 10)).error.rule, "episode-finished");
}

// A policy whose controller answers with an action of the wrong size.
class FailingPolicy final : public CallablePolicy {
 public:
  const std::string& name() const override { return name_; }
  const json& args_schema() const override { return schema_; }
  std::unique_ptr<tasks::Controller> Bind(const json&, const tasks::Env&) const override {
    struct C final : tasks::Controller {
      void Reset(const tasks::Env&) override {}
      std::vector<double> Act(const tasks::Env&) override { return {1.0, 2.0}; }
    };
    return std::make_unique<C>();
  }

 private:
  std::string name_ = "failing";
  json schema_ = {{"type", "object"}};
};

TEST(ExecutorTest, AFailingControllerEndsItsCallAndTheNextCallBindsAfresh) {
  PandaEnv env(T(), T().NominalLayout());
  PolicySet policies = Planners();
  policies.Add(std::make_unique<FailingPolicy>());
  Executor ex(env, policies, {"success"});
  CallOutcome o = ex.Call(json{{"policy", "failing"}, {"duration", 10}});
  ASSERT_TRUE(o.ok);
  EXPECT_EQ(o.reason, StopReason::kPolicyError);
  EXPECT_EQ(o.steps, 0);
  EXPECT_NE(o.detail.find("got 2 values; expected 10"), std::string::npos) << o.detail;
  o = ex.Call(json{{"policy", "failing"}, {"duration", 10}});
  EXPECT_FALSE(o.continued);
  EXPECT_TRUE(ex.Call(PlannerCall({"drawer_open"}, 3)).ok);
}

TEST(ExecutorTest, APolicyPackageIsCalledWithItsOwnArgumentSchema) {
  PolicySet policies = Planners();
  policies.Add(LoadPackagePolicy(testing::TrainTinyPolicy(T(), "exec_package"), "tiny.B0", 5));
  PandaEnv env(T(), T().NominalLayout());
  Executor ex(env, policies, {"success"});
  // The package declares no arguments: an undeclared one is refused, nothing moves.
  const auto state = env.GetState();
  const CallOutcome bad = ex.Call(json{{"policy", "tiny.B0"}, {"args", {{"object", "red"}}}, {"duration", 8}});
  EXPECT_EQ(bad.error.rule, "schema-additional-property");
  EXPECT_EQ(bad.error.field, "/args/object");
  EXPECT_EQ(env.GetState(), state);
  const CallOutcome o = ex.Call(json{{"policy", "tiny.B0"}, {"duration", 8}});
  ASSERT_TRUE(o.ok) << o.error.ToString();
  EXPECT_EQ(o.steps, 8);
  EXPECT_EQ(o.reason, StopReason::kDuration);
  EXPECT_TRUE(ex.Call(json{{"policy", "tiny.B0"}, {"duration", 4}}).continued);
  EXPECT_EQ(ex.steps(), 12);
  APPL_EXPECT_THROWS_MESSAGE(LoadPackagePolicy("/nonexistent/package", "x"), Error, "/nonexistent/package");
}

struct BadCall {
  json call;
  std::string field, rule;
};

TEST(ExecutorTest, BadCallsAreAnsweredPreciselyAndMoveNothing) {
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  Executor ex(env, policies, {"success"});
  ASSERT_TRUE(ex.Call(PlannerCall({"drawer_open"}, 7)).ok);
  const std::vector<BadCall> bad = {
      {json("planner"), "/", "schema-type"},
      {json{{"policy", "grasp"}, {"duration", 5}}, "/policy", "unknown-policy"},
      {json{{"policy", "planner"}, {"args", {{"goal", {"drawer_open"}}}}}, "/duration", "schema-required"},
      {PlannerCall({"drawer_open"}, 0), "/duration", "schema-minimum"},
      {PlannerCall({"drawer_open"}, 301), "/duration", "schema-maximum"},
      {json{{"policy", "planner"}, {"args", {{"goal", {"drawer_open"}}, {"speed", 2}}}, {"duration", 5}},
       "/args/speed", "schema-additional-property"},
      {json{{"policy", "planner"}, {"args", json::object()}, {"duration", 5}}, "/args/goal", "schema-required"},
      {PlannerCall({"drawer_opened"}, 5), "/args/goal/0", "schema-enum"},
      {PlannerCall({"drawer_open", "drawer_closed"}, 5), "/args", "cannot-bind"},
      {PlannerCall({"drawer_open"}, 5, json::parse(R"([[{"metric":"drawer_width","op":">","value":0}]])")),
       "/stop_when/0/0/metric", "unknown-metric"},
      {PlannerCall({"drawer_open"}, 5, json::parse(R"([[{"metric":"drawer_disp","op":"=>","value":0}]])")),
       "/stop_when/0/0/op", "schema-enum"},
      {PlannerCall({"drawer_open"}, 5, json::parse(R"([[]])")), "/stop_when/0", "schema-min-items"},
      {PlannerCall({"drawer_open"}, 5, json::parse(R"([[{"metric":"drawer_disp","op":">","value":"0"}]])")),
       "/stop_when/0/0/value", "schema-type"},
      {PlannerCall({"drawer_open"}, 5, json::parse(R"([[{"metric":"drawer_disp","op":">","value":0,"reference":"start"}]])")),
       "/stop_when/0/0/reference", "schema-enum"},
      {json{{"policy", "planner"}, {"duration", 5}, {"stop", json::array()}}, "/stop", "schema-additional-property"},
  };
  const auto state = env.GetState();
  for (const auto& b : bad) {
    const CallOutcome o = ex.Call(b.call);
    EXPECT_FALSE(o.ok) << b.call.dump();
    EXPECT_EQ(o.error.rule, b.rule) << b.call.dump() << " -> " << o.error.ToString();
    EXPECT_EQ(o.error.field, b.field) << b.call.dump() << " -> " << o.error.ToString();
    EXPECT_FALSE(o.error.message.empty());
    EXPECT_EQ(env.GetState(), state) << b.call.dump();
    EXPECT_EQ(ex.steps(), 7);
  }
  // The refusal of a goal the planner cannot pursue carries the planner's reason.
  EXPECT_NE(ex.Call(PlannerCall({"drawer_open", "drawer_closed"}, 5)).error.message.find("open and closed"),
            std::string::npos);
  // A refused call does not disturb the running controller: the next call continues it.
  EXPECT_TRUE(ex.Call(PlannerCall({"drawer_open"}, 2)).continued);
}

TEST(ExecutorTest, ConstructionChecksTheGoalAndTheOptions) {
  PandaEnv env(T(), T().NominalLayout());
  const PolicySet policies = Planners();
  APPL_EXPECT_THROWS_MESSAGE(Executor(env, policies, {"drawer_opened"}), Error, "executor goal");
  APPL_EXPECT_THROWS_MESSAGE(Executor(env, policies, {}), Error, "at least one predicate");
  ExecutorOptions opt;
  opt.max_call_steps = 301;
  APPL_EXPECT_THROWS_MESSAGE(Executor(env, policies, {"success"}, opt), Error, "max_call_steps = 301");
  PolicySet twice = Planners();
  APPL_EXPECT_THROWS_MESSAGE(twice.Add(MakePlannerPolicy(T())), Error, "used twice");
}

TEST(ExecutorTest, CallsRoundTripThroughJson) {
  const json j = PlannerCall({"drawer_open", "red_lifted"}, 120, json::parse(R"([
      [{"metric":"drawer_disp","op":"<=","value":0.25,"reference":"invocation_start"}],
      [{"metric":"red_lifted","op":"!=","value":0.0,"reference":"absolute"},{"metric":"red_lift","op":"<","value":-0.5,"reference":"absolute"}]])"));
  const ParsedCall p = ParsePolicyCall(j);
  ASSERT_TRUE(p.ok) << p.error.ToString();
  EXPECT_EQ(p.call.ToJson(), j);
  EXPECT_EQ(p.call.stop_when[1][1].op, Compare::kLt);
  EXPECT_EQ(p.call.stop_when[0][0].reference, Reference::kInvocationStart);
}

// Random and malformed calls: each is answered (never a crash or an exception), and a
// refused call leaves the episode exactly as it was.
json RandomValue(std::mt19937_64& rng) {
  switch (rng() % 7) {
    case 0: return nullptr;
    case 1: return static_cast<int>(rng() % 700) - 200;
    case 2: return std::uniform_real_distribution<double>(-1e3, 1e3)(rng);
    case 3: return std::string(1 + rng() % 4, static_cast<char>('a' + rng() % 26));
    case 4: return json::array({"drawer_open"});
    case 5: return json::object({{"goal", {"drawer_open"}}});
    default: return rng() % 2 == 0;
  }
}

json RandomCall(std::mt19937_64& rng) {
  static const std::vector<std::string> names = {"drawer_disp", "red_lift", "gripper_width", "drawer_open",
                                                 "red_lifted", "success", "nope", ""};
  static const std::vector<std::string> ops = {"<", "<=", ">", ">=", "==", "!=", "~"};
  static const std::vector<std::vector<std::string>> goals = {
      {"drawer_open"}, {"drawer_open", "red_lifted"}, {"drawer_closed"}, {"red_on_pad"}, {"drawer_open", "drawer_closed"}, {}, {"x"}};
  json c = {{"policy", rng() % 8 == 0 ? "plan" : "planner"},
            {"args", {{"goal", goals[rng() % goals.size()]}}},
            {"duration", 1 + static_cast<int>(rng() % 2)}};
  json groups = json::array();
  for (int g = 0, ng = static_cast<int>(rng() % 3); g < ng; ++g) {
    json group = json::array();
    for (int k = 0, nk = static_cast<int>(rng() % 3); k < nk; ++k)
      group.push_back({{"metric", names[rng() % names.size()]},
                       {"op", ops[rng() % ops.size()]},
                       {"value", std::uniform_real_distribution<double>(-0.1, 0.3)(rng)},
                       {"reference", rng() % 2 ? "absolute" : "invocation_start"}});
    groups.push_back(group);
  }
  c["stop_when"] = groups;
  // Corrupt most calls: drop, retype or add keys, or replace the whole call.
  switch (rng() % 10) {
    case 0: c.erase(std::vector<std::string>{"policy", "args", "duration", "stop_when"}[rng() % 4]); break;
    case 1: c[std::vector<std::string>{"policy", "args", "duration", "stop_when", "extra"}[rng() % 5]] = RandomValue(rng); break;
    case 2: if (rng() % 4 == 0) c = RandomValue(rng); break;
    case 3: c["duration"] = rng() % 2 ? -static_cast<int>(rng() % 5) : 301 + static_cast<int>(rng() % 20); break;
    case 4: c["policy"] = std::string(1 + rng() % 3, 'p'); break;
    case 5: c["args"]["goal"].push_back(RandomValue(rng)); break;
    case 6: c["stop_when"].push_back(json::array({{{"metric", "drawer_disp"}, {"op", ">"}, {"value", RandomValue(rng)}}})); break;
    case 7: c["args"][std::string(1 + rng() % 3, 'k')] = RandomValue(rng); break;
    default: break;
  }
  return c;
}

TEST(ExecutorTest, TenThousandRandomAndMalformedCallsAreAllAnswered) {
  const PolicySet policies = Planners();
  std::mt19937_64 rng(20261221);
  auto env = std::make_unique<PandaEnv>(T(), T().NominalLayout());
  auto ex = std::make_unique<Executor>(*env, policies, std::vector<std::string>{"drawer_open"});
  int ok = 0, refused = 0, episodes = 1;
  std::set<std::string> rules;
  for (int i = 0; i < 10000; ++i) {
    if (ex->finished()) {
      env->Reset();
      ex = std::make_unique<Executor>(*env, policies, std::vector<std::string>{"drawer_open"});
      ++episodes;
    }
    const json call = RandomCall(rng);
    const auto state = env->GetState();
    const int steps = ex->steps();
    CallOutcome o;
    ASSERT_NO_THROW(o = ex->Call(call)) << call.dump();
    if (o.ok) {
      ++ok;
      EXPECT_EQ(ex->steps(), steps + o.steps) << call.dump();
      EXPECT_LE(o.steps, call.at("duration").get<int>());
    } else {
      ++refused;
      rules.insert(o.error.rule);
      EXPECT_FALSE(o.error.rule.empty());
      EXPECT_FALSE(o.error.message.empty()) << call.dump();
      ASSERT_EQ(env->GetState(), state) << call.dump() << " -> " << o.error.ToString();
      EXPECT_EQ(ex->steps(), steps);
    }
  }
  // Both kinds occur in numbers, and the refusals span the rules.
  EXPECT_GT(ok, 500);
  EXPECT_GT(refused, 7000);
  for (const char* r : {"unknown-policy", "unknown-metric", "cannot-bind", "schema-type", "schema-maximum",
                        "schema-required", "schema-enum"})
    EXPECT_TRUE(rules.count(r)) << r;
  EXPECT_GE(episodes, 1);
  std::printf("%d calls answered: %d ran, %d refused over %zu rules, %d episodes\n", ok + refused, ok, refused,
              rules.size(), episodes);
}

}  // namespace
}  // namespace appl::exec
