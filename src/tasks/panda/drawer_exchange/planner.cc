// drawer-exchange: the goal-conditioned planner.
//
// A goal is a conjunction of predicates.  The planner turns it into wishes — drawer open
// or closed, the handle held, and a destination for each block (the pad, the tray, held
// in the hand, or no wish) — and, whenever a sub-task ends (and at Reset), decides the
// next sub-task from these wishes and the current state:
//   holding the handle  -> keep pulling (access still needed), push it shut (closing
//                          wished and the blocks are placed) or let go;
//   holding a block     -> carry it to its destination (lift and hold it when that is
//                          the wish; set it down at its parking spot when it has none);
//   otherwise, in order -> each block with an unmet pad/tray wish: open the drawer when
//                          the block lies in it or must go into it and the drawer is not
//                          open, else transfer it (red first, as demonstrated); open the
//                          drawer; close it; pick up a block that is to be held; grip
//                          the handle; nothing left: retreat and hold.
// A block going into the tray goes to the tray centre, or — when the other block lies in
// the tray — to the free end of the tray (drawer frame x 0.05 or 0.222).  Sub-tasks are
// sequences of phases on a TcpCarrot target; a move ends at its goal, or when the TCP
// stalls short of it for 10 steps.  A lost grasp (3 steps) while pulling, pushing or
// carrying ends the sub-task and the planner decides again.  Once the goal holds the
// planner holds still (the case runner stops at first attainment anyway).
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "../goal_reader.h"
#include "../planner_base.h"
#include "drawer_exchange.h"

namespace appl::tasks::panda::drawer_exchange {
namespace {

enum Block { kRed = 0, kBlue = 1 };
const char* const kBlockName[2] = {"red", "blue"};

enum class Dest { kNone, kPad, kTray, kHold, kPark };
const char* DestName(Dest d) {
  switch (d) {
    case Dest::kPad: return "on the pad";
    case Dest::kTray: return "in the drawer";
    case Dest::kHold: return "held in the gripper";
    default: return "nowhere in particular";
  }
}

struct GoalWishes {
  bool open = false, closed = false, handle = false;
  Dest dest[2] = {Dest::kNone, Dest::kNone};
  std::vector<std::string> block_preds[2];  // goal predicates about each block
};

// Turns a goal into wishes; throws appl::Error naming the predicate or the conflict it
// cannot pursue.
GoalWishes ParseGoal(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  const GoalReader r(info, goal);
  GoalWishes w;
  std::vector<Wish<Dest>> dest;
  for (int b : {kRed, kBlue})
    dest.emplace_back(Dest::kNone, std::string("for the ") + kBlockName[b] + " block",
                      std::string("the ") + kBlockName[b] + " block",
                      [](const Dest& d) { return std::string(DestName(d)); });
  auto set_dest = [&](int b, Dest d, const std::string& pred) {
    dest[b].Set(r, d, pred);
    w.dest[b] = d;
    w.block_preds[b].push_back(pred);
  };
  std::vector<GoalReader::Rule> rules = {
      {"success",
       [&](const std::string&) {
         w.open = true;
         set_dest(kRed, Dest::kPad, "red_on_pad");
         set_dest(kBlue, Dest::kTray, "blue_in_drawer");
       }},
      {"drawer_open", [&](const std::string&) { w.open = true; }},
      {"drawer_closed", [&](const std::string&) { w.closed = true; }},
      {"handle_grasped", [&](const std::string&) { w.handle = true; }},
  };
  for (int b : {kRed, kBlue}) {
    const std::string name = kBlockName[b];
    for (const auto& [rest, d] : {std::pair<const char*, Dest>{"_grasped", Dest::kHold}, {"_lifted", Dest::kHold},
                                  {"_in_drawer", Dest::kTray}, {"_on_pad", Dest::kPad}})
      rules.push_back({name + rest, [&set_dest, b, d = d](const std::string& g) { set_dest(b, d, g); }});
  }
  r.Apply(rules);
  r.Require(!(w.open && w.closed), "the drawer cannot be open and closed at once");
  const int held = w.handle + (w.dest[kRed] == Dest::kHold) + (w.dest[kBlue] == Dest::kHold);
  r.Require(held <= 1, "the gripper holds one thing at a time");
  r.Require(!(w.closed && (w.dest[kRed] == Dest::kHold || w.dest[kBlue] == Dest::kHold)),
            "the drawer is closed by its handle, so no block can be held when it is closed");
  r.Require(!(w.dest[kRed] == Dest::kPad && w.dest[kBlue] == Dest::kPad),
            "the planner puts one block on the pad");
  return w;
}

enum class Phase {
  kUp, kAboveHandle, kDownHandle, kGrip, kPull, kPush, kRelease, kAboveBlock, kDownBlock,
  kLift, kAboveDest, kDownDest, kRetreat, kHold
};
// A phase and the block and destination it works on.
struct Step {
  Phase phase = Phase::kHold;
  int block = kRed;
  Dest dest = Dest::kNone;
};

class Planner : public PhasePlanner<TcpCarrot, Step> {
 public:
  Planner(std::vector<std::string> goal, GoalWishes wishes)
      : PhasePlanner(std::move(goal), {AtGoal::kHoldStillThenDecide, PhaseEnd::kNext, kYawSpeed}),
        want_(std::move(wishes)) {}

 private:
  static constexpr double kTravelZ = 0.15;     // TCP height between places
  static constexpr double kLowZ = kTravelZ - 0.03;  // below this a sub-task starts by going up
  static constexpr double kAboveDz = 0.08;     // approach height over the handle
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.15;  // m/s with a block
  static constexpr double kSlowSpeed = 0.08;   // m/s for the last centimetres
  static constexpr double kPullSpeed = 0.1;    // m/s pulling or pushing the drawer
  static constexpr double kYawSpeed = 1.0;     // rad/s
  static constexpr double kPullTo = 0.29;      // drawer displacement to pull to
  static constexpr double kPushTarget = 0.002; // displacement the push aims at
  static constexpr double kPushTo = 0.004;     // the push ends below this displacement
  static constexpr double kPlaceDz = 0.003;    // block bottom above the surface at release
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;
  static constexpr int kHoldSteps = 10;        // a hold looks at the state again after this

  PhaseEnd Tick(const PandaEnv& env, const Eigen::Vector3d& tcp) override {
    switch (step_.phase) {
      case Phase::kPull:
        Advance();
        return env.Metric("drawer_disp") >= kPullTo ? PhaseEnd::kNext : PhaseEnd::kRunning;
      case Phase::kPush: {
        const bool at = Advance();
        return env.Metric("drawer_disp") <= kPushTo || (at && Reached(tcp)) ? PhaseEnd::kNext
                                                                              : PhaseEnd::kRunning;
      }
      case Phase::kGrip: case Phase::kRelease:
        return Gripper();
      case Phase::kHold:
        // Reached only while the goal does not hold: look again now and then.
        return phase_steps_ >= kHoldSteps ? PhaseEnd::kReplan : PhaseEnd::kRunning;
      default:
        return MoveUnlessStalled(tcp);
    }
  }

  // Pulling, pushing and carrying need their grasp.
  const char* GraspNeeded() const override {
    switch (step_.phase) {
      case Phase::kPull: case Phase::kPush: return "handle_grasped";
      case Phase::kLift: case Phase::kAboveDest: case Phase::kDownDest:
        return step_.block == kRed ? "red_grasped" : "blue_grasped";
      default: return nullptr;
    }
  }

  bool Satisfied(const PandaEnv& env, int b) const {
    for (const auto& g : want_.block_preds[b])
      if (!env.Predicate(g)) return false;
    return true;
  }
  static const char* PosField(int b) { return b == kRed ? "red_pos" : "blue_pos"; }
  static const char* QuatField(int b) { return b == kRed ? "red_quat" : "blue_quat"; }
  // The drawer frame's origin (face back plane, table height) in the world.
  static Eigen::Vector3d DrawerOrigin(const PandaEnv& env) {
    return env.FieldVec3("drawer_tray_pos") - kTrayCentre;
  }
  // Whether block b lies in the tray (geometrically; grasped or not).
  static bool InDrawer(const PandaEnv& env, int b) {
    return InTray(env.FieldVec3(PosField(b)) - DrawerOrigin(env));
  }

  static double BlockYaw(const PandaEnv& env, int b) {
    const auto q = env.Field(QuatField(b));
    const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    return FoldQuarterTurn(YawOf(quat.toRotationMatrix()));
  }

  // Where block b is set down (its centre's xy; z = the supporting surface).
  static Eigen::Vector3d DestPoint(const PandaEnv& env, int b, Dest d) {
    if (d == Dest::kTray) {
      const Eigen::Vector3d o = DrawerOrigin(env);
      const Eigen::Vector3d other = env.FieldVec3(PosField(1 - b)) - o;
      if (!InTray(other)) return env.FieldVec3("drawer_tray_pos");
      const double x = std::abs(other.x() - kTrayFrontX) >= std::abs(other.x() - kTrayBackX)
                           ? kTrayFrontX
                           : kTrayBackX;
      return o + Eigen::Vector3d(x, 0, kFloorTop);
    }
    if (d == Dest::kPark && b == kBlue) return Eigen::Vector3d(kBlueStart.x(), kBlueStart.y(), 0);
    return env.FieldVec3("pad_pos");  // the pad; also the red block's parking spot
  }

  void Plan(std::initializer_list<Phase> phases, int block = kRed, Dest dest = Dest::kNone) {
    for (Phase p : phases) PhasePlanner::Plan(Step{p, block, dest});
  }
  void OpenDrawer() {
    Plan({Phase::kAboveHandle, Phase::kDownHandle, Phase::kGrip, Phase::kPull, Phase::kRelease,
          Phase::kUp});
  }
  void Transfer(int b, Dest d) {
    Plan({Phase::kAboveBlock, Phase::kDownBlock, Phase::kGrip, Phase::kLift}, b, d);
    if (d == Dest::kHold) Plan({Phase::kHold}, b, d);
    else Plan({Phase::kAboveDest, Phase::kDownDest, Phase::kRelease, Phase::kUp}, b, d);
  }

  // Chooses the next sub-task from the wishes and the current state (fills the queue).
  void Decide(const PandaEnv& env) override {
    const bool open = env.Predicate("drawer_open"), closed = env.Predicate("drawer_closed");
    const double disp = env.Metric("drawer_disp");
    bool placed = true;  // every pad/tray wish met
    bool access = want_.open && !open;  // something needs the drawer opened
    for (int b : {kRed, kBlue}) {
      const Dest d = want_.dest[b];
      if (d == Dest::kNone || Satisfied(env, b)) continue;
      if (d != Dest::kHold) placed = false;
      if (InDrawer(env, b) || d == Dest::kTray) access = true;
    }
    // 1. holding the handle
    if (env.Predicate("handle_grasped")) {
      if (access && disp < kPullTo) Plan({Phase::kPull, Phase::kRelease, Phase::kUp});
      else if (want_.closed && !closed && placed && !want_.handle)
        Plan({Phase::kPush, Phase::kRelease, Phase::kUp});
      else if (want_.closed && !closed && placed) Plan({Phase::kPush, Phase::kHold});
      else if (want_.handle && placed && !access) Plan({Phase::kHold});
      else Plan({Phase::kRelease, Phase::kUp});
      return;
    }
    // 2. holding a block
    for (int b : {kRed, kBlue}) {
      if (!env.Predicate(b == kRed ? "red_grasped" : "blue_grasped")) continue;
      Dest d = want_.dest[b];
      if (d == Dest::kNone || Satisfied(env, b) || (d == Dest::kTray && !open)) d = Dest::kPark;
      if (d == Dest::kHold) {
        Plan({Phase::kGrip, Phase::kLift, Phase::kHold}, b, d);
      } else {
        Plan({Phase::kGrip, Phase::kLift, Phase::kAboveDest, Phase::kDownDest, Phase::kRelease,
              Phase::kUp}, b, d);
      }
      return;
    }
    // 3. hands free: start from the travel height
    if (env.FieldVec3("tcp_pos").z() < kLowZ) Plan({Phase::kUp});
    for (int b : {kRed, kBlue}) {
      const Dest d = want_.dest[b];
      if (d == Dest::kNone || d == Dest::kHold || Satisfied(env, b)) continue;
      if ((InDrawer(env, b) || d == Dest::kTray) && !open) OpenDrawer();
      else Transfer(b, d);
      return;
    }
    if (want_.open && !open) return OpenDrawer();
    if (want_.closed && !closed) {
      Plan({Phase::kAboveHandle, Phase::kDownHandle, Phase::kGrip, Phase::kPush});
      if (want_.handle) Plan({Phase::kHold});
      else Plan({Phase::kRelease, Phase::kUp});
      return;
    }
    for (int b : {kRed, kBlue}) {
      if (want_.dest[b] != Dest::kHold || Satisfied(env, b)) continue;
      if (InDrawer(env, b) && !open) OpenDrawer();
      else Transfer(b, Dest::kHold);
      return;
    }
    if (want_.handle) return Plan({Phase::kAboveHandle, Phase::kDownHandle, Phase::kGrip,
                                   Phase::kHold});
    Plan({Phase::kRetreat, Phase::kHold});
  }

  void Enter(const PandaEnv& env) override {
    const int b = step_.block;
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos");
    const Eigen::Vector3d up(carrot_.pos().x(), carrot_.pos().y(), kTravelZ);
    switch (step_.phase) {
      case Phase::kUp: Go(up, carrot_.yaw(), kFastSpeed, kFreeTol); break;
      case Phase::kAboveHandle:
        gripper_ = -1;
        Go(handle + Eigen::Vector3d(0, 0, kAboveDz), 0.0, kFastSpeed, kFreeTol);
        break;
      case Phase::kDownHandle: Go(handle, 0.0, kSlowSpeed, kFineTol); break;
      case Phase::kGrip: gripper_ = 1; break;
      case Phase::kRelease: gripper_ = -1; break;
      case Phase::kPull:
        Go(carrot_.pos() - Eigen::Vector3d(kTravel, 0, 0), carrot_.yaw(), kPullSpeed, kFineTol);
        break;
      case Phase::kPush:
        Go(carrot_.pos() + Eigen::Vector3d(env.Metric("drawer_disp") - kPushTarget, 0, 0),
           carrot_.yaw(), kPullSpeed, kFineTol);
        break;
      case Phase::kAboveBlock: {
        gripper_ = -1;
        const Eigen::Vector3d p = env.FieldVec3(PosField(b));
        Go(Eigen::Vector3d(p.x(), p.y(), kTravelZ), BlockYaw(env, b), kFastSpeed, kFreeTol);
        break;
      }
      case Phase::kDownBlock:
        Go(env.FieldVec3(PosField(b)), target_.orient, kSlowSpeed, kFineTol);
        break;
      case Phase::kLift: Go(up, carrot_.yaw(), kSlowSpeed, kFreeTol); break;
      case Phase::kAboveDest: {
        const Eigen::Vector3d p = DestPoint(env, b, step_.dest);
        Go(Eigen::Vector3d(p.x(), p.y(), kTravelZ), 0.0, kCarrySpeed, kFreeTol);
        break;
      }
      case Phase::kDownDest: {
        const Eigen::Vector3d p = DestPoint(env, b, step_.dest);
        Go(Eigen::Vector3d(p.x(), p.y(), p.z() + kBlockHalf + kPlaceDz), carrot_.yaw(),
           kSlowSpeed, kFineTol);
        break;
      }
      case Phase::kRetreat:
        Go(Eigen::Vector3d(carrot_.pos().x(), carrot_.pos().y(), 0.2), carrot_.yaw(), kFastSpeed,
           kFreeTol);
        break;
      case Phase::kHold: break;
    }
  }

  GoalWishes want_;
};

}  // namespace

std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  return std::make_unique<Planner>(goal, ParseGoal(info, goal));
}

}  // namespace appl::tasks::panda::drawer_exchange
