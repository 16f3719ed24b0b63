// buffer-exchange: the goal-conditioned planner.
#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "../goal_reader.h"
#include "../planner_base.h"
#include "buffer_exchange.h"

namespace appl::tasks::panda::buffer_exchange {
namespace {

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

bool operator==(const BlockGoal& a, const BlockGoal& b) { return a.want == b.want && a.region == b.region; }

std::string Describe(const BlockGoal& g) {
  switch (g.want) {
    case Want::kRegion: return std::string("in the ") + kRegionName[g.region];
    case Want::kHold: return "held";
    case Want::kStay: return "where it started";
    default: return "anywhere";
  }
}

// Turns a goal into what it asks of each block; throws appl::Error naming the predicate or
// the conflict it cannot pursue.
PlanGoal ParseGoal(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  const GoalReader r(info, goal);
  std::vector<Wish<BlockGoal>> wish;
  for (int b : {kRed, kBlue})
    wish.emplace_back(BlockGoal(), std::string("for the ") + kBlockName[b] + " block",
                      std::string("the ") + kBlockName[b] + " block", Describe);
  PlanGoal g;
  auto want = [&](int b, Want w, int region, const std::string& pred) {
    wish[b].Set(r, BlockGoal{w, region}, pred);
    g.block[b] = wish[b].value();
  };
  std::vector<GoalReader::Rule> rules = {
      {"success",
       [&](const std::string& p) {
         want(kRed, Want::kRegion, kBlueRegion, p);
         want(kBlue, Want::kRegion, kRedRegion, p);
       }},
      {"red_placed_first",
       [&](const std::string& p) {
         want(kRed, Want::kRegion, kBlueRegion, p);
         g.red_first = true;
       }},
  };
  static const char* const kRegionPred[kNumRegions] = {"red_region", "blue_region", "buffer"};
  for (int b : {kRed, kBlue}) {
    const std::string name = kBlockName[b];
    for (int region = 0; region < kNumRegions; ++region)
      rules.push_back({name + "_in_" + kRegionPred[region],
                       [&want, b, region](const std::string& p) { want(b, Want::kRegion, region, p); }});
    for (const char* held : {"_grasped", "_held"})
      rules.push_back({name + held, [&want, b](const std::string& p) { want(b, Want::kHold, -1, p); }});
    rules.push_back({name + "_at_start", [&want, b](const std::string& p) { want(b, Want::kStay, -1, p); }});
  }
  r.Apply(rules);
  r.Require(!(g.block[kRed].want == Want::kHold && g.block[kBlue].want == Want::kHold),
            "the gripper cannot hold both blocks");
  r.Require(!(g.block[kRed].want == Want::kRegion && g.block[kBlue].want == Want::kRegion &&
              g.block[kRed].region == g.block[kBlue].region),
            "both blocks cannot lie in the ", kRegionName[std::max(g.block[kRed].region, 0)]);
  return g;
}

enum class Phase {
  kRise, kAboveBlock, kDownBlock, kGrip, kLift, kAboveDest, kDownDest, kRelease, kUp,
  kHolding, kRetreat, kIdle
};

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
class Planner : public PhasePlanner<TcpCarrot, Phase> {
 public:
  Planner(std::vector<std::string> goal, PlanGoal want)
      : PhasePlanner(std::move(goal), {AtGoal::kPursue, PhaseEnd::kNext, kYawSpeed}), want_(want) {}

 private:
  static constexpr double kTravelZ = 0.15;     // TCP height between places
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.15;  // m/s with a block
  static constexpr double kSlowSpeed = 0.08;   // m/s for the last centimetres
  static constexpr double kYawSpeed = 1.0;     // rad/s
  static constexpr double kPlaceDz = 0.003;    // block bottom above the table at release
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;

  PhaseEnd Tick(const PandaEnv& env, const Eigen::Vector3d& tcp) override {
    switch (step_) {
      case Phase::kGrip: case Phase::kRelease: return Gripper();
      case Phase::kHolding: case Phase::kIdle: return PhaseEnd::kWaiting;
      default: return Move(tcp);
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
    const BlockGoal& g = want_.block[b];
    switch (g.want) {
      case Want::kRegion: return In(env, b, g.region);
      case Want::kHold: return env.Predicate(b == kRed ? "red_held" : "blue_held");
      default: return true;
    }
  }
  // May block `b` be put into `region` now?
  bool MayPlace(const PandaEnv& env, int b, int region) const {
    if (!ClearOf(env, region, 1 - b)) return false;
    if (want_.red_first && b == kBlue && region == kRedRegion && !env.Predicate("red_placed_first"))
      return false;
    return true;
  }
  // Where to park block `b` out of the way: the first region clear of the other block that
  // is neither the other block's goal nor (for the red_placed_first order) the red region
  // while blue waits; -1 when none.
  int ParkRegion(const PandaEnv& env, int b) const {
    const BlockGoal& other = want_.block[1 - b];
    for (int r : {kBuffer, kRedRegion, kBlueRegion}) {
      if (other.want == Want::kRegion && other.region == r) continue;
      if (In(env, b, r) || !MayPlace(env, b, r)) continue;
      return r;
    }
    return -1;
  }

  // Chooses the next sub-task (fills the queue).
  void Decide(const PandaEnv& env) override {
    hold_ = false;
    dest_ = -1;
    // 1. a block in the gripper
    for (int b : {kRed, kBlue}) {
      if (!Grasped(env, b)) continue;
      block_ = b;
      const BlockGoal& g = want_.block[b];
      if (g.want == Want::kHold) {
        hold_ = true;
      } else if (g.want == Want::kRegion && MayPlace(env, b, g.region)) {
        dest_ = g.region;
      } else {
        dest_ = ParkRegion(env, b);
        hold_ = dest_ < 0;  // nowhere to put it: keep holding it
      }
      gripper_ = 1;
      PlanCarry();
      return;
    }
    // 2. a block whose goal region is reachable now
    for (int b : {kRed, kBlue}) {
      const BlockGoal& g = want_.block[b];
      if (g.want == Want::kRegion && !Satisfied(env, b) && MayPlace(env, b, g.region)) {
        StartMove(b, g.region, false);
        return;
      }
    }
    // 3. the swap: park the block that stands in the other's goal region
    const bool red_waits = want_.block[kRed].want == Want::kRegion && !Satisfied(env, kRed);
    const bool blue_waits = want_.block[kBlue].want == Want::kRegion && !Satisfied(env, kBlue);
    std::vector<int> order = {kRed, kBlue};
    if (want_.red_first) order = {kBlue, kRed};
    for (int b : order) {
      const int other = 1 - b;
      const bool waits = other == kRed ? red_waits : blue_waits;
      if (!waits || want_.block[b].want == Want::kStay) continue;
      if (ClearOf(env, want_.block[other].region, b)) continue;  // b is not in the way
      const int park = ParkRegion(env, b);
      if (park >= 0) {
        StartMove(b, park, false);
        return;
      }
    }
    // 4. a block to hold
    for (int b : {kRed, kBlue}) {
      if (want_.block[b].want == Want::kHold && !Satisfied(env, b)) {
        StartMove(b, -1, true);
        return;
      }
    }
    // 5. nothing to do
    Plan({Phase::kRetreat, Phase::kIdle});
  }

  void StartMove(int b, int dest, bool hold) {
    block_ = b;
    dest_ = dest;
    hold_ = hold;
    gripper_ = -1;
    if (carrot_.pos().z() < kTravelZ - kFreeTol) Plan(Phase::kRise);
    Plan({Phase::kAboveBlock, Phase::kDownBlock, Phase::kGrip});
    PlanCarry();
  }

  // Lift the grasped block, then hold it or carry it to dest_.
  void PlanCarry() {
    Plan(Phase::kLift);
    if (hold_) Plan(Phase::kHolding);
    else Plan({Phase::kAboveDest, Phase::kDownDest, Phase::kRelease, Phase::kUp});
  }

  void Enter(const PandaEnv& env) override {
    const Eigen::Vector3d here = carrot_.pos();
    const Eigen::Vector3d up(here.x(), here.y(), kTravelZ);
    switch (step_) {
      case Phase::kRise: Go(up, carrot_.yaw(), kFastSpeed, kFreeTol); break;
      case Phase::kAboveBlock: {
        const Eigen::Vector3d blk = BlockPos(env, block_);
        Go(Eigen::Vector3d(blk.x(), blk.y(), kTravelZ), BlockYaw(env, block_), kFastSpeed, kFreeTol);
        break;
      }
      case Phase::kDownBlock: {
        const Eigen::Vector3d blk = BlockPos(env, block_);
        Go(blk, target_.orient, kSlowSpeed, kFineTol);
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
      case Phase::kRetreat:
        gripper_ = -1;
        Go(Eigen::Vector3d(here.x(), here.y(), std::max(here.z(), 0.2)), carrot_.yaw(), kFastSpeed,
           kFreeTol);
        break;
      case Phase::kHolding: case Phase::kIdle: break;
    }
  }

  PlanGoal want_;
  int block_ = kRed, dest_ = -1;
  bool hold_ = false;
  Eigen::Vector3d place_tcp_ = Eigen::Vector3d::Zero();
};

}  // namespace

std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  return std::make_unique<Planner>(goal, ParseGoal(info, goal));
}

}  // namespace appl::tasks::panda::buffer_exchange
