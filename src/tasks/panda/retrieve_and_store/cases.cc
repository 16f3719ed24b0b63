// retrieve-and-store: the task-level and composition cases
// (docs/panda/retrieve_and_store.md), all from the nominal layout.
#include <string>
#include <vector>

#include "appl/tasks/panda/cases.h"
#include "retrieve_and_store.h"

namespace appl::tasks::panda::retrieve_and_store {
namespace {

constexpr double kCaseOpen = 0.29;  // drawer displacement of the open-drawer starts

CaseStart DrawerOpenAtHome() {
  CaseStart s;
  s.joints = {{"drawer_slide", kCaseOpen}};
  return s;
}

}  // namespace

std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& t) {
  CaseStart in_open_drawer = DrawerOpenAtHome();
  const Eigen::Vector3d p = Eigen::Vector3d(kDrawerX0 - kCaseOpen, 0, 0) + kTrayCentre +
                            Eigen::Vector3d(0, 0, kBlockHalf.z());
  in_open_drawer.placements = {{"block", PlacementAt(p, {1, 0, 0, 0})}};
  return {
      NominalCase(t, "task", "resume-drawer-open",
                  "complete the task from the demonstration state where the drawer has "
                  "just been pulled open (gripper still on the handle)",
                  PrefixStart("drawer_open", false), {"success"}),
      NominalCase(t, "task", "resume-block-on-table",
                  "complete the task with the drawer open and the block already slid out "
                  "of the tunnel onto the table (a demonstration state), robot at home",
                  PrefixStart("block_on_table", true), {"success"}),
      NominalCase(t, "task", "resume-block-held",
                  "complete the task from the demonstration state where the retrieved "
                  "block is held lifted above the table and the drawer is open",
                  PrefixStart("block_held", false), {"success"}),
      NominalCase(t, "task", "resume-block-in-open-drawer",
                  "complete the task with the block already lying in the open drawer: "
                  "only the drawer remains to be closed, robot at home",
                  in_open_drawer, {"success"}),
      NominalCase(t, "task", "open-drawer-only", "from the standard start, only open the drawer", {},
                  {"drawer_open"}),
      NominalCase(t, "task", "slide-block-out",
                  "from the standard start, open the drawer and slide the block out of the "
                  "tunnel onto the table",
                  {}, {"drawer_open", "block_on_table"}),
      NominalCase(t, "task", "retrieve-and-hold",
                  "from the standard start, open the drawer, retrieve the block from the "
                  "tunnel and hold it lifted",
                  {}, {"drawer_open", "block_held"}),
      NominalCase(t, "task", "store-before-closing",
                  "from the standard start, open the drawer and put the block into it, "
                  "stopping before the drawer is closed",
                  {}, {"drawer_open", "block_in_drawer"}),
  };
}

std::vector<CaseSpec> CompositionCases(const LongHorizonTask& t) {
  return {
      NominalCase(t, "composition", "open-drawer-complete",
                  "the drawer starts open and the robot at home: retrieve the block, store it and "
                  "close the drawer",
                  DrawerOpenAtHome(), {"success"}),
      NominalCase(t, "composition", "close-drawer-block-stays",
                  "the drawer starts open: only close it, leaving the block in the tunnel",
                  DrawerOpenAtHome(), {"drawer_closed", "block_in_tunnel"}),
      NominalCase(t, "composition", "store-leave-open",
                  "the drawer starts open: store the block in the drawer and leave the drawer open",
                  DrawerOpenAtHome(), {"block_in_drawer", "drawer_open"}),
  };
}

}  // namespace appl::tasks::panda::retrieve_and_store
