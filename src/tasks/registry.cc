#include "appl/tasks/registry.h"

#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "single/single_skill.h"

namespace appl::tasks {

const std::vector<const Task*>& AllTasks() {
  static const std::vector<const Task*> tasks = {
      &single::PickPlaceWall(),
      &single::Assembly(),
      &single::DrawerOpen(),
      &single::DoorOpen(),
      &single::PegInsertSide(),
      &single::StickPush(),
  };
  return tasks;
}

std::vector<std::string> TaskNames() {
  std::vector<std::string> names;
  for (const Task* t : AllTasks()) names.push_back(t->name());
  return names;
}

const Task& FindTask(std::string_view name) {
  for (const Task* t : AllTasks())
    if (t->name() == name) return *t;
  throw Error(internal::Concat("task '", name, "' is unknown (known: ", Join(TaskNames(), ", "),
                               ")"));
}

}  // namespace appl::tasks
