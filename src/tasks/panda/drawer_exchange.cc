// drawer-exchange: open a drawer, move the red block from the drawer onto its pad, and
// put the blue block into the drawer.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  A cabinet stands in
// front of the robot with its drawer opening toward the robot (-x): closed, the drawer
// face spans x in [0.100, 0.112]; the drawer slides on a joint limited to [0, 0.32]
// (damping 5 N·s/m, friction loss 1 N).  Its tray (interior x in [0, 0.272] behind the
// face, y in ±0.107, floor top z = 0.016, walls up to z = 0.07) holds the red block.  A
// T-shaped handle sticks out of the face along -x at height 0.06: a stem 12 mm wide
// (gripped from above, fingers closing along y) ending in a 32 mm wide cap the pads hook
// behind when pulling.  The red goal pad (visual, 9 cm square) lies at (-0.06, 0.24); the
// blue block starts at (-0.06, -0.24).  Blocks: 4 cm cubes of 0.2 kg.
// Layout: the red block's offset (x, y) in the tray and the blue block's on the table,
// each demonstrated within ±12 mm.
//
// The planner is goal-conditioned and state-driven (see "the goal-conditioned planner"
// below); the task-level and composition cases are at the end of the file and documented
// in docs/panda/drawer_exchange.md.
#include <algorithm>
#include <cmath>
#include <deque>
#include <initializer_list>
#include <string>
#include <vector>

#include "appl/core/error.h"
#include "appl/tasks/panda/cases.h"
#include "long_horizon.h"

namespace appl::tasks::panda {
namespace {

constexpr char kName[] = "drawer-exchange";

// ---- layout (world, m) -------------------------------------------------------------------
const Eigen::Vector3d kPadCentre{-0.06, 0.24, 0.0};
constexpr double kPadHalf = 0.045;
const Eigen::Vector3d kBlueStart{-0.06, -0.24, 0.02};
constexpr double kBlockHalf = 0.02;
constexpr double kBlockMass = 0.2;
constexpr double kOffsetHalfWidth = 0.012;
constexpr double kLiftedZ = 0.10;  // red_lifted / blue_lifted: centre height above this

// ---- drawer (drawer frame: x into the cabinet, origin at the face back, z from the table)
// The cabinet and its drawer are shared with retrieve-and-store (long_horizon.h).
using cabinet::kDrawerX0, cabinet::kTravel, cabinet::kOpenThreshold, cabinet::kClosedThreshold,
    cabinet::kFaceThick, cabinet::kTrayLength, cabinet::kWall, cabinet::kFloorTop, cabinet::kWallTop;
constexpr double kInnerHalfY = cabinet::kTrayHalfY;
constexpr double kInnerLength = cabinet::kTrayInnerLength;  // 0.272
const Eigen::Vector3d kHandleGrip{-0.042, 0.0, 0.06};  // stem centre
const Eigen::Vector3d kTrayCentre{kInnerLength / 2, 0.0, kFloorTop};
// The red block's nominal centre in the drawer frame.
const Eigen::Vector3d kRedInTray{0.13, 0.0, kFloorTop + kBlockHalf};

// A block lies in the tray when its whole footprint is inside the interior and its centre
// is below the wall top.
bool InTray(const Eigen::Vector3d& local) {
  return local.x() >= kBlockHalf && local.x() <= kInnerLength - kBlockHalf &&
         std::abs(local.y()) <= kInnerHalfY - kBlockHalf && local.z() >= kFloorTop &&
         local.z() <= kWallTop;
}
// A block lies on the pad when its centre is over the pad and it rests on the table.
bool OnPad(const Eigen::Vector3d& p) {
  return std::abs(p.x() - kPadCentre.x()) <= kPadHalf &&
         std::abs(p.y() - kPadCentre.y()) <= kPadHalf && p.z() >= 0.01 && p.z() <= 0.03;
}

Eigen::Vector3d RedStart(const PandaLayout& l) {
  return Eigen::Vector3d(kDrawerX0, 0, 0) + kRedInTray +
         Eigen::Vector3d(l.offsets[0], l.offsets[1], 0);
}
Eigen::Vector3d BlueStart(const PandaLayout& l) {
  return kBlueStart + Eigen::Vector3d(l.offsets[2], l.offsets[3], 0);
}

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMDrawerDisp, kMGripperWidth, kMRedLift, kMBlueLift, kMRedPadDist, kMBlueTrayDist,
  kMTcpHandleDist, kMTcpRedDist, kMTcpBlueDist, kNumMetrics
};
enum PredicateIdx {
  kPDrawerOpen, kPDrawerClosed, kPHandleGrasped, kPRedGrasped, kPBlueGrasped, kPRedInDrawer,
  kPBlueInDrawer, kPRedOnPad, kPBlueOnPad, kPRedLifted, kPBlueLifted, kPSuccess, kNumPredicates
};

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "A cabinet in front of the robot has a drawer that opens toward the robot; the red "
      "block lies inside the closed drawer, the blue block on the table to the robot's right "
      "and a green pad on the table to its left.  Open the drawer by pulling its T-handle, "
      "move the red block onto the pad, then put the blue block into the drawer.";
  info.success_rule =
      "drawer_open (displacement > 0.26 m) and red_on_pad and blue_in_drawer, both blocks "
      "released";
  info.schema = LongHorizonSchema(
      kName,
      {{"red_pos", 3, FieldKind::kPoint, "world", "m", "red block centre"},
       {"red_quat", 4, FieldKind::kQuat, "world", "1", "red block orientation (w, x, y, z)"},
       {"blue_pos", 3, FieldKind::kPoint, "world", "m", "blue block centre"},
       {"blue_quat", 4, FieldKind::kQuat, "world", "1", "blue block orientation (w, x, y, z)"},
       {"drawer_disp", 1, FieldKind::kScalar, "", "m",
        "drawer displacement out of the cabinet (0 closed, 0.32 fully open)"},
       {"handle_pos", 3, FieldKind::kPoint, "world", "m",
        "grasp point on the drawer handle's stem (moves with the drawer)"},
       {"drawer_tray_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the drawer's tray floor (moves with the drawer): the blue block's goal"},
       {"pad_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the green pad on the table: the red block's goal"}});
  info.metrics = {
      {"drawer_disp", "m", "drawer displacement out of the cabinet"},
      {"gripper_width", "m", "distance between the finger pads"},
      {"red_lift", "m", "red block height above its height at the episode start"},
      {"blue_lift", "m", "blue block height above its height at the episode start"},
      {"red_pad_dist", "m", "horizontal distance of the red block centre from the pad centre"},
      {"blue_tray_dist", "m",
       "horizontal distance of the blue block centre from the tray centre"},
      {"tcp_handle_dist", "m", "distance of the TCP from the handle grasp point"},
      {"tcp_red_dist", "m", "distance of the TCP from the red block centre"},
      {"tcp_blue_dist", "m", "distance of the TCP from the blue block centre"},
  };
  info.predicates = {
      {"drawer_open", "drawer displacement > 0.26 m"},
      {"drawer_closed", "drawer displacement < 0.01 m"},
      {"handle_grasped", "both finger pads touch the handle's stem"},
      {"red_grasped", "both finger pads touch the red block"},
      {"blue_grasped", "both finger pads touch the blue block"},
      {"red_in_drawer",
       "the red block's footprint lies inside the tray and its centre below the wall top"},
      {"blue_in_drawer",
       "the blue block's footprint lies inside the tray, its centre below the wall top, "
       "and it is not grasped"},
      {"red_on_pad",
       "the red block's centre is over the pad (within 0.045 m per axis), it rests on the "
       "table (centre height 0.01-0.03 m) and is not grasped"},
      {"blue_on_pad", "as red_on_pad, for the blue block"},
      {"red_lifted",
       "the red block is grasped and its centre is higher than 0.10 m (its bottom clears the "
       "drawer walls)"},
      {"blue_lifted", "as red_lifted, for the blue block"},
      {"success", "drawer_open and red_on_pad and blue_in_drawer"},
  };
  info.layout_vars = {
      {"red_dx", "m", "red block offset along world x in the tray", kOffsetHalfWidth, "red"},
      {"red_dy", "m", "red block offset along world y in the tray", kOffsetHalfWidth, "red"},
      {"blue_dx", "m", "blue block offset along world x on the table", kOffsetHalfWidth, "blue"},
      {"blue_dy", "m", "blue block offset along world y on the table", kOffsetHalfWidth, "blue"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : arm_(model),
        drawer_(model.BodyId("drawer")),
        red_(model.BodyId("red")),
        blue_(model.BodyId("blue")),
        red_geom_(model.GeomId("red_geom")),
        blue_geom_(model.GeomId("blue_geom")),
        stem_(model.GeomId("handle_stem")),
        slide_(model.JointQposAdr("drawer_slide")) {}

  void ResetEpisode(const mjData* d) override {
    red_z0_ = BodyPos(d, red_).z();
    blue_z0_ = BodyPos(d, blue_).z();
  }

  void Observe(const mjData* d, double* o) const override {
    const Eigen::Vector3d drawer = BodyPos(d, drawer_);
    Put(o, BodyPos(d, red_));
    Put(o + 3, BodyQuat(d, red_));
    Put(o + 7, BodyPos(d, blue_));
    Put(o + 10, BodyQuat(d, blue_));
    o[14] = d->qpos[slide_];
    Put(o + 15, Eigen::Vector3d(drawer + kHandleGrip));
    Put(o + 18, Eigen::Vector3d(drawer + kTrayCentre));
    Put(o + 21, kPadCentre);
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const double disp = d->qpos[slide_];
    const Eigen::Vector3d drawer = BodyPos(d, drawer_), red = BodyPos(d, red_),
                          blue = BodyPos(d, blue_), tcp = arm_.TcpPos(d);
    const Eigen::Vector3d tray = drawer + kTrayCentre, handle = drawer + kHandleGrip;
    metrics[kMDrawerDisp] = disp;
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMRedLift] = red.z() - red_z0_;
    metrics[kMBlueLift] = blue.z() - blue_z0_;
    metrics[kMRedPadDist] = (red - kPadCentre).head<2>().norm();
    metrics[kMBlueTrayDist] = (blue - tray).head<2>().norm();
    metrics[kMTcpHandleDist] = (tcp - handle).norm();
    metrics[kMTcpRedDist] = (tcp - red).norm();
    metrics[kMTcpBlueDist] = (tcp - blue).norm();

    const bool red_grasped = arm_.BothPadsTouchGeom(d, red_geom_);
    const bool blue_grasped = arm_.BothPadsTouchGeom(d, blue_geom_);
    pred[kPDrawerOpen] = disp > kOpenThreshold;
    pred[kPDrawerClosed] = disp < kClosedThreshold;
    pred[kPHandleGrasped] = arm_.BothPadsTouchGeom(d, stem_);
    pred[kPRedGrasped] = red_grasped;
    pred[kPBlueGrasped] = blue_grasped;
    pred[kPRedInDrawer] = InTray(red - drawer);
    pred[kPBlueInDrawer] = InTray(blue - drawer) && !blue_grasped;
    pred[kPRedOnPad] = OnPad(red) && !red_grasped;
    pred[kPBlueOnPad] = OnPad(blue) && !blue_grasped;
    pred[kPRedLifted] = red_grasped && red.z() > kLiftedZ;
    pred[kPBlueLifted] = blue_grasped && blue.z() > kLiftedZ;
    pred[kPSuccess] = pred[kPDrawerOpen] && pred[kPRedOnPad] && pred[kPBlueInDrawer];
    return pred[kPSuccess] != 0;
  }

 private:
  PandaArm arm_;
  int drawer_, red_, blue_, red_geom_, blue_geom_, stem_, slide_;
  double red_z0_ = 0, blue_z0_ = 0;
};

// ---- the goal-conditioned planner -------------------------------------------------------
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

// Tray spots (drawer frame x) for a block stored beside the other one.
constexpr double kTrayFrontX = 0.05, kTrayBackX = 0.222;

struct GoalWishes {
  bool open = false, closed = false, handle = false;
  Dest dest[2] = {Dest::kNone, Dest::kNone};
  std::vector<std::string> block_preds[2];  // goal predicates about each block
};

std::string JoinGoal(const std::vector<std::string>& goal) {
  std::string s;
  for (const auto& g : goal) s += (s.empty() ? "" : ", ") + g;
  return "{" + s + "}";
}

// Parses a goal; throws appl::Error naming the predicate or the conflict it cannot pursue.
GoalWishes ParseGoal(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  const std::string what = "drawer-exchange planner: goal " + JoinGoal(goal);
  APPL_CHECK(!goal.empty(), what, ": needs at least one predicate");
  GoalWishes w;
  std::string dest_pred[2];
  auto set_dest = [&](int b, Dest d, const std::string& pred) {
    APPL_CHECK(w.dest[b] == Dest::kNone || w.dest[b] == d, what, " cannot be pursued: '",
               dest_pred[b], "' and '", pred, "' want the ", kBlockName[b], " block ",
               DestName(w.dest[b]), " and ", DestName(d));
    w.dest[b] = d;
    dest_pred[b] = pred;
    w.block_preds[b].push_back(pred);
  };
  for (const auto& g : goal) {
    info.PredicateIndex(g);  // throws for an unknown name, listing the known ones
    if (g == "success") {
      w.open = true;
      set_dest(kRed, Dest::kPad, "red_on_pad");
      set_dest(kBlue, Dest::kTray, "blue_in_drawer");
    } else if (g == "drawer_open") {
      w.open = true;
    } else if (g == "drawer_closed") {
      w.closed = true;
    } else if (g == "handle_grasped") {
      w.handle = true;
    } else {
      const int b = g.rfind("red_", 0) == 0 ? kRed : kBlue;
      const std::string rest = g.substr(b == kRed ? 4 : 5);
      if (rest == "grasped" || rest == "lifted") set_dest(b, Dest::kHold, g);
      else if (rest == "in_drawer") set_dest(b, Dest::kTray, g);
      else if (rest == "on_pad") set_dest(b, Dest::kPad, g);
      else APPL_CHECK(false, what, ": the planner has no sub-task for '", g, "'");
    }
  }
  APPL_CHECK(!(w.open && w.closed), what,
             " cannot be pursued: the drawer cannot be open and closed at once");
  const int held = w.handle + (w.dest[kRed] == Dest::kHold) + (w.dest[kBlue] == Dest::kHold);
  APPL_CHECK(held <= 1, what, " cannot be pursued: the gripper holds one thing at a time");
  APPL_CHECK(!(w.closed && (w.dest[kRed] == Dest::kHold || w.dest[kBlue] == Dest::kHold)), what,
             " cannot be pursued: the drawer is closed by its handle, so no block can be held "
             "when it is closed");
  APPL_CHECK(!(w.dest[kRed] == Dest::kPad && w.dest[kBlue] == Dest::kPad), what,
             " cannot be pursued: the planner puts one block on the pad");
  return w;
}

class Planner : public PandaController {
 public:
  explicit Planner(std::vector<std::string> goal, GoalWishes wishes)
      : task_goal_(std::move(goal)), want_(std::move(wishes)) {}

  void Reset(const PandaEnv& env) override {
    const Eigen::Matrix3d r = env.arm().TcpRot(env.d());
    carrot_.Reset(env.FieldVec3("tcp_pos"), YawOf(r));
    last_tcp_ = env.FieldVec3("tcp_pos");
    gripper_ = env.arm().GripperCommand(env.d()) > 0 ? 1.0 : -1.0;
    goal_held_ = false;
    queue_.clear();
    Decide(env);
    NextPhase(env);
  }

  PandaAction Act(const PandaEnv& env) override {
    // The goal holds: stop pursuing and hold still; decide afresh if it is lost again.
    if (GoalHolds(env)) {
      goal_held_ = true;
      return carrot_.Action(gripper_);
    }
    if (goal_held_) {
      goal_held_ = false;
      Replan(env);
    }
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    // Pulling, pushing and carrying need their grasp: 3 steps without it end the sub-task.
    const char* needs = nullptr;
    switch (step_.phase) {
      case Phase::kPull: case Phase::kPush: needs = "handle_grasped"; break;
      case Phase::kLift: case Phase::kAboveDest: case Phase::kDownDest:
        needs = step_.block == kRed ? "red_grasped" : "blue_grasped";
        break;
      default: break;
    }
    lost_steps_ = needs && !env.Predicate(needs) ? lost_steps_ + 1 : 0;
    if (lost_steps_ >= kLostSteps) {
      Replan(env);
      return carrot_.Action(gripper_);
    }
    switch (step_.phase) {
      case Phase::kPull:
        carrot_.Advance(goal_, goal_yaw_, kPullSpeed, kYawSpeed);
        if (env.Metric("drawer_disp") >= kPullTo || Timeout()) NextPhase(env);
        break;
      case Phase::kPush: {
        const bool at = carrot_.Advance(goal_, goal_yaw_, kPullSpeed, kYawSpeed);
        if (env.Metric("drawer_disp") <= kPushTo || (at && (tcp - goal_).norm() <= tol_) ||
            Timeout())
          NextPhase(env);
        break;
      }
      case Phase::kGrip: case Phase::kRelease:
        if (phase_steps_ >= kGripperSteps) NextPhase(env);
        break;
      case Phase::kHold:
        // Reached only while the goal does not hold: look again now and then.
        if (phase_steps_ >= kHoldSteps) Replan(env);
        break;
      default: {
        // A move ends at its goal, or when the TCP has stalled short of it (e.g. a block
        // held off-centre touches the table first), or at the timeout.
        const bool at = carrot_.Advance(goal_, goal_yaw_, speed_, kYawSpeed);
        stall_steps_ = at && (tcp - last_tcp_).norm() < kStallMove ? stall_steps_ + 1 : 0;
        if ((at && (tcp - goal_).norm() <= tol_) || stall_steps_ >= kStallSteps || Timeout())
          NextPhase(env);
      }
    }
    last_tcp_ = tcp;
    return carrot_.Action(gripper_);
  }

 private:
  enum class Phase {
    kUp, kAboveHandle, kDownHandle, kGrip, kPull, kPush, kRelease, kAboveBlock, kDownBlock,
    kLift, kAboveDest, kDownDest, kRetreat, kHold
  };
  struct Step {
    Phase phase = Phase::kHold;
    int block = kRed;
    Dest dest = Dest::kNone;
  };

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
  static constexpr int kGripperSteps = 8;
  static constexpr int kTimeout = 300;
  static constexpr int kLostSteps = 3;
  static constexpr int kHoldSteps = 10;
  static constexpr double kStallMove = 2e-4;  // m per step: the TCP counts as stalled
  static constexpr int kStallSteps = 10;

  bool Timeout() const { return phase_steps_ >= kTimeout; }

  bool GoalHolds(const PandaEnv& env) const {
    for (const auto& g : task_goal_)
      if (!env.Predicate(g)) return false;
    return true;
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

  void Go(const Eigen::Vector3d& goal, double yaw, double speed, double tol) {
    goal_ = goal;
    goal_yaw_ = yaw;
    speed_ = speed;
    tol_ = tol;
  }

  void Plan(std::initializer_list<Phase> phases, int block = kRed, Dest dest = Dest::kNone) {
    for (Phase p : phases) queue_.push_back({p, block, dest});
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

  // Chooses the next sub-task from the wishes and the current state (fills queue_).
  void Decide(const PandaEnv& env) {
    queue_.clear();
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

  void Replan(const PandaEnv& env) {
    Decide(env);
    NextPhase(env);
  }

  void NextPhase(const PandaEnv& env) {
    if (queue_.empty()) Decide(env);
    step_ = queue_.front();
    queue_.pop_front();
    Enter(env);
  }

  void Enter(const PandaEnv& env) {
    phase_steps_ = 0;
    lost_steps_ = 0;
    stall_steps_ = 0;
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
        Go(env.FieldVec3(PosField(b)), goal_yaw_, kSlowSpeed, kFineTol);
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

  std::vector<std::string> task_goal_;
  GoalWishes want_;
  TcpCarrot carrot_;
  std::deque<Step> queue_;
  Step step_;
  int phase_steps_ = 0, lost_steps_ = 0, stall_steps_ = 0;
  Eigen::Vector3d last_tcp_ = Eigen::Vector3d::Zero();
  bool goal_held_ = false;
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
  double goal_yaw_ = 0, speed_ = 0, tol_ = 0, gripper_ = -1;
};

class DrawerExchangeTask : public LongHorizonTaskBase {
 public:
  DrawerExchangeTask() : LongHorizonTaskBase(MakeInfo()) {}

  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    PandaSceneBuilder s("appl-drawer-exchange");
    cabinet::Add(s);

    // Goal pad: visual only, so blocks rest on the table plane.
    s.worldbody().Add("geom").Set("name", "pad").Set("type", "box")
        .Set("pos", Eigen::Vector3d(kPadCentre + Eigen::Vector3d(0, 0, 0.0005)))
        .Set("size", {kPadHalf, kPadHalf, 0.0005}).Set("material", "pad_green")
        .Set("contype", 0).Set("conaffinity", 0);

    const Eigen::Vector3d half(kBlockHalf, kBlockHalf, kBlockHalf);
    s.AddBlock("red", RedStart(layout), 0.0, half, kBlockMass, "red");
    s.AddBlock("blue", BlueStart(layout), 0.0, half, kBlockMass, "blue");
    return s.ToString();
  }

  std::unique_ptr<LongHorizonInstance> Bind(const sim::Model& model,
                                            const PandaLayout& layout) const override {
    return std::make_unique<Instance>(model);
  }

  // The goal-conditioned planner (above): throws appl::Error for a goal it cannot pursue.
  std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const override {
    return std::make_unique<Planner>(goal, ParseGoal(info(), goal));
  }

  // Task-level OOD: four starts near a demonstrated stage (full goal), four demonstrated
  // prefix goals (from the demonstrated start).  Layouts: demonstration layouts 0-7.
  std::vector<CaseSpec> TaskLevelCases() const override {
    const auto l = DemoLayouts(kCaseLayouts);
    std::vector<CaseSpec> out;
    out.push_back(MakeCase("task", "task/resume-drawer-open",
                           "complete the task from the drawer already open (0.29 m, the end of the "
                           "demonstrated pull) with the red block inside, arm at home",
                           l[0], OpenDrawerStart(l[0]), {"success"}));
    CaseStart on_pad;
    on_pad.prefix_until = "red_on_pad";
    out.push_back(MakeCase("task", "task/resume-red-on-pad",
                           "complete the task from the demonstrated stage where the red block has "
                           "just been set on its pad (drawer open), arm sent home",
                           l[1], on_pad, {"success"}));
    CaseStart red_lifted;
    red_lifted.prefix_until = "red_lifted";
    red_lifted.robot_home = false;
    out.push_back(MakeCase("task", "task/resume-red-lifted",
                           "complete the task from the demonstrated stage where the red block is "
                           "held and lifted out of the open drawer",
                           l[2], red_lifted, {"success"}));
    CaseStart blue_grasped;
    blue_grasped.prefix_until = "blue_grasped";
    blue_grasped.robot_home = false;
    out.push_back(MakeCase("task", "task/resume-blue-grasped",
                           "complete the task from the demonstrated stage where the red block lies "
                           "on its pad and the gripper has just closed on the blue block",
                           l[3], blue_grasped, {"success"}));
    out.push_back(MakeCase("task", "task/open-drawer", "only open the drawer", l[4], CaseStart(),
                           {"drawer_open"}));
    out.push_back(MakeCase("task", "task/lift-red",
                           "open the drawer and lift the red block out of it, holding it",
                           l[5], CaseStart(), {"drawer_open", "red_lifted"}));
    out.push_back(MakeCase("task", "task/red-to-pad",
                           "open the drawer and move the red block onto its pad; leave the blue "
                           "block where it is", l[6], CaseStart(), {"drawer_open", "red_on_pad"}));
    out.push_back(MakeCase("task", "task/red-to-pad-lift-blue",
                           "open the drawer, move the red block onto its pad, then pick up the "
                           "blue block and hold it", l[7], CaseStart(),
                           {"drawer_open", "red_on_pad", "blue_lifted"}));
    return out;
  }

  // Compositions (appendix B.3): skipped, added and reordered sub-tasks and entry states
  // the demonstrations never hand over.  Layouts: demonstration layouts 8-11.
  std::vector<CaseSpec> CompositionCases() const override {
    const auto l = DemoLayouts(kCaseLayouts);
    std::vector<CaseSpec> out;
    out.push_back(MakeCase("composition", "composition/store-blue-keep-red",
                           "open the drawer and store the blue block in it beside the red block, "
                           "which stays in the drawer; the drawer stays open",
                           l[8], CaseStart(), {"drawer_open", "red_in_drawer", "blue_in_drawer"}));
    out.push_back(MakeCase("composition", "composition/store-blue-keep-red-close",
                           "from the open drawer with the red block inside, store the blue block "
                           "beside it and close the drawer",
                           l[9], OpenDrawerStart(l[9]),
                           {"drawer_closed", "red_in_drawer", "blue_in_drawer"}));
    CaseStart closed_both;
    closed_both.placements = {{"blue", TrayPlacement(l[10], 0.0, kCaseBackX)}};
    out.push_back(MakeCase("composition", "composition/both-in-closed-drawer",
                           "complete the task with both blocks starting inside the closed drawer "
                           "(blue behind red), arm at home",
                           l[10], closed_both, {"success"}));
    CaseStart open_both = OpenDrawerStart(l[11]);
    open_both.prefix_until = "red_on_pad";
    open_both.robot_home = false;
    open_both.placements["blue"] = TrayPlacement(l[11], kCaseOpen, kTrayFrontX + 0.01);
    out.push_back(MakeCase("composition", "composition/both-in-open-drawer",
                           "complete the task with both blocks inside the open drawer (blue in "
                           "front of red); the arm starts where the demonstration sets the red "
                           "block on its pad",
                           l[11], open_both, {"success"}));
    return out;
  }

 private:
  static constexpr int kCaseLayouts = 12;
  static constexpr double kCaseOpen = 0.29;   // drawer displacement of "open" starts
  static constexpr double kCaseBackX = 0.215; // drawer-frame x of a block stored at the back

  CaseSpec MakeCase(const char* suite, const char* id, const char* description,
                    const PandaLayout& layout, const CaseStart& start,
                    std::vector<std::string> goal) const {
    CaseSpec c;
    c.task = name();
    c.suite = suite;
    c.id = id;
    c.description = description;
    c.layout = layout;
    c.start = start;
    c.goal = std::move(goal);
    return c;
  }
  // The drawer open at kCaseOpen with the red block at its layout position in the tray.
  static CaseStart OpenDrawerStart(const PandaLayout& l) {
    CaseStart s;
    s.joints = {{"drawer_slide", kCaseOpen}};
    const Eigen::Vector3d red = RedStart(l) - Eigen::Vector3d(kCaseOpen, 0, 0);
    s.placements = {{"red", {red.x(), red.y(), red.z()}}};
    return s;
  }
  // The blue block resting in the tray at drawer-frame x `x` (its layout y offset kept)
  // with the drawer at displacement `disp`.
  static std::vector<double> TrayPlacement(const PandaLayout& l, double disp, double x) {
    return {kDrawerX0 - disp + x, l.offsets[3], kFloorTop + kBlockHalf};
  }
};

}  // namespace

const LongHorizonTask& DrawerExchange() {
  static const DrawerExchangeTask kTask;
  return kTask;
}

}  // namespace appl::tasks::panda
