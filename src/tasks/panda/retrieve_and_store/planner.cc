// retrieve-and-store: the goal-conditioned planner.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../goal_reader.h"
#include "../planner_base.h"
#include "retrieve_and_store.h"

namespace appl::tasks::panda::retrieve_and_store {
namespace {

// Where the goal wants the block, and the drawer.
enum class Dest { kAny, kTunnel, kTable, kHeld, kDrawer };
enum class DrawerWant { kAny, kOpen, kClosed };
struct Goal {
  Dest block = Dest::kAny;
  bool out_of_tunnel = false;  // block_out_of_tunnel requested (any destination but the tunnel)
  DrawerWant drawer = DrawerWant::kAny;
};

std::string DestName(const Dest& d) {
  switch (d) {
    case Dest::kTunnel: return "in the tunnel";
    case Dest::kTable: return "on the table";
    case Dest::kHeld: return "held";
    case Dest::kDrawer: return "in the drawer";
    default: return "anywhere";
  }
}
std::string DrawerName(const DrawerWant& w) {
  return w == DrawerWant::kOpen ? "open" : w == DrawerWant::kClosed ? "closed" : "either way";
}

// Turns a goal into wishes; throws appl::Error naming the predicate or the conflict it
// cannot pursue.
Goal ParseGoal(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  const GoalReader r(info, goal);
  Wish<Dest> block(Dest::kAny, "about the block", "the block", DestName);
  Wish<DrawerWant> drawer(DrawerWant::kAny, "about the drawer", "the drawer", DrawerName);
  Goal g;
  auto to = [&](Dest d) { return [&, d](const std::string& p) { block.Set(r, d, p); }; };
  auto drawer_to = [&](DrawerWant w) { return [&, w](const std::string& p) { drawer.Set(r, w, p); }; };
  r.Apply({
      {"success",
       [&](const std::string& p) {
         block.Set(r, Dest::kDrawer, p);
         drawer.Set(r, DrawerWant::kClosed, p);
       }},
      {"drawer_open", drawer_to(DrawerWant::kOpen)},
      {"drawer_closed", drawer_to(DrawerWant::kClosed)},
      {"block_in_tunnel", to(Dest::kTunnel)},
      {"block_out_of_tunnel", [&](const std::string&) { g.out_of_tunnel = true; }},
      {"block_on_table", to(Dest::kTable)},
      {"block_grasped", to(Dest::kHeld)},
      {"block_held", to(Dest::kHeld)},
      {"block_in_drawer", to(Dest::kDrawer)},
  });
  g.block = block.value();
  g.drawer = drawer.value();
  if (g.out_of_tunnel) {
    r.Require(g.block != Dest::kTunnel, "block_out_of_tunnel contradicts block_in_tunnel");
    if (g.block == Dest::kAny) g.block = Dest::kTable;
  }
  r.Require(!(g.block == Dest::kHeld && g.drawer == DrawerWant::kClosed),
            "the planner closes the drawer with the gripper, so it cannot hold the block with the "
            "drawer closed");
  return g;
}

enum class Ph {
  kHold, kRelease, kRise,
  kAboveHandle, kDownHandle, kGripHandle, kPull, kPush, kLetGoHandle, kUpFromHandle,
  kAboveMouth, kDownMouth, kGripEnd, kSlide, kLetGoEnd, kUpFromEnd,
  kAboveBlock, kDownBlock, kGripBlock, kLift,
  kAboveTray, kAboveSpot, kDownPlace, kLetGoBlock, kUpFromPlace,
};

// Acts only through TCP pose targets (TcpCarrot, TCP pointing down) and the binary gripper.
// Whenever a sub-task ends (or at the start), it decides the next one from the goal and the
// current predicates, in the demonstrated order: open_drawer, retrieve_tunnel_block (grasp
// the end at a mouth, slide the block out, let go), pick (grasp at the centre, lift),
// place_block_in_drawer, close_drawer.
class Planner : public PhasePlanner<TcpCarrot, Ph> {
 public:
  Planner(std::vector<std::string> goal, Goal want)
      : PhasePlanner(std::move(goal), {AtGoal::kPursue, PhaseEnd::kReplan, kYawSpeed}), want_(want) {}

 private:
  static constexpr double kTravelZ = 0.15;     // TCP height between places
  static constexpr double kAboveDz = 0.08;     // approach height over the handle
  static constexpr double kUpZ = 0.10;         // TCP height after letting go at a mouth
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.15;  // m/s with the block
  static constexpr double kSlowSpeed = 0.08;   // m/s for the last centimetres
  static constexpr double kDrawerSpeed = 0.1;  // m/s pulling or pushing the drawer
  static constexpr double kSlideSpeed = 0.08;  // m/s sliding the block out of the tunnel
  static constexpr double kYawSpeed = 1.0;     // rad/s
  static constexpr double kPullTo = 0.29;      // drawer displacement to pull to
  static constexpr double kPushTo = 0.002;     // drawer displacement to push to
  static constexpr double kPushPast = 0.003;   // push target beyond the closed position
  static constexpr double kPlaceDz = 0.003;    // block bottom above its support at release
  // mouth grasp: pad centres this far outside the roof edge (4 mm gap between finger and
  // roof edge, plus the pad half length 9.5 mm); a mouth is used when the block sticks out
  // of it by at least kMinProtrusion
  static constexpr double kMouthOut = 0.0135;
  static constexpr double kMinProtrusion = 0.027;
  static constexpr double kSlideClear = 0.012;  // slide until the block is this far past the mouth
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;

  PhaseEnd Tick(const PandaEnv& env, const Eigen::Vector3d& tcp) override {
    auto move_until = [&](bool early) {
      const bool at = Advance();
      return early || (at && Reached(tcp)) ? PhaseEnd::kNext : PhaseEnd::kRunning;
    };
    switch (step_) {
      case Ph::kHold:
        return PhaseEnd::kWaiting;
      case Ph::kRelease: case Ph::kGripHandle: case Ph::kLetGoHandle: case Ph::kGripEnd:
      case Ph::kLetGoEnd: case Ph::kGripBlock: case Ph::kLetGoBlock:
        return Gripper();
      case Ph::kPull: return move_until(env.Metric("drawer_disp") >= kPullTo);
      case Ph::kPush: return move_until(env.Metric("drawer_disp") <= kPushTo);
      case Ph::kSlide: return move_until(env.Metric("block_tunnel_clearance") >= kSlideClear);
      default: return Move(tcp);
    }
  }

  // ---- deciding the next sub-task ----
  void Decide(const PandaEnv& env) override {
    auto holds = [&](const char* p) { return env.Predicate(p); };
    const bool goal_holds = GoalHolds(env, goal());
    const bool held = holds("block_grasped");
    const bool open = holds("drawer_open"), closed = holds("drawer_closed");
    const bool in_drawer = holds("block_in_drawer"), in_tunnel = holds("block_in_tunnel");
    const bool want_open = want_.drawer == DrawerWant::kOpen;
    const bool want_closed = want_.drawer == DrawerWant::kClosed;
    const Dest dest = want_.block;
    const bool moves_block = dest == Dest::kTable || dest == Dest::kHeld || dest == Dest::kDrawer;

    if (goal_holds) {
      Plan({Ph::kHold});
    } else if (held && in_tunnel) {  // gripped at a mouth: finish sliding it out first
      side_ = env.FieldVec3("tcp_pos").x() < env.FieldVec3("tunnel_pos").x() ? -1.0 : 1.0;
      Plan({Ph::kSlide, Ph::kLetGoEnd, Ph::kUpFromEnd});
    } else if (held) {
      if (dest == Dest::kHeld) {
        Plan({Ph::kLift, Ph::kHold});
      } else if (dest == Dest::kDrawer && open) {
        Plan({Ph::kLift, Ph::kAboveTray, Ph::kDownPlace, Ph::kLetGoBlock, Ph::kUpFromPlace});
      } else {  // set it down on the table beside the tunnel, then go on from there
        Plan({Ph::kLift, Ph::kAboveSpot, Ph::kDownPlace, Ph::kLetGoBlock, Ph::kUpFromPlace});
      }
    } else if (!open && (want_open || (dest == Dest::kDrawer && !in_drawer) ||
                         ((dest == Dest::kHeld || dest == Dest::kTable) && in_drawer))) {
      Prologue(env);
      for (Ph p : {Ph::kAboveHandle, Ph::kDownHandle, Ph::kGripHandle, Ph::kPull,
                   Ph::kLetGoHandle, Ph::kUpFromHandle})
        Plan(p);
    } else if (moves_block && in_tunnel) {
      Prologue(env);
      for (Ph p : {Ph::kAboveMouth, Ph::kDownMouth, Ph::kGripEnd, Ph::kSlide, Ph::kLetGoEnd,
                   Ph::kUpFromEnd})
        Plan(p);
    } else if ((dest == Dest::kHeld || (dest == Dest::kDrawer && !in_drawer) ||
                (dest == Dest::kTable && in_drawer)) &&
               holds("block_out_of_tunnel")) {
      Prologue(env);
      for (Ph p : {Ph::kAboveBlock, Ph::kDownBlock, Ph::kGripBlock, Ph::kLift}) Plan(p);
    } else if (want_closed && !closed) {
      Prologue(env);
      for (Ph p : {Ph::kAboveHandle, Ph::kDownHandle, Ph::kGripHandle, Ph::kPush,
                   Ph::kLetGoHandle, Ph::kUpFromHandle})
        Plan(p);
    } else {
      Plan({Ph::kHold});
    }
  }

  // Before a sub-task with a free hand: open the gripper if it is closed, rise if low.
  void Prologue(const PandaEnv& env) {
    if (gripper_ > 0) Plan(Ph::kRelease);
    if (env.FieldVec3("tcp_pos").z() < kTravelZ - 0.03) Plan(Ph::kRise);
  }

  static double BlockYaw(const PandaEnv& env) {
    const auto q = env.Field("block_quat");
    const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    // the fingers close across the bar: hand x along the bar's long axis, folded into ±π/2
    return std::remainder(YawOf(quat.toRotationMatrix()), M_PI);
  }
  static Bounds BlockBounds(const PandaEnv& env) {
    const auto q = env.Field("block_quat");
    const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    return BoundsOf(env.FieldVec3("block_pos"), quat.toRotationMatrix());
  }

  // A goal at the carrot's current yaw.
  void GoHere(const Eigen::Vector3d& goal, double speed, double tol) {
    Go(goal, carrot_.yaw(), speed, tol);
  }

  void Enter(const PandaEnv& env) override {
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos"), block = env.FieldVec3("block_pos"),
                          tray = env.FieldVec3("drawer_tray_pos"),
                          tunnel = env.FieldVec3("tunnel_pos"), tcp = env.FieldVec3("tcp_pos");
    const Eigen::Vector3d here = carrot_.pos();
    auto at_z = [&](double z) { return Eigen::Vector3d(here.x(), here.y(), z); };
    switch (step_) {
      case Ph::kHold:
        GoHere(here, kSlowSpeed, kFineTol);
        break;
      case Ph::kRelease: case Ph::kLetGoHandle: case Ph::kLetGoEnd: case Ph::kLetGoBlock:
        gripper_ = -1;
        break;
      case Ph::kGripHandle: case Ph::kGripEnd: case Ph::kGripBlock:
        gripper_ = 1;
        break;
      case Ph::kRise: case Ph::kUpFromHandle: case Ph::kUpFromPlace:
        GoHere(at_z(kTravelZ), kFastSpeed, kFreeTol);
        break;
      case Ph::kAboveHandle:
        Go(handle + Eigen::Vector3d(0, 0, kAboveDz), 0.0, kFastSpeed, kFreeTol);
        break;
      case Ph::kDownHandle:
        Go(handle, 0.0, kSlowSpeed, kFineTol);
        break;
      case Ph::kPull:
        GoHere(here - Eigen::Vector3d(kTravel, 0, 0), kDrawerSpeed, kFineTol);
        break;
      case Ph::kPush:
        GoHere(here + Eigen::Vector3d(env.Metric("drawer_disp") + kPushPast, 0, 0), kDrawerSpeed,
               kFineTol);
        break;
      case Ph::kAboveMouth: {
        // the mouth the block sticks out of far enough (the near one when both do)
        const Bounds b = BlockBounds(env);
        const double near = (tunnel.x() - kRoofHalfX) - b.lo.x();
        const double far = b.hi.x() - (tunnel.x() + kRoofHalfX);
        side_ = (near >= kMinProtrusion || near >= far) ? -1.0 : 1.0;
        const double x = tunnel.x() + side_ * (kRoofHalfX + kMouthOut);
        Go(Eigen::Vector3d(x, block.y(), kTravelZ), BlockYaw(env), kFastSpeed, kFreeTol);
        break;
      }
      case Ph::kDownMouth:
        Go(Eigen::Vector3d(target_.pos.x(), block.y(), block.z()), target_.orient, kSlowSpeed, kFineTol);
        break;
      case Ph::kSlide: {
        const Bounds b = BlockBounds(env);
        const double dist = side_ < 0 ? b.hi.x() - (tunnel.x() - kRoofHalfX - kSlideClear)
                                      : (tunnel.x() + kRoofHalfX + kSlideClear) - b.lo.x();
        GoHere(here + Eigen::Vector3d(side_ * std::max(dist, 0.0) + side_ * 0.005, 0, 0),
               kSlideSpeed, kFineTol);
        break;
      }
      case Ph::kUpFromEnd:
        GoHere(at_z(kUpZ), kSlowSpeed, kFreeTol);
        break;
      case Ph::kAboveBlock:
        Go(Eigen::Vector3d(block.x(), block.y(), kTravelZ), BlockYaw(env), kFastSpeed, kFreeTol);
        break;
      case Ph::kDownBlock:
        Go(block, BlockYaw(env), kSlowSpeed, kFineTol);
        break;
      case Ph::kLift:
        GoHere(at_z(std::max(kTravelZ, here.z())), kSlowSpeed, kFreeTol);
        break;
      case Ph::kAboveTray:
        Go(Eigen::Vector3d(tray.x(), tray.y(), kTravelZ), 0.0, kCarrySpeed, kFreeTol);
        place_support_ = tray.z();
        break;
      case Ph::kAboveSpot: {
        // where a retrieval through the near mouth leaves the block
        const Eigen::Vector3d spot = tunnel + Eigen::Vector3d(-0.125, 0, 0);
        Go(Eigen::Vector3d(spot.x(), spot.y(), kTravelZ), 0.0, kCarrySpeed, kFreeTol);
        place_support_ = 0.0;
        break;
      }
      case Ph::kDownPlace: {
        // the block's bottom kPlaceDz above its support (tray floor or table), keeping the
        // block's current height below the TCP
        const double support = place_support_;
        const Bounds b = BlockBounds(env);
        const double below = tcp.z() - b.lo.z();
        GoHere(Eigen::Vector3d(here.x(), here.y(), support + kPlaceDz + below), kSlowSpeed,
               kFineTol);
        break;
      }
    }
  }

  Goal want_;
  double side_ = -1;           // mouth of the current retrieval: -1 near (-x), +1 far (+x)
  double place_support_ = 0;   // height of the surface the block is being set down on
};

}  // namespace

std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  return std::make_unique<Planner>(goal, ParseGoal(info, goal));
}

}  // namespace appl::tasks::panda::retrieve_and_store
