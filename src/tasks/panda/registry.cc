#include "appl/tasks/panda/registry.h"

#include "appl/core/error.h"
#include "long_horizon.h"

namespace appl::tasks::panda {

const std::vector<const LongHorizonTask*>& LongHorizonTasks() {
  static const std::vector<const LongHorizonTask*> kTasks = {
      &DrawerExchange(),
      &BufferExchange(),
      &RetrieveAndStore(),
      &CoveredPegAssembly(),
      &PourAndReturn(),
  };
  return kTasks;
}

std::vector<std::string> LongHorizonTaskNames() {
  std::vector<std::string> names;
  for (const LongHorizonTask* t : LongHorizonTasks()) names.push_back(t->name());
  return names;
}

const LongHorizonTask& FindLongHorizonTask(std::string_view name) {
  for (const LongHorizonTask* t : LongHorizonTasks()) {
    if (t->name() == name) return *t;
  }
  std::string known;
  for (const auto& n : LongHorizonTaskNames()) known += (known.empty() ? "" : ", ") + n;
  APPL_CHECK(false, "unknown long-horizon task '", name, "' (known: ", known, ")");
  return *LongHorizonTasks().front();
}

}  // namespace appl::tasks::panda
