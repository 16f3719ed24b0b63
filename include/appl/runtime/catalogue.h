// The composer's view of a skill library: its skills in demonstrated order, what holds
// when each is entered and what it achieves, and per skill the policies that implement
// it with their interface texts and verification record.  Built from a loaded library
// (CatalogueFromLibrary) or by hand (tests, a composer over other callables); the
// runtime tools (tools.h) answer `catalogue` and `read_contract` from it.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/library/library.h"
#include "appl/tasks/spec.h"

namespace appl::runtime {

struct CataloguePolicy {
  std::string name;   ///< the callable name (library: "<skill>.<prior>")
  std::string prior;  ///< the prior id it was trained with ("" when not a trained policy)
  int passed = 0, runs = 0, transient = 0;  ///< VERIFICATION.json's summary
  std::string description;  ///< d: PRIOR.md ("" when absent)
  std::string usage;        ///< USAGE.md ("" when absent)
  nlohmann::json support;   ///< s: SUPPORT.json (null when absent)
  nlohmann::json args_schema = nlohmann::json::object();  ///< args.schema.json ({} when absent)

  /// passed / runs (0 when never verified).
  double pass_rate() const { return runs > 0 ? static_cast<double>(passed) / runs : 0.0; }
};

struct CatalogueSkill {
  std::string name;
  std::string description;
  std::string handoff;                 ///< the handoff text
  std::vector<std::string> entry;      ///< predicates that held at its entry in every demonstration
  /// Exit criterion: false at entry, true at exit in every demonstration (empty: unknown,
  /// as in the no-interface view, views.h).
  std::vector<std::string> criterion;
  std::vector<std::string> exit;       ///< predicates that held at its exit in every demonstration
  std::vector<std::string> exit_varies;  ///< held at its exit in some demonstrations
  int min_steps = 0, max_steps = 0;    ///< demonstrated steps until the criterion held (0, 0: unknown)
  int order = 0;                       ///< position in the demonstrations, from 0
  std::vector<CataloguePolicy> policies;  ///< in catalogue order

  /// Predicates that held at entry but at no demonstrated exit: what the skill undoes
  /// (red_to_pad undoes red_in_drawer).
  std::vector<std::string> Undoes() const;
};

struct Catalogue {
  std::string task;
  std::vector<CatalogueSkill> skills;  ///< in demonstrated order (order == index)

  const CatalogueSkill* FindSkill(const std::string& name) const;
  /// The policy of that callable name and its skill, or {nullptr, nullptr}.
  std::pair<const CatalogueSkill*, const CataloguePolicy*> FindPolicy(const std::string& name) const;

  /// What the `catalogue` tool answers: {"task", "skills": [{"name", "order", "description",
  /// "entry", "criterion", "exit", "exit_varies", "criterion_steps", "handoff", "policies": [{"name", "prior",
  /// "verification": {"passed", "runs", "transient"}}]}]}.
  nlohmann::json ToJson() const;
  /// Reads ToJson's form back (what a composer does with the `catalogue` tool's answer;
  /// usage, PRIOR.md, support and argument schemas are not part of it).  Throws
  /// appl::Error naming the missing or mistyped key.
  static Catalogue FromJson(const nlohmann::json& j);
  /// Throws appl::Error naming the first problem: no skills, an empty or repeated skill or
  /// policy name, a predicate the task does not have, verification counts out of range.
  void Validate(const tasks::TaskSpec& spec) const;
};

/// A skill from its cues in the segmentation's form (a `skills[k]` of segmentation.json,
/// or a HANDOFF.json: name or skill, description, entry, exit, criterion,
/// criterion_steps, handoff), without policies.  Throws appl::Error naming a missing or
/// mistyped key, with `where` in front.
CatalogueSkill SkillFromCues(const nlohmann::json& cues, int order, const std::string& where);

/// Every skill of a segmentation.json document, in its order, without policies.
Catalogue CatalogueFromSegmentation(const nlohmann::json& segmentation);

/// The catalogue of a loaded library: skills in the order of its segmentation.json, each
/// skill's cues from its policies' HANDOFF.json, each policy's verification from
/// VERIFICATION.json and its PRIOR.md, USAGE.md, SUPPORT.json and args.schema.json.
/// Throws appl::Error naming the file when one is unreadable or disagrees with the
/// catalogue (a skill absent from the segmentation, a verification summary that differs).
Catalogue CatalogueFromLibrary(const library::Library& lib);

}  // namespace appl::runtime
