// pour-and-return: grasp a cup holding 12 particles, pour them into a bowl by tilting the
// cup about a horizontal axis, bring it back upright and stand it in its marked return
// region.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  The cup (free body
// "container", 6 × 6 cm outside, 11 cm tall, 6 mm box walls and floor, 0.11 kg) starts at
// its start mark (0, -0.2) on the robot's right; the bowl (static: a 14 × 14 cm floor and
// four 4 cm walls, all boxes) stands in front at (0.11, 0); the return region (a 12 cm
// green square) lies at (0, 0.2) on the robot's left.  The particles are 12 free spheres
// (radius 7 mm, 4 g) stacked on the cup floor: a 3 × 3 layer and 3 in its hollows.
// The cup is grasped from behind and above with the TCP pitched 55° below the horizontal
// (fingers closing across its ±y walls, 3.5 cm below the rim), so the hand never hangs
// over the mouth; the pour is a roll of the TCP about world x.
// Layout: the cup's start offset (x, y), demonstrated within ±12 mm.
#include <algorithm>
#include <array>
#include <cmath>

#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/tasks/panda/cases.h"
#include "long_horizon.h"

namespace appl::tasks::panda {
namespace {

constexpr char kName[] = "pour-and-return";

// ---- layout (world, m) -------------------------------------------------------------------
const Eigen::Vector3d kStartMark{0.0, -0.20, 0.0};   // cup start (bottom centre)
const Eigen::Vector3d kRegionCentre{0.0, 0.20, 0.0};  // return region centre
const Eigen::Vector3d kBowlCentre{0.11, 0.0, 0.0};
constexpr double kOffsetHalfWidth = 0.012;
constexpr double kStartMarkHalf = 0.045;  // visual only
constexpr double kRegionHalf = 0.06;      // drawn square (visual only)
constexpr double kRegionTol = 0.025;      // container_in_region: centre within this per axis

// ---- cup (container frame: origin at the geometric centre, z along its axis) -------------
constexpr double kCupHalf = 0.03;     // outer half width (x and y)
constexpr double kCupHalfZ = 0.055;   // half height (11 cm tall)
constexpr double kCupWall = 0.006;
constexpr double kCupFloor = 0.006;
constexpr double kCupInner = kCupHalf - kCupWall;     // 0.024
constexpr double kCupFloorTop = -kCupHalfZ + kCupFloor;  // -0.049
constexpr double kCupFloorMass = 0.03, kCupWallMass = 0.02;

// ---- bowl (static, bowl frame at the table under its centre) -----------------------------
constexpr double kBowlInner = 0.07;   // interior half width
constexpr double kBowlWall = 0.012;
constexpr double kBowlBase = -0.02;   // floor and walls reach below the table (static)
constexpr double kBowlWallTop = 0.04;
constexpr double kBowlFloorTop = 0.006;

// ---- particles -----------------------------------------------------------------------------
constexpr int kNumParticles = 12;
constexpr double kParticleRadius = 0.007;
constexpr double kParticleMass = 0.004;
constexpr int kBowlGoalCount = 10;
// Contact time constant of the particles' contacts (s, 2 physics steps; their priority makes
// it apply to every contact but the finger pads'): the default 0.02 s lets a sphere falling
// at 1.7 m/s sink 1.6 cm into what it hits, through a bowl wall.
constexpr double kParticleTimeConst = 0.004;
// Damping of the particles' free joints (N·s/m, N·m·s/rad): negligible for their flight
// (0.05 /s decay of a 4 g sphere's speed) but it all but stops their spinning (inertia
// 7.8e-8 kg·m²), so they slide like grains instead of rolling like marbles.
constexpr double kParticleDamping = 0.0002;
constexpr double kParticleFriction = 0.8;

// ---- grasp ----------------------------------------------------------------------------------
constexpr double kGraspPitch = 55.0 * M_PI / 180.0;  // approach axis below the horizontal
// TCP in the container frame at the grasp: 1 cm behind the centre (toward the robot), 2 cm
// above it (3.5 cm below the rim): the hand housing then clears the rear wall by 5 mm.
const Eigen::Vector3d kGraspInCup{-0.01, 0.0, 0.02};

const std::array<const char*, kNumParticles> kParticleNames = {
    "particle_00", "particle_01", "particle_02", "particle_03", "particle_04", "particle_05",
    "particle_06", "particle_07", "particle_08", "particle_09", "particle_10", "particle_11"};

// Particle centres in the container frame at the start: a 3 × 3 layer on the floor (16 mm
// pitch, 2 mm gaps) and 3 spheres resting in its hollows, each placed 0.2-0.3 mm above
// contact so the scene starts without penetration.
Eigen::Vector3d ParticleInCup(int i) {
  const double z1 = kCupFloorTop + kParticleRadius + 0.0002;
  if (i < 9) return {0.016 * (i % 3 - 1), 0.016 * (i / 3 - 1), z1};
  // hollow: touches 4 floor-layer spheres at horizontal distance 8√2 mm
  const double h = std::sqrt(4 * kParticleRadius * kParticleRadius - 2 * 0.008 * 0.008);
  static const double kHollow[3][2] = {{-0.008, -0.008}, {0.008, 0.008}, {-0.008, 0.008}};
  return {kHollow[i - 9][0], kHollow[i - 9][1], z1 + h + 0.0003};
}

Eigen::Vector3d ContainerStart(const PandaLayout& l) {
  return kStartMark + Eigen::Vector3d(l.offsets[0], l.offsets[1], kCupHalfZ);
}

// Particle centres for a cup standing upright (yaw 0) with its centre at `cup`.
Eigen::Vector3d ParticleStart(const Eigen::Vector3d& cup, int i) { return cup + ParticleInCup(i); }

// TCP rotation of the grasp for a container heading `yaw`: pointing down, then pitched up
// about world y so the approach axis is kGraspPitch below the horizontal (toward +x),
// then turned by `yaw` about world z.
Eigen::Matrix3d GraspRotation(double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
         Eigen::AngleAxisd(-(M_PI / 2 - kGraspPitch), Eigen::Vector3d::UnitY()).toRotationMatrix() *
         TcpDown(0.0);
}

bool InBowl(const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - kBowlCentre;
  return std::abs(d.x()) <= kBowlInner && std::abs(d.y()) <= kBowlInner &&
         p.z() >= kBowlFloorTop && p.z() <= kBowlWallTop;
}
bool InCup(const Eigen::Vector3d& local) {
  return std::abs(local.x()) <= kCupInner && std::abs(local.y()) <= kCupInner &&
         local.z() >= kCupFloorTop && local.z() <= kCupHalfZ;
}

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMGripperWidth, kMContainerLift, kMContainerElevation, kMContainerTilt, kMRegionDist,
  kMBowlDist, kMTcpContainerDist, kMInBowl, kMInContainer, kMSpilled, kNumMetrics
};
enum PredicateIdx {
  kPGrasped, kPLifted, kPUpright, kPOverBowl, kPOverRegion, kPInRegion, kPBowlGe10,
  kPInContainer, kPEmpty, kPSuccess, kNumPredicates
};

constexpr double kLiftedElevation = 0.03;    // container_lifted: centre this far above rest
constexpr double kOverBowlElevation = 0.06;  // container_over_bowl: bottom 2 cm above the rim
constexpr double kRestElevation = 0.005;     // container_in_region: resting (centre within)
constexpr double kUprightTilt = 10.0 * M_PI / 180.0;

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "A cup holding 12 small spheres stands on its start mark to the robot's right, a bowl "
      "stands in front of the robot and a green return region is marked on the table to its "
      "left.  Grasp and lift the cup, pour the spheres into the bowl by tilting the cup about a "
      "horizontal axis, bring it back upright and stand it in the return region.";
  info.success_rule =
      "particles_in_bowl_ge_10 (at least 10 of the 12 particles inside the bowl) and "
      "container_in_region (resting in the return region, released) and container_upright";
  std::vector<FieldSpec> fields = {
      {"container_pos", 3, FieldKind::kPoint, "world", "m", "cup centre (geometric, 5.5 cm above its bottom)"},
      {"container_quat", 4, FieldKind::kQuat, "world", "1",
       "cup orientation (w, x, y, z); its z axis runs from the bottom to the mouth"},
  };
  for (int i = 0; i < kNumParticles; ++i)
    fields.push_back({std::string(kParticleNames[i]) + "_pos", 3, FieldKind::kPoint, "world", "m",
                      "centre of particle " + std::to_string(i)});
  fields.push_back({"bowl_pos", 3, FieldKind::kPoint, "world", "m",
                    "centre of the bowl's floor top: the particles' goal"});
  fields.push_back({"region_pos", 3, FieldKind::kPoint, "world", "m",
                    "centre of the return region on the table: the cup's goal"});
  fields.push_back({"particles_in_bowl", 1, FieldKind::kScalar, "", "1",
                    "number of particles inside the bowl"});
  fields.push_back({"particles_in_container", 1, FieldKind::kScalar, "", "1",
                    "number of particles inside the cup"});
  info.schema = LongHorizonSchema(kName, std::move(fields));
  info.metrics = {
      {"gripper_width", "m", "distance between the finger pads"},
      {"container_lift", "m", "cup centre height above its height at the episode start"},
      {"container_elevation", "m",
       "cup centre height above its height when standing on the table (0.055 m)"},
      {"container_tilt", "rad", "angle between the cup's axis and world z"},
      {"container_region_dist", "m",
       "horizontal distance of the cup centre from the return region centre"},
      {"container_bowl_dist", "m", "horizontal distance of the cup centre from the bowl centre"},
      {"tcp_container_dist", "m", "distance of the TCP from the cup's grasp point"},
      {"particles_in_bowl", "1", "particles whose centre lies inside the bowl"},
      {"particles_in_container", "1", "particles whose centre lies inside the cup"},
      {"particles_spilled", "1", "particles neither in the bowl nor in the cup"},
  };
  info.predicates = {
      {"container_grasped", "both finger pads touch the cup"},
      {"container_lifted", "container_grasped and the cup centre at least 0.03 m above its resting height"},
      {"container_upright", "the cup's axis within 10 degrees of world z"},
      {"container_over_bowl",
       "container_grasped, the cup centre horizontally inside the bowl's interior (0.07 m per "
       "axis) and the cup bottom at least 0.02 m above the bowl rim (centre 0.06 m above rest)"},
      {"container_over_region",
       "container_grasped, the cup centre within 0.025 m per axis of the return region centre "
       "and at least 0.01 m above its resting height"},
      {"container_in_region",
       "the cup centre within 0.025 m per axis of the return region centre, the cup resting on "
       "the table (centre within 0.005 m of its resting height) and no robot part touching it"},
      {"particles_in_bowl_ge_10", "at least 10 of the 12 particles inside the bowl"},
      {"particles_in_container", "all 12 particles inside the cup"},
      {"container_empty", "no particle inside the cup"},
      {"success", "particles_in_bowl_ge_10 and container_in_region and container_upright"},
  };
  info.layout_vars = {
      {"container_dx", "m", "cup start offset along world x from its start mark", kOffsetHalfWidth,
       "container"},
      {"container_dy", "m", "cup start offset along world y from its start mark", kOffsetHalfWidth,
       "container"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

// Geometry read from the simulator, shared by the binding and the planner.
struct CupState {
  Eigen::Vector3d pos;
  Eigen::Matrix3d rot;
  int in_bowl = 0, in_cup = 0;
  double tilt = 0;
};

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : arm_(model), m_(model.get()), cup_(model.BodyId("container")) {
    for (int i = 0; i < kNumParticles; ++i) particles_[i] = model.BodyId(kParticleNames[i]);
  }

  void ResetEpisode(const mjData* d) override { cup_z0_ = BodyPos(d, cup_).z(); }

  CupState Read(const mjData* d) const {
    CupState s;
    s.pos = BodyPos(d, cup_);
    s.rot = BodyRot(d, cup_);
    s.tilt = std::acos(std::clamp(s.rot(2, 2), -1.0, 1.0));
    for (int i = 0; i < kNumParticles; ++i) {
      const Eigen::Vector3d p = BodyPos(d, particles_[i]);
      s.in_bowl += InBowl(p);
      s.in_cup += InCup(s.rot.transpose() * (p - s.pos));
    }
    return s;
  }

  void Observe(const mjData* d, double* o) const override {
    const CupState s = Read(d);
    Put(o, s.pos);
    Put(o + 3, BodyQuat(d, cup_));
    for (int i = 0; i < kNumParticles; ++i) Put(o + 7 + 3 * i, BodyPos(d, particles_[i]));
    double* g = o + 7 + 3 * kNumParticles;
    Put(g, Eigen::Vector3d(kBowlCentre + Eigen::Vector3d(0, 0, kBowlFloorTop)));
    Put(g + 3, kRegionCentre);
    g[6] = s.in_bowl;
    g[7] = s.in_cup;
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const CupState s = Read(d);
    const Eigen::Vector3d tcp = arm_.TcpPos(d);
    const double elevation = s.pos.z() - kCupHalfZ;
    const Eigen::Vector3d to_region = s.pos - kRegionCentre;
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMContainerLift] = s.pos.z() - cup_z0_;
    metrics[kMContainerElevation] = elevation;
    metrics[kMContainerTilt] = s.tilt;
    metrics[kMRegionDist] = to_region.head<2>().norm();
    metrics[kMBowlDist] = (s.pos - kBowlCentre).head<2>().norm();
    metrics[kMTcpContainerDist] = (tcp - (s.pos + s.rot * kGraspInCup)).norm();
    metrics[kMInBowl] = s.in_bowl;
    metrics[kMInContainer] = s.in_cup;
    metrics[kMSpilled] = kNumParticles - s.in_bowl - s.in_cup;

    const bool grasped = arm_.BothPadsTouchBody(m_, d, cup_);
    const bool near_region =
        std::abs(to_region.x()) <= kRegionTol && std::abs(to_region.y()) <= kRegionTol;
    const Eigen::Vector3d to_bowl = s.pos - kBowlCentre;
    pred[kPGrasped] = grasped;
    pred[kPLifted] = grasped && elevation >= kLiftedElevation;
    pred[kPUpright] = s.tilt <= kUprightTilt;
    pred[kPOverBowl] = grasped && std::abs(to_bowl.x()) <= kBowlInner &&
                       std::abs(to_bowl.y()) <= kBowlInner && elevation >= kOverBowlElevation;
    pred[kPOverRegion] = grasped && near_region && elevation >= 0.01;
    pred[kPInRegion] = near_region && std::abs(elevation) <= kRestElevation &&
                       !arm_.RobotTouchesBody(m_, d, cup_);
    pred[kPBowlGe10] = s.in_bowl >= kBowlGoalCount;
    pred[kPInContainer] = s.in_cup == kNumParticles;
    pred[kPEmpty] = s.in_cup == 0;
    pred[kPSuccess] = pred[kPBowlGe10] && pred[kPInRegion] && pred[kPUpright];
    return pred[kPSuccess] != 0;
  }

 private:
  PandaArm arm_;
  const mjModel* m_;
  int cup_;
  std::array<int, kNumParticles> particles_{};
  double cup_z0_ = 0;
};

// What a goal asks for, by predicate.
struct GoalNeeds {
  bool bowl = false;      // particles into the bowl (success, particles_in_bowl_ge_10)
  bool empty = false;     // container_empty
  bool region = false;    // success, container_in_region
  bool full = false;      // particles_in_container
  bool grasped = false, lifted = false, over_bowl = false, over_region = false;
  bool upright = false;
};

GoalNeeds ParseGoal(const std::vector<std::string>& goal) {
  GoalNeeds n;
  for (const auto& g : goal) {
    if (g == "success") {
      n.bowl = n.region = n.upright = true;
    } else if (g == "particles_in_bowl_ge_10") {
      n.bowl = true;
    } else if (g == "container_empty") {
      n.empty = true;
    } else if (g == "container_in_region") {
      n.region = true;
    } else if (g == "particles_in_container") {
      n.full = true;
    } else if (g == "container_grasped") {
      n.grasped = true;
    } else if (g == "container_lifted") {
      n.lifted = true;
    } else if (g == "container_over_bowl") {
      n.over_bowl = true;
    } else if (g == "container_over_region") {
      n.over_region = true;
    } else if (g == "container_upright") {
      n.upright = true;
    } else {
      APPL_CHECK(false, "pour-and-return planner: unknown goal predicate '", g, "'");
    }
  }
  auto reject = [&](bool bad, const char* why) {
    APPL_CHECK(!bad, "pour-and-return planner: the goal cannot be pursued: ", why);
  };
  const bool held = n.grasped || n.lifted || n.over_bowl || n.over_region;
  reject(n.region && held, "container_in_region needs the cup released, the goal also asks it held");
  reject(n.full && (n.bowl || n.empty), "particles_in_container contradicts pouring");
  reject(n.over_bowl && n.over_region, "the cup cannot be over the bowl and over its region");
  reject(n.region && n.over_bowl, "the cup cannot rest in its region and be over the bowl");
  return n;
}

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
class Planner : public PandaController {
 public:
  explicit Planner(GoalNeeds needs) : needs_(needs) {}

  void Reset(const PandaEnv& env) override {
    carrot_.Reset(env.FieldVec3("tcp_pos"), env.arm().TcpRot(env.d()));
    gripper_ = env.arm().GripperCommand(env.d()) > 0 ? 1.0 : -1.0;
    Decide(env);
  }

  PandaAction Act(const PandaEnv& env) override {
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    bool done = false;
    switch (phase_) {
      case Phase::kOpen: case Phase::kClose: case Phase::kRelease:
        done = phase_steps_ >= kGripperSteps;
        break;
      case Phase::kWaitPour:
        done = (env.Predicate("container_empty") && phase_steps_ >= kMinPourWait) ||
               phase_steps_ >= kMaxPourWait;
        break;
      case Phase::kHold:
        done = phase_steps_ >= kHoldSteps;
        break;
      default: {
        const bool at = carrot_.Advance(goal_, goal_rot_, speed_, ang_speed_);
        done = at && (tcp - goal_).norm() <= tol_;
      }
    }
    if (done || phase_steps_ >= kTimeout) NextPhase(env);
    return carrot_.Action(gripper_);
  }

 private:
  enum class Phase {
    kOpen, kPreGrasp, kApproach, kClose, kRaise, kToPour, kTilt, kWaitPour, kRight,
    kToRegion, kLower, kRelease, kRetreat, kHold
  };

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
  static constexpr int kGripperSteps = 8;
  static constexpr int kMinPourWait = 10, kMaxPourWait = 60;
  static constexpr int kTimeout = 300;
  static constexpr int kHoldSteps = 20;  // a hold looks at the state again after this

  // ---- decisions -----------------------------------------------------------------------
  void Decide(const PandaEnv& env) {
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
    plan_ = plan;
    next_ = 0;
    NextPhase(env);
  }

  void NextPhase(const PandaEnv& env) {
    if (next_ >= plan_.size()) {
      Decide(env);
      return;
    }
    Enter(env, plan_[next_++]);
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

  void Go(const Eigen::Vector3d& goal, const Eigen::Matrix3d& rot, double speed, double ang_speed,
          double tol) {
    goal_ = goal;
    goal_rot_ = rot;
    speed_ = speed;
    ang_speed_ = ang_speed;
    tol_ = tol;
  }

  void Enter(const PandaEnv& env, Phase p) {
    phase_ = p;
    phase_steps_ = 0;
    const Eigen::Vector3d cup = env.FieldVec3("container_pos");
    // where the cup sits relative to the commanded TCP (fixed while it is held)
    const Eigen::Vector3d cup_from_tcp = cup - carrot_.pos();
    switch (p) {
      case Phase::kOpen:
        gripper_ = -1;
        if (env.Metric("gripper_width") > 0.075) phase_steps_ = kGripperSteps;  // already open
        break;
      case Phase::kPreGrasp: case Phase::kApproach: {
        const double yaw = CupYaw(env);
        const Eigen::Matrix3d rot = GraspRotation(yaw);
        const Eigen::Vector3d grasp =
            cup + Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * kGraspInCup;
        if (p == Phase::kPreGrasp) {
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
  PoseCarrot carrot_;
  std::vector<Phase> plan_;
  size_t next_ = 0;
  Phase phase_ = Phase::kHold;
  int phase_steps_ = 0;
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d goal_rot_ = Eigen::Matrix3d::Identity();
  double speed_ = 0, ang_speed_ = 0, tol_ = 0, gripper_ = -1;
};

class PourAndReturnTask : public LongHorizonTaskBase {
 public:
  PourAndReturnTask() : LongHorizonTaskBase(MakeInfo()) {}

  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    PandaSceneBuilder s("appl-pour-and-return");
    // 12 free particles make 72 of the model's 87 dofs, and each contact touches at most
    // two bodies: the sparse constraint Jacobian is about twice as fast as the dense one.
    s.root().Child("option").Set("jacobian", "sparse");
    auto box = [](sim::XmlElement& body, const std::string& name, const Eigen::Vector3d& centre,
                  const Eigen::Vector3d& half, const char* material) -> sim::XmlElement& {
      return body.Add("geom").Set("name", name).Set("type", "box").Set("pos", centre)
          .Set("size", half).Set("material", material);
    };
    auto mark = [&](const char* name, const Eigen::Vector3d& c, double half, const char* material) {
      s.worldbody().Add("geom").Set("name", name).Set("type", "box")
          .Set("pos", Eigen::Vector3d(c + Eigen::Vector3d(0, 0, 0.0005)))
          .Set("size", {half, half, 0.0005}).Set("material", material)
          .Set("contype", 0).Set("conaffinity", 0);
    };
    // Marks: visual only, so the cup stands on the table plane.
    mark("start_mark", kStartMark, kStartMarkHalf, "yellow");
    mark("region", kRegionCentre, kRegionHalf, "pad_green");

    // Bowl: static boxes standing on the table (floor between the walls).
    auto& bowl = s.worldbody().Add("body");
    bowl.Set("name", "bowl").Set("pos", kBowlCentre);
    const double fz = (kBowlFloorTop + kBowlBase) / 2, fh = (kBowlFloorTop - kBowlBase) / 2;
    box(bowl, "bowl_floor", {0, 0, fz}, {kBowlInner, kBowlInner, fh}, "white");
    const double wc = kBowlInner + kBowlWall / 2, wz = (kBowlWallTop + kBowlBase) / 2,
                 wh = (kBowlWallTop - kBowlBase) / 2;
    box(bowl, "bowl_wall_px", {wc, 0, wz}, {kBowlWall / 2, kBowlInner + kBowlWall, wh}, "white");
    box(bowl, "bowl_wall_nx", {-wc, 0, wz}, {kBowlWall / 2, kBowlInner + kBowlWall, wh}, "white");
    box(bowl, "bowl_wall_py", {0, wc, wz}, {kBowlInner, kBowlWall / 2, wh}, "white");
    box(bowl, "bowl_wall_ny", {0, -wc, wz}, {kBowlInner, kBowlWall / 2, wh}, "white");

    // Cup: a free body of five boxes (floor and walls), origin at its geometric centre.
    const Eigen::Vector3d cup = ContainerStart(layout);
    auto& c = s.worldbody().Add("body");
    c.Set("name", "container").Set("pos", cup);
    c.Add("freejoint").Set("name", "container_free");
    box(c, "container_floor", {0, 0, -kCupHalfZ + kCupFloor / 2}, {kCupHalf, kCupHalf, kCupFloor / 2},
        "blue").Set("mass", kCupFloorMass);
    const double wall_z = (kCupFloorTop + kCupHalfZ) / 2, wall_h = (kCupHalfZ - kCupFloorTop) / 2;
    const double wy = kCupHalf - kCupWall / 2;
    box(c, "container_wall_py", {0, wy, wall_z}, {kCupHalf, kCupWall / 2, wall_h}, "blue")
        .Set("mass", kCupWallMass);
    box(c, "container_wall_ny", {0, -wy, wall_z}, {kCupHalf, kCupWall / 2, wall_h}, "blue")
        .Set("mass", kCupWallMass);
    box(c, "container_wall_px", {wy, 0, wall_z}, {kCupWall / 2, kCupInner, wall_h}, "blue")
        .Set("mass", kCupWallMass);
    box(c, "container_wall_nx", {-wy, 0, wall_z}, {kCupWall / 2, kCupInner, wall_h}, "blue")
        .Set("mass", kCupWallMass);

    // Particles: free spheres.  Sphere-box and sphere-sphere contacts only; see the doc for
    // why these sizes, masses and contact settings neither tunnel nor jitter.
    for (int i = 0; i < kNumParticles; ++i) {
      auto& b = s.worldbody().Add("body");
      b.Set("name", kParticleNames[i]).Set("pos", ParticleStart(cup, i));
      auto& fj = b.Add("joint").Set("type", "free").Set("name", std::string(kParticleNames[i]) + "_free");
      fj.Set("damping", kParticleDamping);
      b.Add("geom").Set("name", std::string(kParticleNames[i]) + "_geom").Set("type", "sphere")
          .Set("size", {kParticleRadius}).Set("mass", kParticleMass).Set("material", "red")
          .Set("condim", 3).Set("friction", {kParticleFriction, 0.005, 0.0001}).Set("priority", 1)
          .Set("solref", {kParticleTimeConst, 1.0}).Set("solimp", {0.95, 0.99, 0.001});
    }
    return s.ToString();
  }

  std::unique_ptr<LongHorizonInstance> Bind(const sim::Model& model,
                                            const PandaLayout& layout) const override {
    return std::make_unique<Instance>(model);
  }

  std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const override {
    return std::make_unique<Planner>(ParseGoal(goal));
  }

  std::vector<CaseSpec> TaskLevelCases() const override;
  std::vector<CaseSpec> CompositionCases() const override;
};

// ---- evaluation cases -------------------------------------------------------------------
CaseSpec MakeCase(const LongHorizonTask& task, const std::string& suite, const std::string& id,
                  const std::string& description, std::vector<std::string> goal) {
  CaseSpec c;
  c.task = task.name();
  c.suite = suite;
  c.id = id;
  c.description = description;
  // demonstrated object positions: a layout drawn inside the demonstrated ranges
  c.layout = task.SampleLayout(DeriveSeed(std::string(kName) + "/" + id), id);
  c.goal = std::move(goal);
  return c;
}

// Resume from a demonstrated stage: the full-task planner runs until `stage` holds, then
// the arm stays where it is (holding the cup).
CaseSpec Resume(const LongHorizonTask& task, const std::string& id, const std::string& description,
                const std::string& stage) {
  CaseSpec c = MakeCase(task, "task", id, description, {"success"});
  c.start.prefix_until = stage;
  c.start.prefix_goal = {"success"};
  c.start.robot_home = false;
  return c;
}

std::vector<double> Point(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

std::vector<CaseSpec> PourAndReturnTask::TaskLevelCases() const {
  const LongHorizonTask& t = *this;
  return {
      Resume(t, "task/resume-container-grasped",
             "the fingers have just closed on the full cup at its start mark; complete the task",
             "container_grasped"),
      Resume(t, "task/resume-held-over-bowl",
             "the full cup is held upright over the bowl; pour, bring it back upright and return it",
             "container_over_bowl"),
      Resume(t, "task/resume-poured-tilted",
             "the particles have just been poured and the cup is still held tilted over the bowl; "
             "bring it upright and return it to its region",
             "particles_in_bowl_ge_10"),
      Resume(t, "task/resume-held-over-region",
             "the empty cup is held upright over its return region; put it down and release it",
             "container_over_region"),
      MakeCase(t, "task", "task/prefix-grasp-lift", "from home, grasp the full cup and lift it only",
               {"container_lifted"}),
      MakeCase(t, "task", "task/prefix-carry-over-bowl",
               "from home, grasp the cup and hold it over the bowl without spilling",
               {"container_over_bowl", "particles_in_container"}),
      MakeCase(t, "task", "task/prefix-pour-holding",
               "from home, pour the particles into the bowl while holding the cup",
               {"particles_in_bowl_ge_10", "container_grasped"}),
      MakeCase(t, "task", "task/prefix-pour-and-right",
               "from home, pour the particles into the bowl and hold the cup upright again",
               {"particles_in_bowl_ge_10", "container_grasped", "container_upright"}),
  };
}

std::vector<CaseSpec> PourAndReturnTask::CompositionCases() const {
  const LongHorizonTask& t = *this;
  std::vector<CaseSpec> out;
  // (a) grasp, lift and return the full cup, skipping the pour
  out.push_back(MakeCase(t, "composition", "composition/return-full-without-pouring",
                         "from home, stand the full cup upright in its return region without pouring: "
                         "all 12 particles stay in it",
                         {"container_in_region", "container_upright", "particles_in_container"}));
  // (b) the particles already lie in the bowl: return the empty cup
  CaseSpec b = MakeCase(t, "composition", "composition/return-after-particles-in-bowl",
                        "the particles already lie in the bowl and the empty cup stands on its start "
                        "mark; from home, complete the task",
                        {"success"});
  for (int i = 0; i < kNumParticles; ++i) {
    const Eigen::Vector3d p = kBowlCentre + Eigen::Vector3d(0.03 * (i % 4) - 0.045, 0.03 * (i / 4) - 0.03,
                                                            kBowlFloorTop + kParticleRadius + 0.0005);
    b.start.placements[kParticleNames[i]] = Point(p);
  }
  out.push_back(b);
  // (c) the full cup starts in the return region: pour and put it back where it stood
  CaseSpec c = MakeCase(t, "composition", "composition/complete-from-return-region",
                        "the full cup stands in its return region instead of on its start mark; from "
                        "home, complete the task",
                        {"success"});
  const Eigen::Vector3d cup = kRegionCentre + Eigen::Vector3d(0, 0, kCupHalfZ);
  c.start.placements["container"] = {cup.x(), cup.y(), cup.z(), 1, 0, 0, 0};
  for (int i = 0; i < kNumParticles; ++i) c.start.placements[kParticleNames[i]] = Point(ParticleStart(cup, i));
  out.push_back(c);
  return out;
}

}  // namespace

const LongHorizonTask& PourAndReturn() {
  static const PourAndReturnTask kTask;
  return kTask;
}

}  // namespace appl::tasks::panda
