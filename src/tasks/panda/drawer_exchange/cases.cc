// drawer-exchange: the task-level and composition cases (docs/panda/drawer_exchange.md).
#include <string>
#include <vector>

#include "appl/tasks/panda/cases.h"
#include "drawer_exchange.h"

namespace appl::tasks::panda::drawer_exchange {
namespace {

constexpr int kCaseLayouts = 12;
constexpr double kCaseOpen = 0.29;    // drawer displacement of "open" starts
constexpr double kCaseBackX = 0.215;  // drawer-frame x of a block stored at the back

// The drawer open at kCaseOpen with the red block at its layout position in the tray.
CaseStart OpenDrawerStart(const PandaLayout& l) {
  CaseStart s;
  s.joints = {{"drawer_slide", kCaseOpen}};
  s.placements = {{"red", PlacementAt(RedStart(l) - Eigen::Vector3d(kCaseOpen, 0, 0))}};
  return s;
}
// The blue block resting in the tray at drawer-frame x `x` (its layout y offset kept)
// with the drawer at displacement `disp`.
std::vector<double> TrayPlacement(const PandaLayout& l, double disp, double x) {
  return {kDrawerX0 - disp + x, l.offsets[3], kFloorTop + kBlockHalf};
}

}  // namespace

// Task-level OOD: four starts near a demonstrated stage (full goal), four demonstrated
// prefix goals (from the demonstrated start).  Layouts: demonstration layouts 0-7.
std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& t) {
  const auto l = t.DemoLayouts(kCaseLayouts);
  return {
      MakeCase(t, "task", "resume-drawer-open",
               "complete the task from the drawer already open (0.29 m, the end of the "
               "demonstrated pull) with the red block inside, arm at home",
               l[0], OpenDrawerStart(l[0]), {"success"}),
      MakeCase(t, "task", "resume-red-on-pad",
               "complete the task from the demonstrated stage where the red block has "
               "just been set on its pad (drawer open), arm sent home",
               l[1], PrefixStart("red_on_pad", true), {"success"}),
      MakeCase(t, "task", "resume-red-lifted",
               "complete the task from the demonstrated stage where the red block is "
               "held and lifted out of the open drawer",
               l[2], PrefixStart("red_lifted", false), {"success"}),
      MakeCase(t, "task", "resume-blue-grasped",
               "complete the task from the demonstrated stage where the red block lies "
               "on its pad and the gripper has just closed on the blue block",
               l[3], PrefixStart("blue_grasped", false), {"success"}),
      MakeCase(t, "task", "open-drawer", "only open the drawer", l[4], CaseStart(), {"drawer_open"}),
      MakeCase(t, "task", "lift-red", "open the drawer and lift the red block out of it, holding it",
               l[5], CaseStart(), {"drawer_open", "red_lifted"}),
      MakeCase(t, "task", "red-to-pad",
               "open the drawer and move the red block onto its pad; leave the blue "
               "block where it is", l[6], CaseStart(), {"drawer_open", "red_on_pad"}),
      MakeCase(t, "task", "red-to-pad-lift-blue",
               "open the drawer, move the red block onto its pad, then pick up the "
               "blue block and hold it", l[7], CaseStart(),
               {"drawer_open", "red_on_pad", "blue_lifted"}),
  };
}

// Compositions (appendix B.3): skipped, added and reordered sub-tasks and entry states
// the demonstrations never hand over.  Layouts: demonstration layouts 8-11.
std::vector<CaseSpec> CompositionCases(const LongHorizonTask& t) {
  const auto l = t.DemoLayouts(kCaseLayouts);
  CaseStart closed_both;
  closed_both.placements = {{"blue", TrayPlacement(l[10], 0.0, kCaseBackX)}};
  CaseStart open_both = OpenDrawerStart(l[11]);
  open_both.prefix_until = "red_on_pad";
  open_both.robot_home = false;
  open_both.placements["blue"] = TrayPlacement(l[11], kCaseOpen, kTrayFrontX + 0.01);
  return {
      MakeCase(t, "composition", "store-blue-keep-red",
               "open the drawer and store the blue block in it beside the red block, "
               "which stays in the drawer; the drawer stays open",
               l[8], CaseStart(), {"drawer_open", "red_in_drawer", "blue_in_drawer"}),
      MakeCase(t, "composition", "store-blue-keep-red-close",
               "from the open drawer with the red block inside, store the blue block "
               "beside it and close the drawer",
               l[9], OpenDrawerStart(l[9]), {"drawer_closed", "red_in_drawer", "blue_in_drawer"}),
      MakeCase(t, "composition", "both-in-closed-drawer",
               "complete the task with both blocks starting inside the closed drawer "
               "(blue behind red), arm at home",
               l[10], closed_both, {"success"}),
      MakeCase(t, "composition", "both-in-open-drawer",
               "complete the task with both blocks inside the open drawer (blue in "
               "front of red); the arm starts where the demonstration sets the red "
               "block on its pad",
               l[11], open_both, {"success"}),
  };
}

}  // namespace appl::tasks::panda::drawer_exchange
