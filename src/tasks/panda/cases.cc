#include "appl/tasks/panda/cases.h"

#include <cmath>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/tasks/episode.h"

namespace appl::tasks::panda {
namespace {

constexpr double kOodMin = 0.013;   // resulting offsets lie in [13, 27.5] mm
constexpr double kOodMax = 0.0275;

template <typename T>
T Get(const nlohmann::json& j, const char* key, const std::string& where) {
  APPL_CHECK(j.contains(key), where, ": missing key '", key, "'");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw Error(internal::Concat(where, ".", key, ": value ", j.at(key).dump(), " has the wrong type"));
  }
}

int FreeJointQposAdr(const mjModel* m, int body, const std::string& name) {
  const int jnt = m->body_jntadr[body];
  APPL_CHECK(jnt >= 0 && m->jnt_type[jnt] == mjJNT_FREE, "case placement: body '", name,
             "' is not a free body");
  return m->jnt_qposadr[jnt];
}

}  // namespace

void CheckSuiteName(const std::string& suite) {
  for (const char* s : kCaseSuites)
    if (suite == s) return;
  throw Error("suite '" + suite + "' is unknown (known: motion, task, composition)");
}

nlohmann::json CaseStart::ToJson() const {
  nlohmann::json j = {{"robot_home", robot_home}, {"settle_steps", settle_steps}};
  if (!prefix_until.empty()) {
    j["prefix_until"] = prefix_until;
    j["prefix_goal"] = prefix_goal;
  }
  if (!joints.empty()) j["joints"] = joints;
  if (!placements.empty()) j["placements"] = placements;
  return j;
}

CaseStart CaseStart::FromJson(const nlohmann::json& j, const std::string& where) {
  APPL_CHECK(j.is_object(), where, ": expected an object, got ", j.dump());
  CaseStart s;
  if (j.contains("prefix_until")) {
    s.prefix_until = Get<std::string>(j, "prefix_until", where);
    s.prefix_goal = Get<std::vector<std::string>>(j, "prefix_goal", where);
  }
  if (j.contains("joints")) s.joints = Get<std::map<std::string, double>>(j, "joints", where);
  if (j.contains("placements"))
    s.placements = Get<std::map<std::string, std::vector<double>>>(j, "placements", where);
  s.robot_home = Get<bool>(j, "robot_home", where);
  s.settle_steps = Get<int>(j, "settle_steps", where);
  APPL_CHECK(s.settle_steps >= 0, where, ".settle_steps = ", s.settle_steps, ": must be >= 0");
  return s;
}

nlohmann::json CaseSpec::ToJson() const {
  return {{"task", task},   {"suite", suite}, {"id", id}, {"description", description},
          {"layout", layout.ToJson()}, {"start", start.ToJson()}, {"goal", goal}};
}

CaseSpec CaseSpec::FromJson(const nlohmann::json& j, const std::string& where) {
  APPL_CHECK(j.is_object(), where, ": expected an object, got ", j.dump());
  CaseSpec c;
  c.task = Get<std::string>(j, "task", where);
  c.suite = Get<std::string>(j, "suite", where);
  CheckSuiteName(c.suite);
  c.id = Get<std::string>(j, "id", where);
  c.description = Get<std::string>(j, "description", where);
  APPL_CHECK(j.contains("layout"), where, ": missing key 'layout'");
  c.layout = PandaLayout::FromJson(j.at("layout"));
  APPL_CHECK(j.contains("start"), where, ": missing key 'start'");
  c.start = CaseStart::FromJson(j.at("start"), where + ".start");
  c.goal = Get<std::vector<std::string>>(j, "goal", where);
  APPL_CHECK(!c.goal.empty(), where, ".goal: needs at least one predicate");
  return c;
}

CaseSpec MakeCase(const LongHorizonTask& task, const std::string& suite, const std::string& name,
                  const std::string& description, PandaLayout layout, CaseStart start,
                  std::vector<std::string> goal) {
  CheckSuiteName(suite);
  CaseSpec c;
  c.task = task.name();
  c.suite = suite;
  c.id = suite + "/" + name;
  c.description = description;
  c.layout = std::move(layout);
  c.start = std::move(start);
  c.goal = std::move(goal);
  return c;
}

CaseSpec NominalCase(const LongHorizonTask& task, const std::string& suite, const std::string& name,
                     const std::string& description, CaseStart start, std::vector<std::string> goal) {
  return MakeCase(task, suite, name, description, task.NominalLayout(), std::move(start), std::move(goal));
}

CaseStart PrefixStart(const std::string& until, bool robot_home) {
  CaseStart s;
  s.prefix_until = until;
  s.robot_home = robot_home;
  return s;
}

double HalveOutOfRange(double d, double b) {
  const double a = std::fabs(d);
  return std::copysign(std::min(a, b) + 0.5 * std::max(a - b, 0.0), d);
}

std::vector<PandaLayout> MotionOodLayouts(const LongHorizonTask& task, int n) {
  const auto& vars = task.info().layout_vars;
  // the manipulated objects, in first-appearance order
  std::vector<std::string> objects;
  for (const auto& v : vars)
    if (!v.object.empty() && std::find(objects.begin(), objects.end(), v.object) == objects.end())
      objects.push_back(v.object);
  APPL_CHECK(!objects.empty(), "task '", task.name(),
             "': no layout variable names a manipulated object (LayoutVarSpec::object)");
  std::vector<PandaLayout> out;
  for (int i = 0; i < n; ++i) {
    Rng rng(DeriveSeed(task.name() + "/motion-ood", i));
    PandaLayout l;
    l.task = task.name();
    l.id = "motion/" + std::to_string(i);
    l.seed = DeriveSeed(task.name() + "/motion-ood", i);
    for (const auto& v : vars) l.offsets.push_back(rng.Uniform(-v.half_width, v.half_width));
    for (const auto& object : objects) {
      std::vector<int> own;
      for (size_t k = 0; k < vars.size(); ++k)
        if (vars[k].object == object) own.push_back(static_cast<int>(k));
      const int k = own[rng.UniformInt(own.size())];
      const double b = vars[k].half_width;
      const double lo = std::max(kOodMin, b + 0.001);
      APPL_DEMAND(lo < kOodMax, "half width ", b, " leaves no out-of-range band below 27.5 mm");
      const double result = rng.Uniform(lo, kOodMax);
      const double raw = b + 2.0 * (result - b);  // inverse of the halving rule
      const double sign = rng.Uniform() < 0.5 ? -1.0 : 1.0;
      l.offsets[k] = HalveOutOfRange(sign * raw, b);
    }
    out.push_back(l);
  }
  return out;
}

std::vector<CaseSpec> GenerateCases(const LongHorizonTask& task) {
  std::vector<CaseSpec> cases;
  const auto motion = MotionOodLayouts(task);
  for (size_t i = 0; i < motion.size(); ++i) {
    cases.push_back(MakeCase(task, "motion", std::to_string(i),
                             "complete the task with the manipulated objects moved beyond their "
                             "demonstrated ranges",
                             motion[i], CaseStart(), {"success"}));
  }
  for (auto list : {task.TaskLevelCases(), task.CompositionCases()})
    for (auto& c : list) cases.push_back(std::move(c));
  for (const auto& c : cases) ValidateCase(task, c);
  return cases;
}

std::vector<CaseSpec> CasesOf(const LongHorizonTask& task, const std::string& suite) {
  CheckSuiteName(suite);
  std::vector<CaseSpec> out;
  for (auto& c : GenerateCases(task))
    if (c.suite == suite) out.push_back(std::move(c));
  return out;
}

void ValidateCase(const LongHorizonTask& task, const CaseSpec& c) {
  const std::string where = "case '" + c.id + "' of task '" + task.name() + "'";
  APPL_CHECK(c.task == task.name(), where, ": belongs to task '", c.task, "'");
  CheckSuiteName(c.suite);
  task.ValidateLayout(c.layout);
  const auto& info = task.info();
  for (const auto& g : c.goal) info.PredicateIndex(g);
  if (!c.start.prefix_until.empty()) {
    info.PredicateIndex(c.start.prefix_until);
    for (const auto& g : c.start.prefix_goal) info.PredicateIndex(g);
  }
  if (!c.start.joints.empty() || !c.start.placements.empty()) {
    const sim::Model m = sim::Model::FromXmlString(task.BuildScene(c.layout));
    for (const auto& [name, value] : c.start.joints) {
      m.JointId(name);
      APPL_CHECK(std::isfinite(value), where, ": joint '", name, "' value is not finite");
    }
    for (const auto& [name, pose] : c.start.placements) {
      FreeJointQposAdr(m.get(), m.BodyId(name), name);
      APPL_CHECK(pose.size() == 3 || pose.size() == 7, where, ": placement of '", name, "' has ",
                 pose.size(), " numbers; expected 3 (position) or 7 (position, quaternion w x y z)");
    }
  }
}

void WriteCaseFile(const std::string& path, const std::vector<CaseSpec>& cases) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& c : cases) j.push_back(c.ToJson());
  WriteFileAtomic(path, j.dump(2) + "\n");
}

std::vector<CaseSpec> ReadCaseFile(const std::string& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("case file '" + path + "' is not valid JSON: " + e.what());
  }
  APPL_CHECK(j.is_array(), "case file '", path, "': expected a JSON array of cases");
  std::vector<CaseSpec> out;
  for (size_t i = 0; i < j.size(); ++i)
    out.push_back(CaseSpec::FromJson(j[i], "case file '" + path + "' [" + std::to_string(i) + "]"));
  return out;
}

void PrepareCase(PandaEnv& env, const CaseSpec& c) {
  const LongHorizonTask& task = env.task();
  env.Reset();
  if (!c.start.prefix_until.empty()) {
    auto planner = task.MakePlanner(c.start.prefix_goal);
    planner->Reset(env);
    const int cap = task.info().max_steps;
    while (!env.Predicate(c.start.prefix_until) && env.step_count() < cap) env.Step(planner->Act(env));
    APPL_CHECK(env.Predicate(c.start.prefix_until), "case '", c.id, "': the planner never reached '",
               c.start.prefix_until, "' within ", cap, " steps");
  }
  env.EditState([&](const mjModel* m, mjData* d, const PandaArm& arm) {
    for (const auto& [name, value] : c.start.joints) {
      const int j = mj_name2id(m, mjOBJ_JOINT, name.c_str());
      APPL_CHECK(j >= 0, "case '", c.id, "': no joint named '", name, "'");
      d->qpos[m->jnt_qposadr[j]] = value;
      d->qvel[m->jnt_dofadr[j]] = 0;
    }
    for (const auto& [name, pose] : c.start.placements) {
      const int body = mj_name2id(m, mjOBJ_BODY, name.c_str());
      APPL_CHECK(body >= 0, "case '", c.id, "': no body named '", name, "'");
      const int adr = FreeJointQposAdr(m, body, name);
      for (int i = 0; i < 3; ++i) d->qpos[adr + i] = pose[i];
      if (pose.size() == 7) {
        const double norm = std::sqrt(pose[3] * pose[3] + pose[4] * pose[4] + pose[5] * pose[5] + pose[6] * pose[6]);
        APPL_CHECK(norm > 1e-9, "case '", c.id, "': placement of '", name, "' has a zero quaternion");
        for (int i = 0; i < 4; ++i) d->qpos[adr + 3 + i] = pose[3 + i] / norm;
      }
      const int dof = m->jnt_dofadr[m->body_jntadr[body]];
      for (int i = 0; i < 6; ++i) d->qvel[dof + i] = 0;
    }
    if (c.start.robot_home) {
      arm.SetConfiguration(d, PandaSpec::Rest(), PandaSpec::kFingerOpenTarget);
      for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0;
    }
  });
  const JointVector hold = env.arm().JointTarget(env.d());
  const double gripper = env.arm().GripperCommand(env.d());
  for (int i = 0; i < c.start.settle_steps; ++i) env.StepJoints(hold, gripper);
  env.SetState(env.GetState());  // the case's episode starts here (step 0)
}

bool GoalHolds(const PandaEnv& env, const std::vector<std::string>& goal) {
  for (const auto& g : goal)
    if (!env.Predicate(g)) return false;
  return true;
}

CaseOutcome RunPlannerOnCase(const LongHorizonTask& task, const CaseSpec& c, int max_steps) {
  ValidateCase(task, c);
  PandaEnv env(task, c.layout);
  PrepareCase(env, c);
  auto planner = task.MakePlanner(c.goal);
  planner->Reset(env);
  const int cap = max_steps > 0 ? max_steps : task.info().max_steps;
  CaseOutcome o;
  o.id = c.id;
  while (!GoalHolds(env, c.goal) && env.step_count() < cap) env.Step(planner->Act(env));
  o.success = GoalHolds(env, c.goal);
  o.steps = env.step_count();
  o.warnings = env.warning_count();
  return o;
}

}  // namespace appl::tasks::panda
