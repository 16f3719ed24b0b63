// retrieve-and-store: the spec (MakeInfo), the scene and the per-scene binding.
#include <memory>
#include <string>

#include "appl/core/error.h"
#include "retrieve_and_store.h"

namespace appl::tasks::panda::retrieve_and_store {
namespace {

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

std::string BuildScene(const PandaLayout& layout) {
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

}  // namespace

TaskParts Parts() {
  return {MakeInfo(), &BuildScene, &BindInstance<Instance>, &MakePlanner, &TaskLevelCases, &CompositionCases};
}

}  // namespace appl::tasks::panda::retrieve_and_store
