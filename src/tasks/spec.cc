#include "appl/tasks/spec.h"

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::tasks {
namespace {

template <typename Spec>
int IndexByName(const std::vector<Spec>& specs, std::string_view name, const char* what,
                const std::string& task) {
  for (size_t i = 0; i < specs.size(); ++i)
    if (specs[i].name == name) return static_cast<int>(i);
  std::vector<std::string> known;
  for (const auto& s : specs) known.push_back(s.name);
  throw Error(internal::Concat("task '", task, "' has no ", what, " '", name, "' (known: ",
                               Join(known, ", "), ")"));
}

}  // namespace

std::string_view SuiteName(Suite suite) {
  return suite == Suite::kSingleSkill ? "single-skill" : "long-horizon";
}

Suite ParseSuite(std::string_view name) {
  if (name == "single-skill") return Suite::kSingleSkill;
  if (name == "long-horizon") return Suite::kLongHorizon;
  throw Error(internal::Concat("suite '", name, "' is unknown (known: single-skill, long-horizon)"));
}

int TaskSpec::MetricIndex(std::string_view n) const {
  return IndexByName(metrics, n, "metric", name);
}

int TaskSpec::PredicateIndex(std::string_view n) const {
  return IndexByName(predicates, n, "predicate", name);
}

}  // namespace appl::tasks
