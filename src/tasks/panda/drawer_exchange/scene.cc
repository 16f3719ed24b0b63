// drawer-exchange: the spec (MakeInfo), the scene and the per-scene binding.
#include <memory>
#include <string>

#include "appl/core/error.h"
#include "drawer_exchange.h"

namespace appl::tasks::panda::drawer_exchange {
namespace {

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

std::string BuildScene(const PandaLayout& layout) {
  PandaSceneBuilder s("appl-drawer-exchange");
  cabinet::Add(s);
  // Goal pad: visual only, so blocks rest on the table plane.
  AddMark(s, "pad", kPadCentre, kPadHalf, "pad_green");
  const Eigen::Vector3d half(kBlockHalf, kBlockHalf, kBlockHalf);
  s.AddBlock("red", RedStart(layout), 0.0, half, kBlockMass, "red");
  s.AddBlock("blue", BlueStart(layout), 0.0, half, kBlockMass, "blue");
  return s.ToString();
}

}  // namespace

TaskParts Parts() {
  return {MakeInfo(), &BuildScene, &BindInstance<Instance>, &MakePlanner, &TaskLevelCases, &CompositionCases};
}

}  // namespace appl::tasks::panda::drawer_exchange
