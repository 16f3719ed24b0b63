// covered-peg-assembly: the task-level and composition cases
// (docs/panda/covered_peg_assembly.md), all from the nominal layout.
#include <cmath>
#include <string>
#include <vector>

#include "appl/tasks/panda/cases.h"
#include "covered_peg_assembly.h"

namespace appl::tasks::panda::covered_peg_assembly {

std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& t) {
  const CaseStart home;
  return {
      // resume near a demonstrated stage (the arm where the demonstration left it)
      NominalCase(t, "task", "resume-handle-grasped",
                  "complete the task with the hand already closed on the cover's handle",
                  PrefixStart("handle_grasped", false), {"success"}),
      NominalCase(t, "task", "resume-cover-open",
                  "complete the task from the moment the cover is open, hand still on the handle",
                  PrefixStart("cover_open", false), {"success"}),
      NominalCase(t, "task", "resume-peg-in-hand",
                  "complete the task with the peg already lifted out of the box in the hand",
                  PrefixStart("peg_in_hand", false), {"success"}),
      NominalCase(t, "task", "resume-peg-staged", "insert the peg, already held upright above the hole",
                  PrefixStart("peg_staged", false), {"success"}),
      // demonstrated prefixes from the start
      NominalCase(t, "task", "open-cover-only", "open the cover and stop", home, {"cover_open"}),
      NominalCase(t, "task", "retrieve-peg-and-hold",
                  "open the cover, take the peg out of the box and hold it", home, {"peg_in_hand"}),
      NominalCase(t, "task", "stand-peg-upright", "open the cover, take the peg out and hold it upright",
                  home, {"peg_in_hand", "peg_upright"}),
      NominalCase(t, "task", "stage-peg-above-hole",
                  "open the cover, take the peg out and hold it upright above the hole", home,
                  {"peg_staged"}),
  };
}

std::vector<CaseSpec> CompositionCases(const LongHorizonTask& t) {
  CaseStart open;
  open.joints = {{"cover_hinge", kCoverMax}};
  CaseStart table;
  const Eigen::Vector3d beside = kBoxPos + Eigen::Vector3d(-kOuterHalfX - 0.07, 0, kPegHalf);
  const double c = std::cos(M_PI / 4), sn = std::sin(M_PI / 4);  // long axis along y, as in the box
  table.placements = {{"peg", PlacementAt(beside, {c, 0, 0, sn})}};
  return {
      NominalCase(t, "composition", "complete-from-open-cover",
                  "complete the task with the cover already open and the arm at home", open, {"success"}),
      NominalCase(t, "composition", "retrieve-from-open-box",
                  "take the peg out of the already open box and hold it, arm starting at home", open,
                  {"peg_in_hand"}),
      NominalCase(t, "composition", "peg-on-table", "insert a peg that lies on the table beside the closed box",
                  table, {"success"}),
  };
}

}  // namespace appl::tasks::panda::covered_peg_assembly
