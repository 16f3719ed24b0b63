#include "appl/tasks/registry.h"

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "panda/long_horizon.h"
#include "single/single_skill.h"

namespace appl::tasks {
namespace {

// The task of `tasks` named `name`; the error names the suite (`suite`, "" for any).
template <typename T>
const T& FindIn(const std::vector<const T*>& tasks, std::string_view name, std::string_view suite) {
  std::vector<std::string> known;
  for (const T* t : tasks) {
    if (t->name() == name) return *t;
    known.push_back(t->name());
  }
  if (suite == "long-horizon")
    throw Error(internal::Concat("unknown long-horizon task '", name, "' (known: ", Join(known, ", "), ")"));
  throw Error(internal::Concat("task '", name, "' is unknown (known: ", Join(known, ", "), ")"));
}

}  // namespace

const std::vector<const SingleSkillTask*>& SingleSkillTasks() {
  static const std::vector<const SingleSkillTask*> tasks = {
      &single::PickPlaceWall(), &single::Assembly(),      &single::DrawerOpen(),
      &single::DoorOpen(),      &single::PegInsertSide(), &single::StickPush(),
  };
  return tasks;
}

const std::vector<const Task*>& AllTasks() {
  static const std::vector<const Task*> tasks = [] {
    std::vector<const Task*> all(SingleSkillTasks().begin(), SingleSkillTasks().end());
    all.insert(all.end(), panda::LongHorizonTasks().begin(), panda::LongHorizonTasks().end());
    return all;
  }();
  return tasks;
}

std::vector<std::string> TaskNames() {
  std::vector<std::string> names;
  for (const Task* t : AllTasks()) names.push_back(t->name());
  return names;
}

std::vector<std::string> TaskNames(Suite suite) {
  std::vector<std::string> names;
  for (const Task* t : AllTasks())
    if (t->suite() == suite) names.push_back(t->name());
  return names;
}

const Task& FindTask(std::string_view name) { return FindIn(AllTasks(), name, ""); }

const SingleSkillTask& FindSingleSkillTask(std::string_view name) {
  return FindIn(SingleSkillTasks(), name, "single-skill");
}

}  // namespace appl::tasks

namespace appl::tasks::panda {

const std::vector<const LongHorizonTask*>& LongHorizonTasks() {
  static const std::vector<const LongHorizonTask*> tasks = {
      &DrawerExchange(), &BufferExchange(), &RetrieveAndStore(), &CoveredPegAssembly(),
      &PourAndReturn(),
  };
  return tasks;
}

std::vector<std::string> LongHorizonTaskNames() { return TaskNames(Suite::kLongHorizon); }

const LongHorizonTask& FindLongHorizonTask(std::string_view name) {
  return FindIn(LongHorizonTasks(), name, "long-horizon");
}

}  // namespace appl::tasks::panda
