// pour-and-return: the goal-conditioned planner.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../goal_reader.h"
#include "../planner_base.h"
#include "pour_and_return.h"

namespace appl::tasks::panda::pour_and_return {
namespace {

// What a goal asks for, by predicate.
struct GoalNeeds {
  bool bowl = false;      // particles into the bowl (success, particles_in_bowl_ge_10)
  bool empty = false;     // container_empty
  bool region = false;    // success, container_in_region
  bool full = false;      // particles_in_container
  bool grasped = false, lifted = false, over_bowl = false, over_region = false;
  bool upright = false;
};

// Reads what a goal asks for; throws appl::Error for a goal that cannot be pursued.
GoalNeeds ParseGoal(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  const GoalReader r(info, goal);
  GoalNeeds n;
  auto sets = [](bool* flag) { return [flag](const std::string&) { *flag = true; }; };
  r.Apply({
      {"success", [&](const std::string&) { n.bowl = n.region = n.upright = true; }},
      {"particles_in_bowl_ge_10", sets(&n.bowl)},
      {"container_empty", sets(&n.empty)},
      {"container_in_region", sets(&n.region)},
      {"particles_in_container", sets(&n.full)},
      {"container_grasped", sets(&n.grasped)},
      {"container_lifted", sets(&n.lifted)},
      {"container_over_bowl", sets(&n.over_bowl)},
      {"container_over_region", sets(&n.over_region)},
      {"container_upright", sets(&n.upright)},
  });
  const bool held = n.grasped || n.lifted || n.over_bowl || n.over_region;
  r.Require(!(n.region && held), "container_in_region needs the cup released, the goal also asks it held");
  r.Require(!(n.full && (n.bowl || n.empty)), "particles_in_container contradicts pouring");
  r.Require(!(n.over_bowl && n.over_region), "the cup cannot be over the bowl and over its region");
  r.Require(!(n.region && n.over_bowl), "the cup cannot rest in its region and be over the bowl");
  return n;
}

enum class Phase {
  kOpen, kPreGrasp, kApproach, kClose, kRaise, kToPour, kTilt, kWaitPour, kRight,
  kToRegion, kLower, kRelease, kRetreat, kHold
};


// Goal-conditioned scripted planner.  Acts only through TCP pose targets (PoseCarrot) and
// the binary gripper.  At every sub-task boundary Decide() picks the next sub-task from the
// goal and the state (grasp, tilt, particle counts, cup position):
//   acquire  open, above-behind the cup, approach along the TCP axis, close, lift
//   pour     up to the travel height, to the pour pose (mouth over the bowl), roll about
//            world x to 135°, wait until the cup is empty, roll back upright
//   right    roll back upright where the cup is
//   return   up, over the return region, down until the cup is 3 mm above the table,
//            open, back off along the TCP axis
//   to-bowl / to-region / lift   the carrying prefixes of pour and return
//   hold     keep the target (the goal holds or nothing is left to do)
class Planner : public PhasePlanner<PoseCarrot, Phase> {
 public:
  Planner(std::vector<std::string> goal, GoalNeeds needs)
      : PhasePlanner(std::move(goal), {AtGoal::kPursue, PhaseEnd::kNext, kTurnSpeed}), needs_(needs) {}

 private:
  static constexpr double kTravelZ = 0.19;     // TCP height while carrying and pouring
  static constexpr double kPreGraspDist = 0.08;  // back along the TCP axis before approaching
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.15;  // m/s with the cup
  static constexpr double kSlowSpeed = 0.05;   // m/s approaching, lifting off, placing
  static constexpr double kLiftSpeed = 0.08;
  static constexpr double kTurnSpeed = 1.5;    // rad/s while moving
  static constexpr double kPourSpeed = 0.4;    // rad/s rolling the cup over
  static constexpr double kRightSpeed = 0.5;   // rad/s rolling it back
  static constexpr double kPourAngle = 135.0 * M_PI / 180.0;
  static constexpr double kPourSign = -1.0;    // roll about -x: the mouth turns toward +y
  static constexpr double kPlaceDz = 0.003;    // cup bottom above the table at release
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;
  static constexpr int kMinPourWait = 10, kMaxPourWait = 60;
  static constexpr int kHoldSteps = 20;  // a hold looks at the state again after this

  PhaseEnd Tick(const PandaEnv& env, const Eigen::Vector3d& tcp) override {
    switch (step_) {
      case Phase::kOpen: case Phase::kClose: case Phase::kRelease:
        return Gripper();
      case Phase::kWaitPour:
        return (env.Predicate("container_empty") && phase_steps_ >= kMinPourWait) ||
                       phase_steps_ >= kMaxPourWait
                   ? PhaseEnd::kNext
                   : PhaseEnd::kRunning;
      case Phase::kHold:
        return phase_steps_ >= kHoldSteps ? PhaseEnd::kNext : PhaseEnd::kRunning;
      default:
        return Move(tcp);
    }
  }

  // ---- decisions -----------------------------------------------------------------------
  void Decide(const PandaEnv& env) override {
    const bool grasped = env.Predicate("container_grasped");
    const bool upright = env.Predicate("container_upright");
    const int in_cup = static_cast<int>(env.Metric("particles_in_container"));
    const int in_bowl = static_cast<int>(env.Metric("particles_in_bowl"));
    const bool pour_wanted = (needs_.bowl && in_bowl < kBowlGoalCount && in_cup > 0) ||
                             (needs_.empty && in_cup > 0);
    const bool region_wanted = needs_.region && !env.Predicate("container_in_region");
    using P = Phase;
    std::vector<Phase> plan;
    if (grasped) {
      if (pour_wanted) {
        plan = std::vector<Phase>{P::kRaise, P::kToPour, P::kTilt, P::kWaitPour, P::kRight};
      } else if (!upright) {
        plan = std::vector<Phase>{P::kRight};
      } else if (region_wanted) {
        plan = std::vector<Phase>{P::kRaise, P::kToRegion, P::kLower, P::kRelease, P::kRetreat};
      } else if (needs_.over_bowl) {
        plan = std::vector<Phase>{P::kRaise, P::kToPour};
      } else if (needs_.over_region) {
        plan = std::vector<Phase>{P::kRaise, P::kToRegion};
      } else if (needs_.lifted) {
        plan = std::vector<Phase>{P::kRaise};
      }
    } else if (upright) {  // a fallen cup is beyond this planner
      const bool need_cup = pour_wanted || region_wanted || needs_.grasped || needs_.lifted ||
                            needs_.over_bowl || needs_.over_region;
      if (need_cup) {
        plan = std::vector<Phase>{P::kOpen, P::kPreGrasp, P::kApproach, P::kClose};
        if (!needs_.grasped || pour_wanted || region_wanted) plan.push_back(P::kRaise);
      }
    }
    if (plan.empty()) plan.push_back(Phase::kHold);  // nothing to do: hold, look again later
    for (Phase p : plan) Plan(p);
  }

  // ---- reading the state -----------------------------------------------------------------
  static Eigen::Matrix3d CupRot(const PandaEnv& env) {
    const auto q = env.Field("container_quat");
    return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
  }
  // Heading of the cup about world z folded into (-45°, 45°] (it is square).
  static double CupYaw(const PandaEnv& env) { return FoldQuarterTurn(YawOf(CupRot(env))); }
  // The TCP rotation that stands the held cup upright: the measured TCP rotation turned by
  // the shortest rotation taking the cup's axis to world z (a roll back about world x
  // after a pour).
  static Eigen::Matrix3d UprightTcpRot(const PandaEnv& env) {
    const Eigen::Quaterniond q =
        Eigen::Quaterniond::FromTwoVectors(CupRot(env).col(2), Eigen::Vector3d::UnitZ());
    return q.toRotationMatrix() * env.arm().TcpRot(env.d());
  }

  void Enter(const PandaEnv& env) override {
    const Eigen::Vector3d cup = env.FieldVec3("container_pos");
    // where the cup sits relative to the commanded TCP (fixed while it is held)
    const Eigen::Vector3d cup_from_tcp = cup - carrot_.pos();
    switch (step_) {
      case Phase::kOpen:
        gripper_ = -1;
        if (env.Metric("gripper_width") > 0.075) phase_steps_ = kGripperSteps;  // already open
        break;
      case Phase::kPreGrasp: case Phase::kApproach: {
        const double yaw = CupYaw(env);
        const Eigen::Matrix3d rot = GraspRotation(yaw);
        const Eigen::Vector3d grasp =
            cup + Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * kGraspInCup;
        if (step_ == Phase::kPreGrasp) {
          Go(grasp - kPreGraspDist * rot.col(2), rot, kFastSpeed, kTurnSpeed, kFreeTol);
        } else {
          Go(grasp, rot, kSlowSpeed, kTurnSpeed, kFineTol);
        }
        break;
      }
      case Phase::kClose: gripper_ = 1; break;
      case Phase::kRelease: gripper_ = -1; break;
      case Phase::kRaise: {
        const double z = std::max(kTravelZ, carrot_.pos().z());
        Go(Eigen::Vector3d(carrot_.pos().x(), carrot_.pos().y(), z), carrot_.rot(), kLiftSpeed,
           kTurnSpeed, kFreeTol);
        break;
      }
      case Phase::kToPour: {
        // the mouth centre relative to the TCP after rolling about world x by the pour
        // angle; the pour pose puts it over the bowl centre
        const Eigen::Vector3d mouth = cup + CupRot(env).col(2) * kCupHalfZ - carrot_.pos();
        const Eigen::Vector3d rolled = PourRoll() * mouth;
        const Eigen::Vector3d target(kBowlCentre.x() - rolled.x(), kBowlCentre.y() - rolled.y(),
                                     kTravelZ);
        Go(target, UprightTcpRot(env), kCarrySpeed, kTurnSpeed, kFreeTol);
        break;
      }
      case Phase::kTilt:
        Go(carrot_.pos(), PourRoll() * UprightTcpRot(env), kCarrySpeed, kPourSpeed, kFreeTol);
        break;
      case Phase::kRight:
        Go(carrot_.pos(), UprightTcpRot(env), kCarrySpeed, kRightSpeed, kFreeTol);
        break;
      case Phase::kToRegion: {
        const Eigen::Vector3d target(kRegionCentre.x() - cup_from_tcp.x(),
                                     kRegionCentre.y() - cup_from_tcp.y(),
                                     std::max(kTravelZ, carrot_.pos().z()));
        Go(target, UprightTcpRot(env), kCarrySpeed, kTurnSpeed, kFreeTol);
        break;
      }
      case Phase::kLower: {
        const double dz = (kCupHalfZ + kPlaceDz) - cup.z();
        Go(carrot_.pos() + Eigen::Vector3d(0, 0, dz), carrot_.rot(), kSlowSpeed, kTurnSpeed,
           kFineTol);
        break;
      }
      case Phase::kRetreat:
        Go(carrot_.pos() - kPreGraspDist * carrot_.rot().col(2), carrot_.rot(), kSlowSpeed,
           kTurnSpeed, kFreeTol);
        break;
      case Phase::kWaitPour: case Phase::kHold: break;
    }
  }

  static Eigen::Matrix3d PourRoll() {
    return Eigen::AngleAxisd(kPourSign * kPourAngle, Eigen::Vector3d::UnitX()).toRotationMatrix();
  }

  GoalNeeds needs_;
};

}  // namespace

std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  return std::make_unique<Planner>(goal, ParseGoal(info, goal));
}

}  // namespace appl::tasks::panda::pour_and_return
