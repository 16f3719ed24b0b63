// buffer-exchange: swap a red and a blue block between their marked regions through a
// free buffer region.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  Three marked square
// regions (visual only, 10 cm, blocks rest on the table plane): the red region at
// (-0.04, 0.20) on the robot's left, where the red block starts; the blue region at
// (-0.04, -0.20) on its right, where the blue block starts; the buffer at (0.12, 0), in
// front of the robot, free.  Blocks: 4 cm cubes of 0.2 kg.  Success: the red block lies in
// the blue region and the blue block in the red region, both released.  Demonstrated
// sequence: buffer_red (red to the buffer), place_blue (blue into the red region),
// place_red (red from the buffer into the blue region).
// Layout: each block's offset (x, y) from its region centre, demonstrated within ±12 mm.
#include <algorithm>
#include <array>
#include <cmath>

#include "appl/core/error.h"
#include "appl/tasks/panda/cases.h"
#include "long_horizon.h"

namespace appl::tasks::panda {
namespace {

constexpr char kName[] = "buffer-exchange";

// ---- layout (world, m) -------------------------------------------------------------------
enum Region { kRedRegion = 0, kBlueRegion = 1, kBuffer = 2, kNumRegions = 3 };
const std::array<Eigen::Vector3d, kNumRegions> kRegionCentre = {
    Eigen::Vector3d(-0.04, 0.20, 0.0), Eigen::Vector3d(-0.04, -0.20, 0.0),
    Eigen::Vector3d(0.12, 0.0, 0.0)};
const char* const kRegionName[kNumRegions] = {"red region", "blue region", "buffer"};
constexpr double kRegionHalf = 0.05;   // marked squares: 10 cm
constexpr double kBlockHalf = 0.02;    // 4 cm cubes
constexpr double kBlockMass = 0.2;
constexpr double kOffsetHalfWidth = 0.012;
// A block lies in a region: centre within kInTol per axis of the region centre (at least
// 3/4 of its footprint on the mark), resting on the table, released.
constexpr double kInTol = 0.035;
constexpr double kRestZMin = 0.01, kRestZMax = 0.03;  // centre height of a resting block
// A region is occupied while a block's footprint overlaps its square and the block is
// below kOccupiedZ (on the table or being put down or picked up, not carried over it).
constexpr double kOccupyTol = kRegionHalf + kBlockHalf;
constexpr double kOccupiedZ = 0.06;
// A held block: grasped and its centre above this height (lifted 3 cm off the table).
constexpr double kHeldZ = 0.05;
// at_start: within 1 cm (horizontal) of the episode-start position, resting, released.
constexpr double kAtStartTol = 0.01;

Eigen::Vector3d RedStart(const PandaLayout& l) {
  return kRegionCentre[kRedRegion] + Eigen::Vector3d(l.offsets[0], l.offsets[1], kBlockHalf);
}
Eigen::Vector3d BlueStart(const PandaLayout& l) {
  return kRegionCentre[kBlueRegion] + Eigen::Vector3d(l.offsets[2], l.offsets[3], kBlockHalf);
}

bool Resting(const Eigen::Vector3d& p) { return p.z() >= kRestZMin && p.z() <= kRestZMax; }
bool CentreIn(const Eigen::Vector3d& p, int region, double tol) {
  const Eigen::Vector3d& c = kRegionCentre[region];
  return std::abs(p.x() - c.x()) <= tol && std::abs(p.y() - c.y()) <= tol;
}
bool InRegion(const Eigen::Vector3d& p, int region) { return CentreIn(p, region, kInTol) && Resting(p); }
bool Occupies(const Eigen::Vector3d& p, int region) {
  return CentreIn(p, region, kOccupyTol) && p.z() < kOccupiedZ;
}

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMGripperWidth, kMRedLift, kMBlueLift, kMRedBlueRegionDist, kMBlueRedRegionDist,
  kMRedBufferDist, kMBlueBufferDist, kMRedStartDist, kMBlueStartDist, kMTcpRedDist,
  kMTcpBlueDist, kNumMetrics
};
enum PredicateIdx {
  kPRedGrasped, kPBlueGrasped, kPRedHeld, kPBlueHeld, kPRedInRedRegion, kPRedInBlueRegion,
  kPRedInBuffer, kPBlueInRedRegion, kPBlueInBlueRegion, kPBlueInBuffer, kPRedRegionFree,
  kPBlueRegionFree, kPBufferFree, kPRedAtStart, kPBlueAtStart, kPRedPlacedFirst, kPSuccess,
  kNumPredicates
};

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "Three marked square regions lie on the table: the red region on the robot's left "
      "holds the red block, the blue region on its right holds the blue block, and a free "
      "buffer region lies in front of the robot.  Swap the blocks through the buffer: move "
      "the red block to the buffer, the blue block into the red region, then the red block "
      "from the buffer into the blue region.";
  info.success_rule =
      "red_in_blue_region and blue_in_red_region: each block rests in the region where the "
      "other started, both released";
  info.schema = LongHorizonSchema(
      kName,
      {{"red_pos", 3, FieldKind::kPoint, "world", "m", "red block centre"},
       {"red_quat", 4, FieldKind::kQuat, "world", "1", "red block orientation (w, x, y, z)"},
       {"blue_pos", 3, FieldKind::kPoint, "world", "m", "blue block centre"},
       {"blue_quat", 4, FieldKind::kQuat, "world", "1", "blue block orientation (w, x, y, z)"},
       {"red_region_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the red region on the table (where the red block starts): the blue block's goal"},
       {"blue_region_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the blue region on the table (where the blue block starts): the red block's goal"},
       {"buffer_pos", 3, FieldKind::kPoint, "world", "m", "centre of the buffer region on the table"}});
  info.metrics = {
      {"gripper_width", "m", "distance between the finger pads"},
      {"red_lift", "m", "red block height above its height at the episode start"},
      {"blue_lift", "m", "blue block height above its height at the episode start"},
      {"red_blue_region_dist", "m",
       "horizontal distance of the red block centre from the blue region centre (its goal)"},
      {"blue_red_region_dist", "m",
       "horizontal distance of the blue block centre from the red region centre (its goal)"},
      {"red_buffer_dist", "m", "horizontal distance of the red block centre from the buffer centre"},
      {"blue_buffer_dist", "m", "horizontal distance of the blue block centre from the buffer centre"},
      {"red_start_dist", "m",
       "horizontal distance of the red block centre from its position at the episode start"},
      {"blue_start_dist", "m",
       "horizontal distance of the blue block centre from its position at the episode start"},
      {"tcp_red_dist", "m", "distance of the TCP from the red block centre"},
      {"tcp_blue_dist", "m", "distance of the TCP from the blue block centre"},
  };
  info.predicates = {
      {"red_grasped", "both finger pads touch the red block"},
      {"blue_grasped", "both finger pads touch the blue block"},
      {"red_held", "red_grasped and the red block's centre is above 0.05 m (lifted 3 cm off the table)"},
      {"blue_held", "blue_grasped and the blue block's centre is above 0.05 m"},
      {"red_in_red_region",
       "the red block's centre lies within 0.035 m per axis of the red region's centre, it rests "
       "on the table (centre height 0.01-0.03 m) and no robot geom touches it"},
      {"red_in_blue_region", "as red_in_red_region, in the blue region"},
      {"red_in_buffer", "as red_in_red_region, in the buffer"},
      {"blue_in_red_region", "as red_in_red_region, for the blue block in the red region"},
      {"blue_in_blue_region", "as blue_in_red_region, in the blue region"},
      {"blue_in_buffer", "as blue_in_red_region, in the buffer"},
      {"red_region_free",
       "no block's footprint overlaps the red region's 10 cm square (centre within 0.07 m per "
       "axis) while the block is below 0.06 m"},
      {"blue_region_free", "as red_region_free, for the blue region"},
      {"buffer_free", "as red_region_free, for the buffer"},
      {"red_at_start",
       "the red block's centre is within 0.01 m (horizontal) of its position at the episode "
       "start, it rests on the table and no robot geom touches it"},
      {"blue_at_start", "as red_at_start, for the blue block"},
      {"red_placed_first",
       "episode memory: red_in_blue_region has held at a step before blue_in_red_region first "
       "held (the red block was placed at its goal before the blue block); restarts false "
       "with every reset or restored state"},
      {"success", "red_in_blue_region and blue_in_red_region"},
  };
  info.layout_vars = {
      {"red_dx", "m", "red block offset along world x from the red region's centre", kOffsetHalfWidth, "red"},
      {"red_dy", "m", "red block offset along world y from the red region's centre", kOffsetHalfWidth, "red"},
      {"blue_dx", "m", "blue block offset along world x from the blue region's centre", kOffsetHalfWidth, "blue"},
      {"blue_dy", "m", "blue block offset along world y from the blue region's centre", kOffsetHalfWidth, "blue"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : m_(model.get()),
        arm_(model),
        red_(model.BodyId("red")),
        blue_(model.BodyId("blue")),
        red_geom_(model.GeomId("red_geom")),
        blue_geom_(model.GeomId("blue_geom")) {}

  void ResetEpisode(const mjData* d) override {
    red_start_ = BodyPos(d, red_);
    blue_start_ = BodyPos(d, blue_);
    red_was_in_goal_ = blue_was_in_goal_ = red_first_ = false;
  }

  void Observe(const mjData* d, double* o) const override {
    Put(o, BodyPos(d, red_));
    Put(o + 3, BodyQuat(d, red_));
    Put(o + 7, BodyPos(d, blue_));
    Put(o + 10, BodyQuat(d, blue_));
    Put(o + 14, kRegionCentre[kRedRegion]);
    Put(o + 17, kRegionCentre[kBlueRegion]);
    Put(o + 20, kRegionCentre[kBuffer]);
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const Eigen::Vector3d red = BodyPos(d, red_), blue = BodyPos(d, blue_), tcp = arm_.TcpPos(d);
    auto hdist = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return (a - b).head<2>().norm();
    };
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMRedLift] = red.z() - red_start_.z();
    metrics[kMBlueLift] = blue.z() - blue_start_.z();
    metrics[kMRedBlueRegionDist] = hdist(red, kRegionCentre[kBlueRegion]);
    metrics[kMBlueRedRegionDist] = hdist(blue, kRegionCentre[kRedRegion]);
    metrics[kMRedBufferDist] = hdist(red, kRegionCentre[kBuffer]);
    metrics[kMBlueBufferDist] = hdist(blue, kRegionCentre[kBuffer]);
    metrics[kMRedStartDist] = hdist(red, red_start_);
    metrics[kMBlueStartDist] = hdist(blue, blue_start_);
    metrics[kMTcpRedDist] = (tcp - red).norm();
    metrics[kMTcpBlueDist] = (tcp - blue).norm();

    const bool red_grasped = arm_.BothPadsTouchGeom(d, red_geom_);
    const bool blue_grasped = arm_.BothPadsTouchGeom(d, blue_geom_);
    const bool red_free = !arm_.RobotTouchesBody(m_, d, red_);
    const bool blue_free = !arm_.RobotTouchesBody(m_, d, blue_);
    pred[kPRedGrasped] = red_grasped;
    pred[kPBlueGrasped] = blue_grasped;
    pred[kPRedHeld] = red_grasped && red.z() > kHeldZ;
    pred[kPBlueHeld] = blue_grasped && blue.z() > kHeldZ;
    pred[kPRedInRedRegion] = InRegion(red, kRedRegion) && red_free;
    pred[kPRedInBlueRegion] = InRegion(red, kBlueRegion) && red_free;
    pred[kPRedInBuffer] = InRegion(red, kBuffer) && red_free;
    pred[kPBlueInRedRegion] = InRegion(blue, kRedRegion) && blue_free;
    pred[kPBlueInBlueRegion] = InRegion(blue, kBlueRegion) && blue_free;
    pred[kPBlueInBuffer] = InRegion(blue, kBuffer) && blue_free;
    pred[kPRedRegionFree] = !Occupies(red, kRedRegion) && !Occupies(blue, kRedRegion);
    pred[kPBlueRegionFree] = !Occupies(red, kBlueRegion) && !Occupies(blue, kBlueRegion);
    pred[kPBufferFree] = !Occupies(red, kBuffer) && !Occupies(blue, kBuffer);
    pred[kPRedAtStart] = hdist(red, red_start_) <= kAtStartTol && Resting(red) && red_free;
    pred[kPBlueAtStart] = hdist(blue, blue_start_) <= kAtStartTol && Resting(blue) && blue_free;
    // order memory: red reached its goal at a step when blue had never been in its goal
    const bool red_in_goal = pred[kPRedInBlueRegion], blue_in_goal = pred[kPBlueInRedRegion];
    if (red_in_goal && !blue_was_in_goal_ && !blue_in_goal) red_first_ = true;
    red_was_in_goal_ = red_was_in_goal_ || red_in_goal;
    blue_was_in_goal_ = blue_was_in_goal_ || blue_in_goal;
    pred[kPRedPlacedFirst] = red_first_;
    pred[kPSuccess] = red_in_goal && blue_in_goal;
    return pred[kPSuccess] != 0;
  }

 private:
  const mjModel* m_;
  PandaArm arm_;
  int red_, blue_, red_geom_, blue_geom_;
  Eigen::Vector3d red_start_ = Eigen::Vector3d::Zero(), blue_start_ = Eigen::Vector3d::Zero();
  bool red_was_in_goal_ = false, blue_was_in_goal_ = false, red_first_ = false;
};

// ---- the goal-conditioned planner ----------------------------------------------------------
//
// What the goal asks of each block: nothing, a region, to be held, or to stay put.
enum class Want { kAny, kRegion, kHold, kStay };
struct BlockGoal {
  Want want = Want::kAny;
  int region = -1;  // for kRegion
};
struct PlanGoal {
  BlockGoal block[2];       // 0 red, 1 blue
  bool red_first = false;   // red_placed_first: red into the blue region before blue into the red one
};

constexpr int kRed = 0, kBlue = 1;
const char* const kBlockName[2] = {"red", "blue"};

PlanGoal ParseGoal(const std::vector<std::string>& goal) {
  PlanGoal g;
  auto want = [&](int b, Want w, int region, const std::string& pred) {
    BlockGoal& bg = g.block[b];
    const bool same = bg.want == w && bg.region == region;
    APPL_CHECK(bg.want == Want::kAny || same, "buffer-exchange planner: goal predicate '", pred,
               "' contradicts another goal predicate for the ", kBlockName[b], " block");
    bg.want = w;
    bg.region = region;
  };
  APPL_CHECK(!goal.empty(), "buffer-exchange planner: the goal needs at least one predicate");
  for (const auto& p : goal) {
    if (p == "success") {
      want(kRed, Want::kRegion, kBlueRegion, p);
      want(kBlue, Want::kRegion, kRedRegion, p);
    } else if (p == "red_in_red_region") {
      want(kRed, Want::kRegion, kRedRegion, p);
    } else if (p == "red_in_blue_region") {
      want(kRed, Want::kRegion, kBlueRegion, p);
    } else if (p == "red_in_buffer") {
      want(kRed, Want::kRegion, kBuffer, p);
    } else if (p == "blue_in_red_region") {
      want(kBlue, Want::kRegion, kRedRegion, p);
    } else if (p == "blue_in_blue_region") {
      want(kBlue, Want::kRegion, kBlueRegion, p);
    } else if (p == "blue_in_buffer") {
      want(kBlue, Want::kRegion, kBuffer, p);
    } else if (p == "red_grasped" || p == "red_held") {
      want(kRed, Want::kHold, -1, p);
    } else if (p == "blue_grasped" || p == "blue_held") {
      want(kBlue, Want::kHold, -1, p);
    } else if (p == "red_at_start") {
      want(kRed, Want::kStay, -1, p);
    } else if (p == "blue_at_start") {
      want(kBlue, Want::kStay, -1, p);
    } else if (p == "red_placed_first") {
      want(kRed, Want::kRegion, kBlueRegion, p);
      g.red_first = true;
    } else {
      APPL_CHECK(false, "buffer-exchange planner: cannot pursue goal predicate '", p,
                 "' (it pursues success, <block>_in_<region>, <block>_grasped, <block>_held, "
                 "<block>_at_start and red_placed_first)");
    }
  }
  APPL_CHECK(!(g.block[kRed].want == Want::kHold && g.block[kBlue].want == Want::kHold),
             "buffer-exchange planner: the gripper cannot hold both blocks");
  APPL_CHECK(!(g.block[kRed].want == Want::kRegion && g.block[kBlue].want == Want::kRegion &&
               g.block[kRed].region == g.block[kBlue].region),
             "buffer-exchange planner: both blocks cannot lie in the ",
             kRegionName[g.block[kRed].region]);
  return g;
}

// State-driven: whenever the gripper is empty (and at Reset) it decides the next sub-task
// from the goal and the current block positions:
//   1. a block in the gripper is carried on: held if the goal wants it held, else put into
//      its goal region when that is clear of the other block, else parked;
//   2. a block whose goal region is not yet reached and is clear of the other block is
//      moved there (red before blue; under red_placed_first blue waits for red);
//   3. when every such region is blocked by the other block (the swap), the blocker is
//      parked in the first clear region among buffer, red region, blue region that is not
//      the other block's goal (demonstrated: red to the buffer); under red_placed_first the
//      blue block is parked so that red can go first;
//   4. a block the goal wants held is picked up and held;
//   5. otherwise the arm retreats upward and waits.
// A move: rise to the travel height, over the block (grasp yaw from its orientation), down
// to its centre, close, lift, over the destination, down until the block is 3 mm above the
// table, open, up.  The TCP target is a TcpCarrot; a motion phase ends when the target has
// arrived and the TCP is within 3 mm (fine) / 1 cm (free) of it; any phase gives up after
// 300 steps, and the next decision retries whatever is still unmet.
class Planner : public PandaController {
 public:
  explicit Planner(PlanGoal goal) : goal_(goal) {}

  void Reset(const PandaEnv& env) override {
    carrot_.Reset(env.FieldVec3("tcp_pos"), YawOf(env.arm().TcpRot(env.d())));
    gripper_ = env.Predicate("red_grasped") || env.Predicate("blue_grasped") ? 1 : -1;
    Decide(env);
  }

  PandaAction Act(const PandaEnv& env) override {
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    switch (phase_) {
      case Phase::kGrip: case Phase::kRelease:
        if (phase_steps_ >= kGripperSteps) Enter(env, Next(phase_));
        break;
      case Phase::kHolding: case Phase::kIdle:
        break;
      default: {
        const bool at = carrot_.Advance(goal_pos_, goal_yaw_, speed_, kYawSpeed);
        if ((at && (tcp - goal_pos_).norm() <= tol_) || phase_steps_ >= kTimeout) Enter(env, Next(phase_));
      }
    }
    return carrot_.Action(gripper_);
  }

 private:
  enum class Phase {
    kRise, kAboveBlock, kDownBlock, kGrip, kLift, kAboveDest, kDownDest, kRelease, kUp,
    kDecide, kHolding, kRetreat, kIdle
  };

  static constexpr double kTravelZ = 0.15;     // TCP height between places
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.15;  // m/s with a block
  static constexpr double kSlowSpeed = 0.08;   // m/s for the last centimetres
  static constexpr double kYawSpeed = 1.0;     // rad/s
  static constexpr double kPlaceDz = 0.003;    // block bottom above the table at release
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;
  static constexpr int kGripperSteps = 8;
  static constexpr int kTimeout = 300;

  Phase Next(Phase p) const {
    switch (p) {
      case Phase::kRise: return Phase::kAboveBlock;
      case Phase::kAboveBlock: return Phase::kDownBlock;
      case Phase::kDownBlock: return Phase::kGrip;
      case Phase::kGrip: return Phase::kLift;
      case Phase::kLift: return hold_ ? Phase::kHolding : Phase::kAboveDest;
      case Phase::kAboveDest: return Phase::kDownDest;
      case Phase::kDownDest: return Phase::kRelease;
      case Phase::kRelease: return Phase::kUp;
      case Phase::kUp: return Phase::kDecide;
      case Phase::kRetreat: return Phase::kIdle;
      default: return p;
    }
  }

  static Eigen::Vector3d BlockPos(const PandaEnv& env, int b) {
    return env.FieldVec3(b == kRed ? "red_pos" : "blue_pos");
  }
  static double BlockYaw(const PandaEnv& env, int b) {
    const auto q = env.Field(b == kRed ? "red_quat" : "blue_quat");
    const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    return FoldQuarterTurn(YawOf(quat.toRotationMatrix()));
  }
  static bool Grasped(const PandaEnv& env, int b) {
    return env.Predicate(b == kRed ? "red_grasped" : "blue_grasped");
  }
  static bool In(const PandaEnv& env, int b, int region) {
    static const char* const names[2][kNumRegions] = {
        {"red_in_red_region", "red_in_blue_region", "red_in_buffer"},
        {"blue_in_red_region", "blue_in_blue_region", "blue_in_buffer"}};
    return env.Predicate(names[b][region]);
  }
  // Region clear of block `b` (its footprint does not overlap the square, at any height
  // below the carrying height).
  static bool ClearOf(const PandaEnv& env, int region, int b) {
    return !CentreIn(BlockPos(env, b), region, kOccupyTol) || BlockPos(env, b).z() > kOccupiedZ;
  }
  bool Satisfied(const PandaEnv& env, int b) const {
    const BlockGoal& g = goal_.block[b];
    switch (g.want) {
      case Want::kRegion: return In(env, b, g.region);
      case Want::kHold: return env.Predicate(b == kRed ? "red_held" : "blue_held");
      default: return true;
    }
  }
  // May block `b` be put into `region` now?
  bool MayPlace(const PandaEnv& env, int b, int region) const {
    if (!ClearOf(env, region, 1 - b)) return false;
    if (goal_.red_first && b == kBlue && region == kRedRegion && !env.Predicate("red_placed_first"))
      return false;
    return true;
  }
  // Where to park block `b` out of the way: the first region clear of the other block that
  // is neither the other block's goal nor (for the red_placed_first order) the red region
  // while blue waits; -1 when none.
  int ParkRegion(const PandaEnv& env, int b) const {
    const BlockGoal& other = goal_.block[1 - b];
    for (int r : {kBuffer, kRedRegion, kBlueRegion}) {
      if (other.want == Want::kRegion && other.region == r) continue;
      if (In(env, b, r) || !MayPlace(env, b, r)) continue;
      return r;
    }
    return -1;
  }

  // Chooses the next sub-task and enters its first phase.
  void Decide(const PandaEnv& env) {
    hold_ = false;
    dest_ = -1;
    // 1. a block in the gripper
    for (int b : {kRed, kBlue}) {
      if (!Grasped(env, b)) continue;
      block_ = b;
      const BlockGoal& g = goal_.block[b];
      if (g.want == Want::kHold) {
        hold_ = true;
      } else if (g.want == Want::kRegion && MayPlace(env, b, g.region)) {
        dest_ = g.region;
      } else {
        dest_ = ParkRegion(env, b);
        hold_ = dest_ < 0;  // nowhere to put it: keep holding it
      }
      gripper_ = 1;
      Enter(env, Phase::kLift);
      return;
    }
    // 2. a block whose goal region is reachable now
    for (int b : {kRed, kBlue}) {
      const BlockGoal& g = goal_.block[b];
      if (g.want == Want::kRegion && !Satisfied(env, b) && MayPlace(env, b, g.region)) {
        StartMove(env, b, g.region, false);
        return;
      }
    }
    // 3. the swap: park the block that stands in the other's goal region
    const bool red_waits = goal_.block[kRed].want == Want::kRegion && !Satisfied(env, kRed);
    const bool blue_waits = goal_.block[kBlue].want == Want::kRegion && !Satisfied(env, kBlue);
    std::vector<int> order = {kRed, kBlue};
    if (goal_.red_first) order = {kBlue, kRed};
    for (int b : order) {
      const int other = 1 - b;
      const bool waits = other == kRed ? red_waits : blue_waits;
      if (!waits || goal_.block[b].want == Want::kStay) continue;
      if (ClearOf(env, goal_.block[other].region, b)) continue;  // b is not in the way
      const int park = ParkRegion(env, b);
      if (park >= 0) {
        StartMove(env, b, park, false);
        return;
      }
    }
    // 4. a block to hold
    for (int b : {kRed, kBlue}) {
      if (goal_.block[b].want == Want::kHold && !Satisfied(env, b)) {
        StartMove(env, b, -1, true);
        return;
      }
    }
    // 5. nothing to do
    Enter(env, Phase::kRetreat);
  }

  void StartMove(const PandaEnv& env, int b, int dest, bool hold) {
    block_ = b;
    dest_ = dest;
    hold_ = hold;
    gripper_ = -1;
    Enter(env, carrot_.pos().z() < kTravelZ - kFreeTol ? Phase::kRise : Phase::kAboveBlock);
  }

  void Go(const Eigen::Vector3d& goal, double yaw, double speed, double tol) {
    goal_pos_ = goal;
    goal_yaw_ = yaw;
    speed_ = speed;
    tol_ = tol;
  }

  void Enter(const PandaEnv& env, Phase p) {
    phase_ = p;
    phase_steps_ = 0;
    const Eigen::Vector3d here = carrot_.pos();
    const Eigen::Vector3d up(here.x(), here.y(), kTravelZ);
    switch (p) {
      case Phase::kRise: Go(up, carrot_.yaw(), kFastSpeed, kFreeTol); break;
      case Phase::kAboveBlock: {
        const Eigen::Vector3d blk = BlockPos(env, block_);
        Go(Eigen::Vector3d(blk.x(), blk.y(), kTravelZ), BlockYaw(env, block_), kFastSpeed, kFreeTol);
        break;
      }
      case Phase::kDownBlock: {
        const Eigen::Vector3d blk = BlockPos(env, block_);
        Go(blk, goal_yaw_, kSlowSpeed, kFineTol);
        break;
      }
      case Phase::kGrip: gripper_ = 1; break;
      case Phase::kLift: Go(up, carrot_.yaw(), kSlowSpeed, kFreeTol); break;
      case Phase::kAboveDest: {
        // keep the block's offset in the grasp: put its centre over the region centre
        const Eigen::Vector3d offset = BlockPos(env, block_) - env.FieldVec3("tcp_pos");
        const Eigen::Vector3d c = kRegionCentre[dest_];
        place_tcp_ = Eigen::Vector3d(c.x() - offset.x(), c.y() - offset.y(),
                                     kBlockHalf + kPlaceDz - offset.z());
        Go(Eigen::Vector3d(place_tcp_.x(), place_tcp_.y(), kTravelZ), carrot_.yaw(), kCarrySpeed,
           kFreeTol);
        break;
      }
      case Phase::kDownDest: Go(place_tcp_, carrot_.yaw(), kSlowSpeed, kFineTol); break;
      case Phase::kRelease: gripper_ = -1; break;
      case Phase::kUp: Go(up, carrot_.yaw(), kFastSpeed, kFreeTol); break;
      case Phase::kDecide: Decide(env); break;
      case Phase::kRetreat:
        gripper_ = -1;
        Go(Eigen::Vector3d(here.x(), here.y(), std::max(here.z(), 0.2)), carrot_.yaw(), kFastSpeed,
           kFreeTol);
        break;
      case Phase::kHolding: case Phase::kIdle: break;
    }
  }

  PlanGoal goal_;
  TcpCarrot carrot_;
  Phase phase_ = Phase::kIdle;
  int phase_steps_ = 0;
  int block_ = kRed, dest_ = -1;
  bool hold_ = false;
  Eigen::Vector3d goal_pos_ = Eigen::Vector3d::Zero(), place_tcp_ = Eigen::Vector3d::Zero();
  double goal_yaw_ = 0, speed_ = 0, tol_ = 0, gripper_ = -1;
};

// ---- cases -------------------------------------------------------------------------------
// Where the compositions set the blue block aside: on the table in front of the robot's
// right, outside every marked region (0.16 m from the blue region's centre).
const Eigen::Vector3d kBlueAside{-0.20, -0.28, kBlockHalf};

CaseSpec MakeCase(const LongHorizonTask& task, const std::string& suite, const std::string& id,
                  const std::string& description, std::vector<std::string> goal) {
  CaseSpec c;
  c.task = task.name();
  c.suite = suite;
  c.id = suite + "/" + id;
  c.description = description;
  c.layout = task.NominalLayout();
  c.goal = std::move(goal);
  return c;
}

std::vector<double> Vec(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

class BufferExchangeTask : public LongHorizonTaskBase {
 public:
  BufferExchangeTask() : LongHorizonTaskBase(MakeInfo()) {}

  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    PandaSceneBuilder s("appl-buffer-exchange");
    auto mat = [&](const char* name, std::initializer_list<double> rgba) {
      s.asset().Add("material").Set("name", name).Set("rgba", rgba).Set("specular", 0.1)
          .Set("shininess", 0.1);
    };
    mat("region_red", {0.93, 0.62, 0.58, 1});
    mat("region_blue", {0.6, 0.7, 0.93, 1});
    mat("region_buffer", {0.92, 0.86, 0.5, 1});
    // Marked regions: visual only, so blocks rest on the table plane.
    const char* const names[kNumRegions] = {"red_region", "blue_region", "buffer"};
    const char* const mats[kNumRegions] = {"region_red", "region_blue", "region_buffer"};
    for (int r = 0; r < kNumRegions; ++r) {
      s.worldbody().Add("geom").Set("name", names[r]).Set("type", "box")
          .Set("pos", Eigen::Vector3d(kRegionCentre[r] + Eigen::Vector3d(0, 0, 0.0005)))
          .Set("size", {kRegionHalf, kRegionHalf, 0.0005}).Set("material", mats[r])
          .Set("contype", 0).Set("conaffinity", 0);
    }
    const Eigen::Vector3d half(kBlockHalf, kBlockHalf, kBlockHalf);
    s.AddBlock("red", RedStart(layout), 0.0, half, kBlockMass, "red");
    s.AddBlock("blue", BlueStart(layout), 0.0, half, kBlockMass, "blue");
    return s.ToString();
  }

  std::unique_ptr<LongHorizonInstance> Bind(const sim::Model& model,
                                            const PandaLayout& layout) const override {
    return std::make_unique<Instance>(model);
  }

  std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const override {
    return std::make_unique<Planner>(ParseGoal(goal));
  }

  std::vector<CaseSpec> TaskLevelCases() const override {
    std::vector<CaseSpec> out;
    // resume near a demonstrated stage
    {
      auto c = MakeCase(*this, "task", "resume-red-in-buffer",
                        "complete the swap with the red block already in the buffer (robot at home)",
                        {"success"});
      c.start.prefix_until = "red_in_buffer";
      out.push_back(c);
    }
    {
      auto c = MakeCase(*this, "task", "resume-blue-placed",
                        "complete the swap with the red block in the buffer and the blue block already "
                        "in the red region (robot at home)",
                        {"success"});
      c.start.prefix_until = "blue_in_red_region";
      out.push_back(c);
    }
    {
      auto c = MakeCase(*this, "task", "resume-red-in-hand",
                        "complete the swap from the red block just lifted out of the red region, "
                        "held in the gripper",
                        {"success"});
      c.start.prefix_until = "red_held";
      c.start.robot_home = false;
      out.push_back(c);
    }
    {
      auto c = MakeCase(*this, "task", "resume-blue-in-hand",
                        "complete the swap from the red block in the buffer and the blue block just "
                        "lifted, held in the gripper",
                        {"success"});
      c.start.prefix_until = "blue_held";
      c.start.robot_home = false;
      out.push_back(c);
    }
    // demonstrated prefixes
    out.push_back(MakeCase(*this, "task", "prefix-red-to-buffer",
                           "move only the red block to the buffer; the blue block stays in its region",
                           {"red_in_buffer", "blue_in_blue_region"}));
    out.push_back(MakeCase(*this, "task", "prefix-hold-red",
                           "pick up the red block and hold it lifted", {"red_held"}));
    out.push_back(MakeCase(*this, "task", "prefix-hold-blue",
                           "move the red block to the buffer, then pick up the blue block and hold it",
                           {"red_in_buffer", "blue_held"}));
    out.push_back(MakeCase(*this, "task", "prefix-place-blue",
                           "move the red block to the buffer and the blue block into the red region, "
                           "leaving the red block in the buffer",
                           {"red_in_buffer", "blue_in_red_region"}));
    return out;
  }

  std::vector<CaseSpec> CompositionCases() const override {
    std::vector<CaseSpec> out;
    {
      auto c = MakeCase(*this, "composition", "red-to-blue-region",
                        "with the blue block set aside outside all regions, move the red block "
                        "straight into the blue region and leave the blue block where it is",
                        {"red_in_blue_region", "blue_at_start"});
      c.start.placements = {{"blue", Vec(kBlueAside)}};
      out.push_back(c);
    }
    {
      auto c = MakeCase(*this, "composition", "red-before-blue",
                        "with the blue block set aside outside all regions, complete the swap placing "
                        "the red block in the blue region before the blue block goes into the red "
                        "region",
                        {"success", "red_placed_first"});
      c.start.placements = {{"blue", Vec(kBlueAside)}};
      out.push_back(c);
    }
    {
      auto c = MakeCase(*this, "composition", "red-in-buffer",
                        "with the red block starting in the buffer and the blue block set aside "
                        "outside all regions, complete the swap",
                        {"success"});
      c.start.placements = {{"red", Vec(kRegionCentre[kBuffer] + Eigen::Vector3d(0, 0, kBlockHalf))},
                            {"blue", Vec(kBlueAside)}};
      out.push_back(c);
    }
    return out;
  }
};

}  // namespace

const LongHorizonTask& BufferExchange() {
  static const BufferExchangeTask kTask;
  return kTask;
}

}  // namespace appl::tasks::panda
