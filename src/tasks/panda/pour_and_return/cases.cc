// pour-and-return: the task-level and composition cases (docs/panda/pour_and_return.md).
// Each case's layout is drawn inside the demonstrated ranges, seeded by its id.
#include <string>
#include <vector>

#include "appl/core/rng.h"
#include "appl/tasks/panda/cases.h"
#include "pour_and_return.h"

namespace appl::tasks::panda::pour_and_return {
namespace {

// A case "<suite>/<name>" from the layout of demonstrated object positions seeded by its id.
CaseSpec Case(const LongHorizonTask& t, const std::string& suite, const std::string& name,
              const std::string& description, CaseStart start, std::vector<std::string> goal) {
  const std::string id = suite + "/" + name;
  return MakeCase(t, suite, name, description, t.SampleLayout(DeriveSeed(std::string(kName) + "/" + id), id),
                  std::move(start), std::move(goal));
}

// Resume from a demonstrated stage: the full-task planner runs until `stage` holds, then
// the arm stays where it is (holding the cup).
CaseSpec Resume(const LongHorizonTask& t, const std::string& name, const std::string& description,
                const std::string& stage) {
  return Case(t, "task", name, description, PrefixStart(stage, false), {"success"});
}

}  // namespace

std::vector<CaseSpec> TaskLevelCases(const LongHorizonTask& t) {
  return {
      Resume(t, "resume-container-grasped",
             "the fingers have just closed on the full cup at its start mark; complete the task",
             "container_grasped"),
      Resume(t, "resume-held-over-bowl",
             "the full cup is held upright over the bowl; pour, bring it back upright and return it",
             "container_over_bowl"),
      Resume(t, "resume-poured-tilted",
             "the particles have just been poured and the cup is still held tilted over the bowl; "
             "bring it upright and return it to its region",
             "particles_in_bowl_ge_10"),
      Resume(t, "resume-held-over-region",
             "the empty cup is held upright over its return region; put it down and release it",
             "container_over_region"),
      Case(t, "task", "prefix-grasp-lift", "from home, grasp the full cup and lift it only", {},
           {"container_lifted"}),
      Case(t, "task", "prefix-carry-over-bowl",
           "from home, grasp the cup and hold it over the bowl without spilling", {},
           {"container_over_bowl", "particles_in_container"}),
      Case(t, "task", "prefix-pour-holding",
           "from home, pour the particles into the bowl while holding the cup", {},
           {"particles_in_bowl_ge_10", "container_grasped"}),
      Case(t, "task", "prefix-pour-and-right",
           "from home, pour the particles into the bowl and hold the cup upright again", {},
           {"particles_in_bowl_ge_10", "container_grasped", "container_upright"}),
  };
}

std::vector<CaseSpec> CompositionCases(const LongHorizonTask& t) {
  // (b) the particles already lie in the bowl
  CaseStart in_bowl;
  for (int i = 0; i < kNumParticles; ++i) {
    const Eigen::Vector3d p = kBowlCentre + Eigen::Vector3d(0.03 * (i % 4) - 0.045, 0.03 * (i / 4) - 0.03,
                                                            kBowlFloorTop + kParticleRadius + 0.0005);
    in_bowl.placements[kParticleNames[i]] = PlacementAt(p);
  }
  // (c) the full cup stands in the return region
  CaseStart in_region;
  const Eigen::Vector3d cup = kRegionCentre + Eigen::Vector3d(0, 0, kCupHalfZ);
  in_region.placements["container"] = PlacementAt(cup, {1, 0, 0, 0});
  for (int i = 0; i < kNumParticles; ++i) in_region.placements[kParticleNames[i]] = PlacementAt(ParticleStart(cup, i));
  return {
      // (a) grasp, lift and return the full cup, skipping the pour
      Case(t, "composition", "return-full-without-pouring",
           "from home, stand the full cup upright in its return region without pouring: "
           "all 12 particles stay in it",
           {}, {"container_in_region", "container_upright", "particles_in_container"}),
      Case(t, "composition", "return-after-particles-in-bowl",
           "the particles already lie in the bowl and the empty cup stands on its start "
           "mark; from home, complete the task",
           in_bowl, {"success"}),
      Case(t, "composition", "complete-from-return-region",
           "the full cup stands in its return region instead of on its start mark; from "
           "home, complete the task",
           in_region, {"success"}),
  };
}

}  // namespace appl::tasks::panda::pour_and_return
