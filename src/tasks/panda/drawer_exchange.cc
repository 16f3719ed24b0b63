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
#include <algorithm>
#include <cmath>

#include "appl/core/error.h"
#include "long_horizon.h"

namespace appl::tasks::panda {
namespace {

constexpr char kName[] = "drawer-exchange";

// ---- layout (world, m) -------------------------------------------------------------------
constexpr double kDrawerX0 = 0.112;  // drawer frame (face back plane) when closed
constexpr double kTravel = 0.32;     // slide range [0, kTravel]
constexpr double kOpenThreshold = 0.26;   // drawer_open: displacement above this
constexpr double kClosedThreshold = 0.01; // drawer_closed: displacement below this
const Eigen::Vector3d kPadCentre{-0.06, 0.24, 0.0};
constexpr double kPadHalf = 0.045;
const Eigen::Vector3d kBlueStart{-0.06, -0.24, 0.02};
constexpr double kBlockHalf = 0.02;
constexpr double kBlockMass = 0.2;
constexpr double kOffsetHalfWidth = 0.012;

// ---- drawer (drawer frame: x into the cabinet, origin at the face back, z from the table)
constexpr double kFaceThick = 0.012;
constexpr double kTrayLength = 0.28;   // floor and walls from x = 0 to this
constexpr double kWall = 0.008;
constexpr double kFloorTop = 0.016;
constexpr double kWallTop = 0.07;
constexpr double kInnerHalfY = 0.107;
constexpr double kInnerLength = kTrayLength - kWall;  // 0.272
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
  kPBlueInDrawer, kPRedOnPad, kPBlueOnPad, kPSuccess, kNumPredicates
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
    pred[kPSuccess] = pred[kPDrawerOpen] && pred[kPRedOnPad] && pred[kPBlueInDrawer];
    return pred[kPSuccess] != 0;
  }

 private:
  PandaArm arm_;
  int drawer_, red_, blue_, red_geom_, blue_geom_, stem_, slide_;
  double red_z0_ = 0, blue_z0_ = 0;
};

// Scripted planner, acting only through TCP pose targets (TcpCarrot) and the binary
// gripper.  Phases: over the handle, down, close, pull the drawer to 0.29 m, open, up;
// over the red block (grasp yaw from its orientation), down, close, lift, over the pad,
// down, open, up; the same for the blue block into the tray centre; retreat.
class Planner : public PandaController {
 public:
  void Reset(const PandaEnv& env) override {
    const Eigen::Matrix3d r = env.arm().TcpRot(env.d());
    carrot_.Reset(env.FieldVec3("tcp_pos"), YawOf(r));
    Enter(env, Phase::kAboveHandle);
  }

  PandaAction Act(const PandaEnv& env) override {
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    switch (phase_) {
      case Phase::kPull: {
        carrot_.Advance(goal_, goal_yaw_, kPullSpeed, kYawSpeed);
        if (env.Metric("drawer_disp") >= kPullTo || Timeout()) Enter(env, Next(phase_));
        break;
      }
      case Phase::kGripHandle: case Phase::kGripRed: case Phase::kGripBlue:
      case Phase::kReleaseHandle: case Phase::kReleaseRed: case Phase::kReleaseBlue:
        if (phase_steps_ >= kGripperSteps) Enter(env, Next(phase_));
        break;
      case Phase::kDone:
        break;
      default: {
        const bool at = carrot_.Advance(goal_, goal_yaw_, speed_, kYawSpeed);
        if ((at && (tcp - goal_).norm() <= tol_) || Timeout()) Enter(env, Next(phase_));
      }
    }
    return carrot_.Action(gripper_);
  }

 private:
  enum class Phase {
    kAboveHandle, kDownHandle, kGripHandle, kPull, kReleaseHandle, kUpFromHandle,
    kAboveRed, kDownRed, kGripRed, kLiftRed, kAbovePad, kDownPad, kReleaseRed, kUpFromPad,
    kAboveBlue, kDownBlue, kGripBlue, kLiftBlue, kAboveTray, kDownTray, kReleaseBlue,
    kRetreat, kDone
  };
  static Phase Next(Phase p) {
    return p == Phase::kDone ? p : static_cast<Phase>(static_cast<int>(p) + 1);
  }

  static constexpr double kTravelZ = 0.15;     // TCP height between places
  static constexpr double kAboveDz = 0.08;     // approach height over the handle
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.15;  // m/s with a block
  static constexpr double kSlowSpeed = 0.08;   // m/s for the last centimetres
  static constexpr double kPullSpeed = 0.1;
  static constexpr double kYawSpeed = 1.0;     // rad/s
  static constexpr double kPullTo = 0.29;      // drawer displacement to pull to
  static constexpr double kPlaceDz = 0.003;    // block bottom above the surface at release
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;
  static constexpr int kGripperSteps = 8;
  static constexpr int kTimeout = 300;

  bool Timeout() const { return phase_steps_ >= kTimeout; }

  static double BlockYaw(const PandaEnv& env, const char* field) {
    const auto q = env.Field(field);
    const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    return FoldQuarterTurn(YawOf(quat.toRotationMatrix()));
  }

  void Go(const Eigen::Vector3d& goal, double yaw, double speed, double tol) {
    goal_ = goal;
    goal_yaw_ = yaw;
    speed_ = speed;
    tol_ = tol;
  }

  void Enter(const PandaEnv& env, Phase p) {
    phase_ = p;
    phase_steps_ = 0;
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos"), red = env.FieldVec3("red_pos"),
                          blue = env.FieldVec3("blue_pos"), pad = env.FieldVec3("pad_pos"),
                          tray = env.FieldVec3("drawer_tray_pos");
    const Eigen::Vector3d up(carrot_.pos().x(), carrot_.pos().y(), kTravelZ);
    switch (p) {
      case Phase::kAboveHandle:
        gripper_ = -1;
        Go(handle + Eigen::Vector3d(0, 0, kAboveDz), 0.0, kFastSpeed, kFreeTol);
        break;
      case Phase::kDownHandle: Go(handle, 0.0, kSlowSpeed, kFineTol); break;
      case Phase::kGripHandle: case Phase::kGripRed: case Phase::kGripBlue: gripper_ = 1; break;
      case Phase::kReleaseHandle: case Phase::kReleaseRed: case Phase::kReleaseBlue:
        gripper_ = -1;
        break;
      case Phase::kPull:
        Go(carrot_.pos() - Eigen::Vector3d(kTravel, 0, 0), carrot_.yaw(), kPullSpeed, kFineTol);
        break;
      case Phase::kUpFromHandle: case Phase::kUpFromPad:
        Go(up, carrot_.yaw(), kFastSpeed, kFreeTol);
        break;
      case Phase::kAboveRed:
        Go(Eigen::Vector3d(red.x(), red.y(), kTravelZ), BlockYaw(env, "red_quat"), kFastSpeed,
           kFreeTol);
        break;
      case Phase::kDownRed: Go(red, goal_yaw_, kSlowSpeed, kFineTol); break;
      case Phase::kLiftRed: case Phase::kLiftBlue:
        Go(up, carrot_.yaw(), kSlowSpeed, kFreeTol);
        break;
      case Phase::kAbovePad:
        Go(Eigen::Vector3d(pad.x(), pad.y(), kTravelZ), 0.0, kCarrySpeed, kFreeTol);
        break;
      case Phase::kDownPad:
        Go(Eigen::Vector3d(pad.x(), pad.y(), kBlockHalf + kPlaceDz), carrot_.yaw(), kSlowSpeed,
           kFineTol);
        break;
      case Phase::kAboveBlue:
        Go(Eigen::Vector3d(blue.x(), blue.y(), kTravelZ), BlockYaw(env, "blue_quat"), kFastSpeed,
           kFreeTol);
        break;
      case Phase::kDownBlue: Go(blue, goal_yaw_, kSlowSpeed, kFineTol); break;
      case Phase::kAboveTray:
        Go(Eigen::Vector3d(tray.x(), tray.y(), kTravelZ), 0.0, kCarrySpeed, kFreeTol);
        break;
      case Phase::kDownTray:
        Go(Eigen::Vector3d(tray.x(), tray.y(), tray.z() + kBlockHalf + kPlaceDz), carrot_.yaw(),
           kSlowSpeed, kFineTol);
        break;
      case Phase::kRetreat:
        Go(Eigen::Vector3d(carrot_.pos().x(), carrot_.pos().y(), 0.2), carrot_.yaw(), kFastSpeed,
           kFreeTol);
        break;
      case Phase::kDone: break;
    }
  }

  TcpCarrot carrot_;
  Phase phase_ = Phase::kAboveHandle;
  int phase_steps_ = 0;
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
  double goal_yaw_ = 0, speed_ = 0, tol_ = 0, gripper_ = -1;
};

class DrawerExchangeTask : public LongHorizonTaskBase {
 public:
  DrawerExchangeTask() : LongHorizonTaskBase(MakeInfo()) {}

  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    PandaSceneBuilder s("appl-drawer-exchange");
    auto box = [](sim::XmlElement& body, const char* name, const Eigen::Vector3d& centre,
                  const Eigen::Vector3d& half, const char* material) -> sim::XmlElement& {
      return body.Add("geom").Set("name", name).Set("type", "box").Set("pos", centre)
          .Set("size", half).Set("material", material);
    };
    // Cabinet case, static, in the closed-drawer frame: open toward -x, 2 mm behind the
    // face, clear of the drawer everywhere (it only guides by the slide joint).
    auto& cab = s.worldbody().Add("body");
    cab.Set("name", "cabinet").Set("pos", {kDrawerX0, 0, 0});
    const double x0 = 0.002, x1 = 0.31, cx = (x0 + x1) / 2, hx = (x1 - x0) / 2;
    box(cab, "case_bottom", {cx, 0, 0.003}, {hx, 0.133, 0.003}, "wood");
    box(cab, "case_top", {cx, 0, 0.136}, {hx, 0.133, 0.006}, "wood");
    box(cab, "case_wall_l", {cx, 0.127, 0.068}, {hx, 0.006, 0.062}, "wood");
    box(cab, "case_wall_r", {cx, -0.127, 0.068}, {hx, 0.006, 0.062}, "wood");
    box(cab, "case_back", {x1 - 0.006, 0, 0.068}, {0.006, 0.121, 0.062}, "wood");

    auto& dr = cab.Add("body");
    dr.Set("name", "drawer").Set("pos", {0, 0, 0});
    dr.Add("joint").Set("name", "drawer_slide").Set("type", "slide").Set("axis", {-1, 0, 0})
        .Set("limited", "true").Set("range", {0, kTravel}).Set("damping", 5.0)
        .Set("frictionloss", 1.0).Set("solreflimit", {0.005, 1.0});
    box(dr, "drawer_face", {-kFaceThick / 2, 0, 0.06}, {kFaceThick / 2, 0.118, 0.055}, "wood_light")
        .Set("mass", 0.3);
    const double fl_c = (kFloorTop + 0.008) / 2, fl_h = (kFloorTop - 0.008) / 2;
    box(dr, "drawer_floor", {kTrayLength / 2, 0, fl_c},
        {kTrayLength / 2, kInnerHalfY + kWall, fl_h}, "wood_light").Set("mass", 0.3);
    const double wall_c = (kFloorTop + kWallTop) / 2, wall_h = (kWallTop - kFloorTop) / 2;
    for (int side : {-1, 1}) {
      box(dr, side > 0 ? "drawer_wall_l" : "drawer_wall_r",
          {kTrayLength / 2, side * (kInnerHalfY + kWall / 2), wall_c},
          {kTrayLength / 2, kWall / 2, wall_h}, "wood_light").Set("mass", 0.1);
    }
    box(dr, "drawer_back", {kTrayLength - kWall / 2, 0, wall_c}, {kWall / 2, kInnerHalfY, wall_h},
        "wood_light").Set("mass", 0.1);
    // T-handle: stem from the face to the cap, gripped across y
    box(dr, "handle_stem", {-0.042, 0, 0.06}, {0.030, 0.006, 0.012}, "metal").Set("mass", 0.05);
    box(dr, "handle_cap", {-0.076, 0, 0.06}, {0.004, 0.016, 0.012}, "metal").Set("mass", 0.05);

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

  // The planner runs the demonstrated sequence (drawer, red to the pad, blue to the tray)
  // from the start; a goal is accepted when its predicates are reached along the way.
  std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const override {
    for (const auto& g : goal) {
      APPL_CHECK(g == "success" || g == "drawer_open" || g == "red_on_pad" || g == "blue_in_drawer",
                 "drawer-exchange planner: goal predicate '", g,
                 "' is not reached along the demonstrated sequence (drawer_open, red_on_pad, "
                 "blue_in_drawer, success)");
    }
    return std::make_unique<Planner>();
  }
};

}  // namespace

const LongHorizonTask& DrawerExchange() {
  static const DrawerExchangeTask kTask;
  return kTask;
}

}  // namespace appl::tasks::panda
