// retrieve-and-store: slide a block out of a low tunnel, store it in a cabinet drawer and
// close the drawer.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.  A cabinet stands in
// front of the robot with its drawer opening toward the robot (-x): closed, the drawer
// face spans x in [0.100, 0.112]; the drawer slides on a joint limited to [0, 0.32]
// (damping 5 N·s/m, friction loss 1 N).  Its tray (interior x in [0, 0.272] behind the
// face, y in ±0.107, floor top z = 0.016, walls up to z = 0.07) starts empty.  A T-shaped
// handle sticks out of the face along -x at height 0.06 (a 12 mm stem gripped from above,
// ending in a 32 mm cap).
//
// The tunnel, on the robot's left, is a static arch centred at (-0.10, 0.28), open at both
// ends along world x: a roof 7 cm long (x), underside at z = 0.047, 6 mm thick, on two
// walls 8 mm thick whose inner faces are 0.055 m from the centre line.  The block is a
// 15 x 4 x 4 cm bar (0.2 kg) lying along the tunnel axis, its centre 15 mm toward the
// robot from the tunnel centre, so 55 mm of it stick out of the near (-x) mouth and 25 mm
// out of the far one.  Its middle lies under the roof, 7 mm below it: no top-down grasp
// reaches it there and the open gripper cannot pass under the roof.  The planner grasps
// the end sticking out of a mouth (fingers just clear of the roof edge), slides the bar
// out along the axis, lets go, and grasps it again from above at its centre.
// Layout: the bar's offset along the tunnel axis (±12 mm) and across it (±10 mm).
#include <algorithm>
#include <array>
#include <cmath>

#include "appl/core/error.h"
#include "appl/tasks/panda/cases.h"
#include "long_horizon.h"

namespace appl::tasks::panda {
namespace {

constexpr char kName[] = "retrieve-and-store";

// ---- cabinet and drawer (world, m; drawer frame: origin at the face back, x into the
// cabinet, z from the table) ------------------------------------------------------------------
// The cabinet and its drawer are shared with drawer exchange (long_horizon.h).
using cabinet::kDrawerX0, cabinet::kTravel, cabinet::kOpenThreshold, cabinet::kClosedThreshold,
    cabinet::kFaceThick, cabinet::kTrayLength, cabinet::kWall, cabinet::kFloorTop, cabinet::kWallTop,
    cabinet::kTrayHalfY, cabinet::kTrayInnerLength;
const Eigen::Vector3d kHandleGrip{-0.042, 0.0, 0.06};  // stem centre, drawer frame
const Eigen::Vector3d kTrayCentre{kTrayInnerLength / 2, 0.0, kFloorTop};

// ---- tunnel (world, m) -------------------------------------------------------------------
const Eigen::Vector3d kTunnelCentre{-0.10, 0.28, 0.0};  // on the table, under the roof centre
constexpr double kRoofHalfX = 0.035;    // roof and walls span x in centre ± this
constexpr double kTunnelInnerHalfY = 0.055;  // inner wall faces at centre y ± this
constexpr double kTunnelWall = 0.008;
constexpr double kTunnelOuterHalfY = kTunnelInnerHalfY + kTunnelWall;  // 0.063
constexpr double kRoofUnder = 0.047;    // roof underside height
constexpr double kRoofThick = 0.006;
constexpr double kRoofTop = kRoofUnder + kRoofThick;  // 0.053

// ---- block: a bar along x ----------------------------------------------------------------
const Eigen::Vector3d kBlockHalf{0.075, 0.02, 0.02};
constexpr double kBlockMass = 0.2;
// nominal centre: 15 mm toward the robot from the tunnel centre, resting on the table
const Eigen::Vector3d kBlockStart{kTunnelCentre.x() - 0.015, kTunnelCentre.y(), kBlockHalf.z()};
constexpr double kAxialHalfWidth = 0.012;
constexpr double kLateralHalfWidth = 0.010;

// predicate thresholds
constexpr double kRestTol = 0.005;   // lowest corner within this of its support: resting
constexpr double kHeldLift = 0.03;   // block_held: lowest corner at least this above the table

Eigen::Vector3d BlockStart(const PandaLayout& l) {
  return kBlockStart + Eigen::Vector3d(l.offsets[0], l.offsets[1], 0);
}

// The block's eight corners (world).
std::array<Eigen::Vector3d, 8> Corners(const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  std::array<Eigen::Vector3d, 8> c;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
    c[i] = p + r * s.cwiseProduct(kBlockHalf);
  }
  return c;
}

// Axis-aligned bounds of the block (world).
struct Bounds {
  Eigen::Vector3d lo, hi;
};
Bounds BoundsOf(const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  const auto c = Corners(p, r);
  Bounds b{c[0], c[0]};
  for (const auto& v : c) {
    b.lo = b.lo.cwiseMin(v);
    b.hi = b.hi.cwiseMax(v);
  }
  return b;
}

// How far the block's footprint is clear of the roof span along the tunnel axis (m):
// positive once it lies entirely beyond one mouth, negative while it reaches under the roof.
double TunnelClearance(const Bounds& b) {
  return std::max(b.lo.x() - (kTunnelCentre.x() + kRoofHalfX),
                  (kTunnelCentre.x() - kRoofHalfX) - b.hi.x());
}
// Part of the block lies under the roof and it rests on the table.
bool InTunnel(const Bounds& b) {
  return b.hi.x() > kTunnelCentre.x() - kRoofHalfX && b.lo.x() < kTunnelCentre.x() + kRoofHalfX &&
         b.hi.y() > kTunnelCentre.y() - kTunnelInnerHalfY &&
         b.lo.y() < kTunnelCentre.y() + kTunnelInnerHalfY && b.lo.z() < kRestTol;
}
// No part of the block lies within the tunnel's box (roof and walls, up to the roof top).
bool OutOfTunnel(const Bounds& b) {
  const bool overlap =
      b.hi.x() > kTunnelCentre.x() - kRoofHalfX && b.lo.x() < kTunnelCentre.x() + kRoofHalfX &&
      b.hi.y() > kTunnelCentre.y() - kTunnelOuterHalfY &&
      b.lo.y() < kTunnelCentre.y() + kTunnelOuterHalfY && b.lo.z() < kRoofTop;
  return !overlap;
}
// The block's footprint lies inside the tray interior, its centre below the wall top and
// its lowest corner within kRestTol of the tray floor (drawer frame coordinates).
bool InTray(const Bounds& local, double centre_z) {
  return local.lo.x() >= 0 && local.hi.x() <= kTrayInnerLength && local.lo.y() >= -kTrayHalfY &&
         local.hi.y() <= kTrayHalfY && centre_z <= kWallTop && local.lo.z() >= kFloorTop - 0.002 &&
         local.lo.z() <= kFloorTop + kRestTol;
}

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMDrawerDisp, kMGripperWidth, kMBlockLift, kMBlockHeight, kMTunnelClearance, kMBlockTrayDist,
  kMTcpBlockDist, kMTcpHandleDist, kNumMetrics
};
enum PredicateIdx {
  kPDrawerOpen, kPDrawerClosed, kPHandleGrasped, kPBlockGrasped, kPBlockInTunnel,
  kPBlockOutOfTunnel, kPBlockOnTable, kPBlockHeld, kPBlockInDrawer, kPSuccess, kNumPredicates
};

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "A cabinet in front of the robot has a closed, empty drawer that opens toward the robot; "
      "on the robot's left a 15 cm bar (the block) lies in a low tunnel open at both ends, its "
      "middle under a roof 7 mm above it, 55 mm of it sticking out of the near mouth.  Open the "
      "drawer by pulling its T-handle, grasp the block's end at the tunnel mouth and slide it "
      "out, grasp it again at its centre, put it into the drawer and push the drawer closed.";
  info.success_rule =
      "block_in_drawer (resting in the tray, released) and drawer_closed (displacement < 0.01 m)";
  info.schema = LongHorizonSchema(
      kName,
      {{"block_pos", 3, FieldKind::kPoint, "world", "m", "block (bar) centre"},
       {"block_quat", 4, FieldKind::kQuat, "world", "1",
        "block orientation (w, x, y, z); its long axis is the body x axis"},
       {"drawer_disp", 1, FieldKind::kScalar, "", "m",
        "drawer displacement out of the cabinet (0 closed, 0.32 fully open)"},
       {"handle_pos", 3, FieldKind::kPoint, "world", "m",
        "grasp point on the drawer handle's stem (moves with the drawer)"},
       {"drawer_tray_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the drawer's tray floor (moves with the drawer): the block's goal"},
       {"tunnel_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the tunnel on the table (roof spans x ± 0.035, walls y ± 0.055 inside, "
        "roof underside 0.047 high); the mouths face -x and +x"}});
  info.metrics = {
      {"drawer_disp", "m", "drawer displacement out of the cabinet"},
      {"gripper_width", "m", "distance between the finger pads"},
      {"block_lift", "m", "block centre height above its height at the episode start"},
      {"block_height", "m", "height of the block's lowest corner above the table"},
      {"block_tunnel_clearance", "m",
       "how far the block's footprint lies beyond a tunnel mouth along the tunnel axis "
       "(negative while part of it is under the roof)"},
      {"block_tray_dist", "m",
       "horizontal distance of the block centre from the tray centre"},
      {"tcp_block_dist", "m", "distance of the TCP from the block centre"},
      {"tcp_handle_dist", "m", "distance of the TCP from the handle grasp point"},
  };
  info.predicates = {
      {"drawer_open", "drawer displacement > 0.26 m"},
      {"drawer_closed", "drawer displacement < 0.01 m"},
      {"handle_grasped", "both finger pads touch the handle's stem"},
      {"block_grasped", "both finger pads touch the block"},
      {"block_in_tunnel",
       "part of the block lies under the tunnel roof (between the mouths and the inner wall "
       "faces) and its lowest corner is within 5 mm of the table"},
      {"block_out_of_tunnel",
       "no part of the block lies within the tunnel's box (roof span, outer wall faces, below "
       "the roof top)"},
      {"block_on_table",
       "block_out_of_tunnel, not grasped, and its lowest corner within 5 mm of the table"},
      {"block_held",
       "block_grasped and block_out_of_tunnel with its lowest corner at least 0.03 m above "
       "the table"},
      {"block_in_drawer",
       "the block's footprint lies inside the tray interior, its centre below the wall top, "
       "its lowest corner within 5 mm of the tray floor (resting), and it is not grasped"},
      {"success", "block_in_drawer and drawer_closed"},
  };
  info.layout_vars = {
      {"block_dx", "m", "block offset along world x (the tunnel axis)", kAxialHalfWidth, "block"},
      {"block_dy", "m", "block offset along world y (across the tunnel)", kLateralHalfWidth, "block"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : arm_(model),
        drawer_(model.BodyId("drawer")),
        block_(model.BodyId("block")),
        block_geom_(model.GeomId("block_geom")),
        stem_(model.GeomId("handle_stem")),
        slide_(model.JointQposAdr("drawer_slide")) {}

  void ResetEpisode(const mjData* d) override { block_z0_ = BodyPos(d, block_).z(); }

  void Observe(const mjData* d, double* o) const override {
    const Eigen::Vector3d drawer = BodyPos(d, drawer_);
    Put(o, BodyPos(d, block_));
    Put(o + 3, BodyQuat(d, block_));
    o[7] = d->qpos[slide_];
    Put(o + 8, Eigen::Vector3d(drawer + kHandleGrip));
    Put(o + 11, Eigen::Vector3d(drawer + kTrayCentre));
    Put(o + 14, kTunnelCentre);
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const double disp = d->qpos[slide_];
    const Eigen::Vector3d drawer = BodyPos(d, drawer_), block = BodyPos(d, block_),
                          tcp = arm_.TcpPos(d);
    const Eigen::Matrix3d rot = BodyRot(d, block_);
    const Bounds b = BoundsOf(block, rot);
    const Bounds local{b.lo - drawer, b.hi - drawer};
    const Eigen::Vector3d tray = drawer + kTrayCentre, handle = drawer + kHandleGrip;
    metrics[kMDrawerDisp] = disp;
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMBlockLift] = block.z() - block_z0_;
    metrics[kMBlockHeight] = b.lo.z();
    metrics[kMTunnelClearance] = TunnelClearance(b);
    metrics[kMBlockTrayDist] = (block - tray).head<2>().norm();
    metrics[kMTcpBlockDist] = (tcp - block).norm();
    metrics[kMTcpHandleDist] = (tcp - handle).norm();

    const bool grasped = arm_.BothPadsTouchGeom(d, block_geom_);
    const bool out = OutOfTunnel(b);
    pred[kPDrawerOpen] = disp > kOpenThreshold;
    pred[kPDrawerClosed] = disp < kClosedThreshold;
    pred[kPHandleGrasped] = arm_.BothPadsTouchGeom(d, stem_);
    pred[kPBlockGrasped] = grasped;
    pred[kPBlockInTunnel] = InTunnel(b);
    pred[kPBlockOutOfTunnel] = out;
    pred[kPBlockOnTable] = out && !grasped && b.lo.z() < kRestTol;
    pred[kPBlockHeld] = grasped && out && b.lo.z() >= kHeldLift;
    pred[kPBlockInDrawer] = InTray(local, block.z() - drawer.z()) && !grasped;
    pred[kPSuccess] = pred[kPBlockInDrawer] && pred[kPDrawerClosed];
    return pred[kPSuccess] != 0;
  }

 private:
  PandaArm arm_;
  int drawer_, block_, block_geom_, stem_, slide_;
  double block_z0_ = 0;
};

// ---- goal-conditioned planner --------------------------------------------------------------

// Where the goal wants the block, and the drawer.
enum class Dest { kAny, kTunnel, kTable, kHeld, kDrawer };
enum class DrawerWant { kAny, kOpen, kClosed };
struct Goal {
  std::vector<std::string> predicates;
  Dest block = Dest::kAny;
  bool out_of_tunnel = false;  // block_out_of_tunnel requested (any destination but the tunnel)
  DrawerWant drawer = DrawerWant::kAny;
};

Goal ParseGoal(const std::vector<std::string>& preds) {
  APPL_CHECK(!preds.empty(), "retrieve-and-store planner: the goal names no predicate");
  Goal g;
  g.predicates = preds;
  auto want_block = [&](Dest d, const std::string& p) {
    APPL_CHECK(g.block == Dest::kAny || g.block == d, "retrieve-and-store planner: goal predicate '",
               p, "' contradicts another goal predicate about the block");
    g.block = d;
  };
  auto want_drawer = [&](DrawerWant w, const std::string& p) {
    APPL_CHECK(g.drawer == DrawerWant::kAny || g.drawer == w,
               "retrieve-and-store planner: goal predicate '", p,
               "' contradicts another goal predicate about the drawer");
    g.drawer = w;
  };
  for (const auto& p : preds) {
    if (p == "success") {
      want_block(Dest::kDrawer, p);
      want_drawer(DrawerWant::kClosed, p);
    } else if (p == "drawer_open") {
      want_drawer(DrawerWant::kOpen, p);
    } else if (p == "drawer_closed") {
      want_drawer(DrawerWant::kClosed, p);
    } else if (p == "block_in_tunnel") {
      want_block(Dest::kTunnel, p);
    } else if (p == "block_out_of_tunnel") {
      g.out_of_tunnel = true;
    } else if (p == "block_on_table") {
      want_block(Dest::kTable, p);
    } else if (p == "block_grasped" || p == "block_held") {
      want_block(Dest::kHeld, p);
    } else if (p == "block_in_drawer") {
      want_block(Dest::kDrawer, p);
    } else {
      APPL_CHECK(false, "retrieve-and-store planner: goal predicate '", p,
                 "' is not pursued (known: drawer_open, drawer_closed, block_in_tunnel, "
                 "block_out_of_tunnel, block_on_table, block_grasped, block_held, "
                 "block_in_drawer, success)");
    }
  }
  if (g.out_of_tunnel) {
    APPL_CHECK(g.block != Dest::kTunnel,
               "retrieve-and-store planner: block_out_of_tunnel contradicts block_in_tunnel");
    if (g.block == Dest::kAny) g.block = Dest::kTable;
  }
  APPL_CHECK(!(g.block == Dest::kHeld && g.drawer == DrawerWant::kClosed),
             "retrieve-and-store planner: it closes the drawer with the gripper, so it cannot "
             "hold the block with the drawer closed");
  return g;
}

// Acts only through TCP pose targets (TcpCarrot, TCP pointing down) and the binary gripper.
// Whenever a sub-task ends (or at the start), it decides the next one from the goal and the
// current predicates, in the demonstrated order: open_drawer, retrieve_tunnel_block (grasp
// the end at a mouth, slide the block out, let go), pick (grasp at the centre, lift),
// place_block_in_drawer, close_drawer.
class Planner : public PandaController {
 public:
  explicit Planner(Goal goal) : goal_(std::move(goal)) {}

  void Reset(const PandaEnv& env) override {
    carrot_.Reset(env.FieldVec3("tcp_pos"), YawOf(env.arm().TcpRot(env.d())));
    gripper_ = env.arm().GripperCommand(env.d()) > 0 ? 1.0 : -1.0;
    Decide(env);
  }

  PandaAction Act(const PandaEnv& env) override {
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    bool done = false;
    switch (phase_) {
      case Ph::kHold:
        break;
      case Ph::kRelease: case Ph::kGripHandle: case Ph::kLetGoHandle: case Ph::kGripEnd:
      case Ph::kLetGoEnd: case Ph::kGripBlock: case Ph::kLetGoBlock:
        done = phase_steps_ >= kGripperSteps;
        break;
      case Ph::kPull: {
        const bool at = carrot_.Advance(goal_pos_, goal_yaw_, kDrawerSpeed, kYawSpeed);
        done = env.Metric("drawer_disp") >= kPullTo || (at && (tcp - goal_pos_).norm() <= kFineTol);
        break;
      }
      case Ph::kPush: {
        const bool at = carrot_.Advance(goal_pos_, goal_yaw_, kDrawerSpeed, kYawSpeed);
        done = env.Metric("drawer_disp") <= kPushTo || (at && (tcp - goal_pos_).norm() <= kFineTol);
        break;
      }
      case Ph::kSlide: {
        const bool at = carrot_.Advance(goal_pos_, goal_yaw_, kSlideSpeed, kYawSpeed);
        done = env.Metric("block_tunnel_clearance") >= kSlideClear ||
               (at && (tcp - goal_pos_).norm() <= kFineTol);
        break;
      }
      default: {
        const bool at = carrot_.Advance(goal_pos_, goal_yaw_, speed_, kYawSpeed);
        done = at && (tcp - goal_pos_).norm() <= tol_;
      }
    }
    if (phase_ != Ph::kHold && phase_steps_ >= kTimeout) {
      Decide(env);  // the sub-task stalled: decide again from the state
    } else if (done) {
      if (++index_ < seq_.size()) {
        Enter(env, seq_[index_]);
      } else {
        Decide(env);
      }
    }
    return carrot_.Action(gripper_);
  }

 private:
  enum class Ph {
    kHold, kRelease, kRise,
    kAboveHandle, kDownHandle, kGripHandle, kPull, kPush, kLetGoHandle, kUpFromHandle,
    kAboveMouth, kDownMouth, kGripEnd, kSlide, kLetGoEnd, kUpFromEnd,
    kAboveBlock, kDownBlock, kGripBlock, kLift,
    kAboveTray, kAboveSpot, kDownPlace, kLetGoBlock, kUpFromPlace,
  };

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
  static constexpr int kGripperSteps = 8;
  static constexpr int kTimeout = 300;

  // ---- deciding the next sub-task ----
  void Decide(const PandaEnv& env) {
    seq_.clear();
    index_ = 0;
    auto holds = [&](const char* p) { return env.Predicate(p); };
    bool goal_holds = true;
    for (const auto& p : goal_.predicates) goal_holds = goal_holds && env.Predicate(p);
    const bool held = holds("block_grasped");
    const bool open = holds("drawer_open"), closed = holds("drawer_closed");
    const bool in_drawer = holds("block_in_drawer"), in_tunnel = holds("block_in_tunnel");
    const bool want_open = goal_.drawer == DrawerWant::kOpen;
    const bool want_closed = goal_.drawer == DrawerWant::kClosed;
    const Dest dest = goal_.block;
    const bool moves_block = dest == Dest::kTable || dest == Dest::kHeld || dest == Dest::kDrawer;

    if (goal_holds) {
      seq_ = {Ph::kHold};
    } else if (held && in_tunnel) {  // gripped at a mouth: finish sliding it out first
      side_ = env.FieldVec3("tcp_pos").x() < env.FieldVec3("tunnel_pos").x() ? -1.0 : 1.0;
      seq_ = {Ph::kSlide, Ph::kLetGoEnd, Ph::kUpFromEnd};
    } else if (held) {
      if (dest == Dest::kHeld) {
        seq_ = {Ph::kLift, Ph::kHold};
      } else if (dest == Dest::kDrawer && open) {
        seq_ = {Ph::kLift, Ph::kAboveTray, Ph::kDownPlace, Ph::kLetGoBlock, Ph::kUpFromPlace};
      } else {  // set it down on the table beside the tunnel, then go on from there
        seq_ = {Ph::kLift, Ph::kAboveSpot, Ph::kDownPlace, Ph::kLetGoBlock, Ph::kUpFromPlace};
      }
    } else if (!open && (want_open || (dest == Dest::kDrawer && !in_drawer) ||
                         ((dest == Dest::kHeld || dest == Dest::kTable) && in_drawer))) {
      Prologue(env);
      for (Ph p : {Ph::kAboveHandle, Ph::kDownHandle, Ph::kGripHandle, Ph::kPull,
                   Ph::kLetGoHandle, Ph::kUpFromHandle})
        seq_.push_back(p);
    } else if (moves_block && in_tunnel) {
      Prologue(env);
      for (Ph p : {Ph::kAboveMouth, Ph::kDownMouth, Ph::kGripEnd, Ph::kSlide, Ph::kLetGoEnd,
                   Ph::kUpFromEnd})
        seq_.push_back(p);
    } else if ((dest == Dest::kHeld || (dest == Dest::kDrawer && !in_drawer) ||
                (dest == Dest::kTable && in_drawer)) &&
               holds("block_out_of_tunnel")) {
      Prologue(env);
      for (Ph p : {Ph::kAboveBlock, Ph::kDownBlock, Ph::kGripBlock, Ph::kLift}) seq_.push_back(p);
    } else if (want_closed && !closed) {
      Prologue(env);
      for (Ph p : {Ph::kAboveHandle, Ph::kDownHandle, Ph::kGripHandle, Ph::kPush,
                   Ph::kLetGoHandle, Ph::kUpFromHandle})
        seq_.push_back(p);
    } else {
      seq_ = {Ph::kHold};
    }
    Enter(env, seq_[0]);
  }

  // Before a sub-task with a free hand: open the gripper if it is closed, rise if low.
  void Prologue(const PandaEnv& env) {
    if (gripper_ > 0) seq_.push_back(Ph::kRelease);
    if (env.FieldVec3("tcp_pos").z() < kTravelZ - 0.03) seq_.push_back(Ph::kRise);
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

  void Go(const Eigen::Vector3d& goal, double yaw, double speed, double tol) {
    goal_pos_ = goal;
    goal_yaw_ = yaw;
    speed_ = speed;
    tol_ = tol;
  }
  // A goal at the carrot's current yaw.
  void GoHere(const Eigen::Vector3d& goal, double speed, double tol) {
    Go(goal, carrot_.yaw(), speed, tol);
  }

  void Enter(const PandaEnv& env, Ph p) {
    phase_ = p;
    phase_steps_ = 0;
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos"), block = env.FieldVec3("block_pos"),
                          tray = env.FieldVec3("drawer_tray_pos"),
                          tunnel = env.FieldVec3("tunnel_pos"), tcp = env.FieldVec3("tcp_pos");
    const Eigen::Vector3d here = carrot_.pos();
    auto at_z = [&](double z) { return Eigen::Vector3d(here.x(), here.y(), z); };
    switch (p) {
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
        Go(Eigen::Vector3d(goal_pos_.x(), block.y(), block.z()), goal_yaw_, kSlowSpeed, kFineTol);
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

  Goal goal_;
  TcpCarrot carrot_;
  std::vector<Ph> seq_;
  size_t index_ = 0;
  Ph phase_ = Ph::kHold;
  int phase_steps_ = 0;
  Eigen::Vector3d goal_pos_ = Eigen::Vector3d::Zero();
  double goal_yaw_ = 0, speed_ = 0, tol_ = 0, gripper_ = -1;
  double side_ = -1;           // mouth of the current retrieval: -1 near (-x), +1 far (+x)
  double place_support_ = 0;   // height of the surface the block is being set down on
};

// ---- cases -----------------------------------------------------------------------------
CaseSpec MakeCase(const LongHorizonTask& task, const char* suite, const char* id,
                  const char* description, CaseStart start, std::vector<std::string> goal) {
  CaseSpec c;
  c.task = task.name();
  c.suite = suite;
  c.id = id;
  c.description = description;
  c.layout = task.NominalLayout();
  c.start = std::move(start);
  c.goal = std::move(goal);
  return c;
}

constexpr double kCaseOpen = 0.29;  // drawer displacement of the open-drawer starts

CaseStart DrawerOpenAtHome() {
  CaseStart s;
  s.joints = {{"drawer_slide", kCaseOpen}};
  return s;
}

class RetrieveAndStoreTask : public LongHorizonTaskBase {
 public:
  RetrieveAndStoreTask() : LongHorizonTaskBase(MakeInfo()) {}

  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    PandaSceneBuilder s("appl-retrieve-and-store");
    cabinet::Add(s);

    // Tunnel: static roof on two walls standing on the table (static geoms never collide
    // with the table or each other).
    auto& tun = s.worldbody().Add("body");
    tun.Set("name", "tunnel").Set("pos", kTunnelCentre);
    AddBox(tun, "tunnel_roof", {0, 0, kRoofUnder + kRoofThick / 2},
        {kRoofHalfX, kTunnelOuterHalfY, kRoofThick / 2}, "metal");
    for (int side : {-1, 1}) {
      AddBox(tun, side > 0 ? "tunnel_wall_l" : "tunnel_wall_r",
          {0, side * (kTunnelInnerHalfY + kTunnelWall / 2), kRoofUnder / 2},
          {kRoofHalfX, kTunnelWall / 2, kRoofUnder / 2}, "metal");
    }

    s.AddBlock("block", BlockStart(layout), 0.0, kBlockHalf, kBlockMass, "yellow");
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
    std::vector<CaseSpec> c;
    {
      CaseStart s;
      s.prefix_until = "drawer_open";
      s.robot_home = false;
      c.push_back(MakeCase(*this, "task", "task/resume-drawer-open",
                           "complete the task from the demonstration state where the drawer has "
                           "just been pulled open (gripper still on the handle)",
                           s, {"success"}));
    }
    {
      CaseStart s;
      s.prefix_until = "block_on_table";
      c.push_back(MakeCase(*this, "task", "task/resume-block-on-table",
                           "complete the task with the drawer open and the block already slid out "
                           "of the tunnel onto the table (a demonstration state), robot at home",
                           s, {"success"}));
    }
    {
      CaseStart s;
      s.prefix_until = "block_held";
      s.robot_home = false;
      c.push_back(MakeCase(*this, "task", "task/resume-block-held",
                           "complete the task from the demonstration state where the retrieved "
                           "block is held lifted above the table and the drawer is open",
                           s, {"success"}));
    }
    {
      CaseStart s = DrawerOpenAtHome();
      const Eigen::Vector3d p = Eigen::Vector3d(kDrawerX0 - kCaseOpen, 0, 0) + kTrayCentre +
                                Eigen::Vector3d(0, 0, kBlockHalf.z());
      s.placements = {{"block", {p.x(), p.y(), p.z(), 1, 0, 0, 0}}};
      c.push_back(MakeCase(*this, "task", "task/resume-block-in-open-drawer",
                           "complete the task with the block already lying in the open drawer: "
                           "only the drawer remains to be closed, robot at home",
                           s, {"success"}));
    }
    c.push_back(MakeCase(*this, "task", "task/open-drawer-only",
                         "from the standard start, only open the drawer", {}, {"drawer_open"}));
    c.push_back(MakeCase(*this, "task", "task/slide-block-out",
                         "from the standard start, open the drawer and slide the block out of the "
                         "tunnel onto the table",
                         {}, {"drawer_open", "block_on_table"}));
    c.push_back(MakeCase(*this, "task", "task/retrieve-and-hold",
                         "from the standard start, open the drawer, retrieve the block from the "
                         "tunnel and hold it lifted",
                         {}, {"drawer_open", "block_held"}));
    c.push_back(MakeCase(*this, "task", "task/store-before-closing",
                         "from the standard start, open the drawer and put the block into it, "
                         "stopping before the drawer is closed",
                         {}, {"drawer_open", "block_in_drawer"}));
    return c;
  }

  std::vector<CaseSpec> CompositionCases() const override {
    return {
        MakeCase(*this, "composition", "composition/open-drawer-complete",
                 "the drawer starts open and the robot at home: retrieve the block, store it and "
                 "close the drawer",
                 DrawerOpenAtHome(), {"success"}),
        MakeCase(*this, "composition", "composition/close-drawer-block-stays",
                 "the drawer starts open: only close it, leaving the block in the tunnel",
                 DrawerOpenAtHome(), {"drawer_closed", "block_in_tunnel"}),
        MakeCase(*this, "composition", "composition/store-leave-open",
                 "the drawer starts open: store the block in the drawer and leave the drawer open",
                 DrawerOpenAtHome(), {"block_in_drawer", "drawer_open"}),
    };
  }
};

}  // namespace

const LongHorizonTask& RetrieveAndStore() {
  static const RetrieveAndStoreTask kTask;
  return kTask;
}

}  // namespace appl::tasks::panda
