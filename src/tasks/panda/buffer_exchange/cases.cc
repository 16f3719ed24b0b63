// buffer-exchange: the task-level and composition cases (docs/panda/buffer_exchange.md),
// all from the nominal layout.
#include <string>
#include <vector>

#include "appl/tasks/panda/cases.h"
#include "buffer_exchange.h"

namespace appl::tasks::panda::buffer_exchange {
namespace {

// Where the compositions set the blue block aside: on the table in front of the robot's
// right, outside every marked region (0.16 m from the blue region's centre).
const Eigen::Vector3d kBlueAside{-0.20, -0.28, kBlockHalf};

// `s` with the blue block set aside.
CaseStart BlueAside(CaseStart s = CaseStart()) {
  s.placements["blue"] = PlacementAt(kBlueAside);
  return s;
}

}  // namespace

std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& t) {
  return {
      // resume near a demonstrated stage
      NominalCase(t, "task", "resume-red-in-buffer",
           "complete the swap with the red block already in the buffer (robot at home)",
           PrefixStart("red_in_buffer", true), {"success"}),
      NominalCase(t, "task", "resume-blue-placed",
           "complete the swap with the red block in the buffer and the blue block already "
           "in the red region (robot at home)",
           PrefixStart("blue_in_red_region", true), {"success"}),
      NominalCase(t, "task", "resume-red-in-hand",
           "complete the swap from the red block just lifted out of the red region, "
           "held in the gripper",
           PrefixStart("red_held", false), {"success"}),
      NominalCase(t, "task", "resume-blue-in-hand",
           "complete the swap from the red block in the buffer and the blue block just "
           "lifted, held in the gripper",
           PrefixStart("blue_held", false), {"success"}),
      // demonstrated prefixes
      NominalCase(t, "task", "prefix-red-to-buffer",
           "move only the red block to the buffer; the blue block stays in its region", CaseStart(),
           {"red_in_buffer", "blue_in_blue_region"}),
      NominalCase(t, "task", "prefix-hold-red", "pick up the red block and hold it lifted", CaseStart(),
           {"red_held"}),
      NominalCase(t, "task", "prefix-hold-blue",
           "move the red block to the buffer, then pick up the blue block and hold it", CaseStart(),
           {"red_in_buffer", "blue_held"}),
      NominalCase(t, "task", "prefix-place-blue",
           "move the red block to the buffer and the blue block into the red region, "
           "leaving the red block in the buffer",
           CaseStart(), {"red_in_buffer", "blue_in_red_region"}),
  };
}

std::vector<CaseSpec> CompositionCases(const LongHorizonTask& t) {
  CaseStart red_in_buffer;
  red_in_buffer.placements["red"] = PlacementAt(kRegionCentre[kBuffer] + Eigen::Vector3d(0, 0, kBlockHalf));
  return {
      NominalCase(t, "composition", "red-to-blue-region",
           "with the blue block set aside outside all regions, move the red block "
           "straight into the blue region and leave the blue block where it is",
           BlueAside(), {"red_in_blue_region", "blue_at_start"}),
      NominalCase(t, "composition", "red-before-blue",
           "with the blue block set aside outside all regions, complete the swap placing "
           "the red block in the blue region before the blue block goes into the red "
           "region",
           BlueAside(), {"success", "red_placed_first"}),
      NominalCase(t, "composition", "red-in-buffer",
           "with the red block starting in the buffer and the blue block set aside "
           "outside all regions, complete the swap",
           BlueAside(red_in_buffer), {"success"}),
  };
}

}  // namespace appl::tasks::panda::buffer_exchange
