// What a runtime agent is shown of a library: the full interface, or one of the Exp. 2
// ablation views, each a reduced copy of the catalogue with its own callable names.
//
//   full             every interface part: d (PRIOR.md), h (handoff cues), s (SUPPORT.json),
//                    v (verification), usage notes, argument schemas
//   no-interface     skill names and order only; each skill's policies relabelled
//                    "<skill>.A", ".B", ... in a seeded random order, nothing but their
//                    argument schema (the call schema) known about them
//   no-prior         no-interface plus each skill's exit criterion and each policy's
//                    verification score
//   no-verification  the full interface less verification and usage notes, with three
//                    policies per skill (the baseline B0 left out where there are more)
//
// A relabelled policy is an alias: calling "<skill>.B" runs the library policy it stands
// for, so the executor, its transcript and its outcomes are those of the real policy.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "appl/exec/policy.h"
#include "appl/runtime/catalogue.h"

namespace appl::runtime {

enum class InterfaceView { kFull, kNoInterface, kNoPrior, kNoVerification };

/// "full", "no-interface", "no-prior", "no-verification".
const char* ViewName(InterfaceView view);
/// The view of that name; throws appl::Error naming the value and the known names.
InterfaceView ParseView(const std::string& name);
/// Every view, in the order above.
std::vector<InterfaceView> AllViews();

/// A view of a library: its catalogue and the callables it names (aliases of the
/// library's policies, which must outlive it).
struct LibraryView {
  InterfaceView view = InterfaceView::kFull;
  Catalogue catalogue;
  exec::PolicySet policies;
  std::map<std::string, std::string> stands_for;  ///< the view's policy name -> the library's
};

/// The view of `full` whose callables forward to `policies` (which must hold every policy
/// `full` names).  The relabelling order is drawn from `seed` per skill; the same seed
/// gives the same labels.  Throws appl::Error naming a policy `policies` lacks.
LibraryView MakeView(const Catalogue& full, const exec::PolicySet& policies, InterfaceView view, uint64_t seed = 0);

/// The language-conditioned multi-task stand-in for Agent+VLA (docs/exp2.md): `full`'s
/// skills and cues, each skill with one policy "<skill>.standin" that calls `standin` (a
/// package with an instruction argument, which must outlive the view) with
/// {"instruction": library::InstructionOfSkill(skill)}, the words it was trained with.
/// Each entry shows the stand-in's PRIOR.md (`description`) and support, no verification
/// (none was run) and no arguments: the skill chosen is the instruction given.
LibraryView MakeStandInView(const Catalogue& full, const exec::CallablePolicy& standin, const std::string& description,
                            const nlohmann::json& support);

}  // namespace appl::runtime
