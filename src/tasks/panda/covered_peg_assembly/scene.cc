// covered-peg-assembly: the spec (MakeInfo), the scene and the per-scene binding.
#include <memory>
#include <string>

#include "appl/core/error.h"
#include "covered_peg_assembly.h"

namespace appl::tasks::panda::covered_peg_assembly {
namespace {

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMCoverAngle, kMGripperWidth, kMPegLift, kMPegTilt, kMPegHoleDist, kMPegDepth,
  kMTcpHandleDist, kMTcpPegDist, kNumMetrics
};
enum PredicateIdx {
  kPCoverOpen, kPCoverClosed, kPHandleGrasped, kPPegInBox, kPPegGrasped, kPPegInHand,
  kPPegUpright, kPPegStaged, kPPegInserted, kPSuccess, kNumPredicates
};

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "A box on the table to the robot's left has a cover hinged along its far (+y) edge, "
      "with a handle bar at its near edge; a 20 x 20 x 80 mm square peg lies inside along y.  "
      "A fixture to the robot's right has a 24 mm square through hole.  Open the cover by "
      "carrying its handle along the cover's arc, pick the peg near its -y end, turn it "
      "upright in the hand (hand pointing along -y), stage it above the hole and insert it "
      "with its axis aligned to the hole.";
  info.success_rule =
      "peg_inserted: the peg's lower end is at least 0.03 m below the fixture top and within "
      "0.004 m of the hole axis, its long axis within 5 degrees of vertical";
  info.schema = LongHorizonSchema(
      kName,
      {{"peg_pos", 3, FieldKind::kPoint, "world", "m", "peg centre"},
       {"peg_quat", 4, FieldKind::kQuat, "world", "1",
        "peg orientation (w, x, y, z); its long axis is the body x axis"},
       {"peg_axis", 3, FieldKind::kVector, "world", "1", "unit vector along the peg's long axis"},
       {"cover_angle", 1, FieldKind::kScalar, "", "rad",
        "cover hinge angle (0 closed, 1.92 fully open; past 1.57 it stays open)"},
       {"handle_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the cover's handle bar (moves with the cover)"},
       {"box_pos", 3, FieldKind::kPoint, "world", "m", "centre of the box interior on the table"},
       {"hole_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the square hole's opening on the fixture top: the peg's goal"}});
  info.metrics = {
      {"cover_angle", "rad", "cover hinge angle"},
      {"gripper_width", "m", "distance between the finger pads"},
      {"peg_lift", "m", "peg centre height above its height at the episode start"},
      {"peg_tilt", "rad", "angle between the peg's long axis and the vertical"},
      {"peg_hole_dist", "m", "horizontal distance of the peg's lower end centre from the hole axis"},
      {"peg_depth", "m",
       "fixture top height minus the peg's lowest point (insertion depth when over the hole)"},
      {"tcp_handle_dist", "m", "distance of the TCP from the handle bar centre"},
      {"tcp_peg_dist", "m", "distance of the TCP from the peg centre"},
  };
  info.predicates = {
      {"cover_open", "cover angle > 1.6 rad (past vertical: it stays open)"},
      {"cover_closed", "cover angle < 0.05 rad"},
      {"handle_grasped", "both finger pads touch the cover's handle bar"},
      {"peg_in_box",
       "the peg's centre lies inside the box interior (footprint) below the wall top"},
      {"peg_grasped", "both finger pads touch the peg"},
      {"peg_in_hand", "peg_grasped and the peg's lowest point is more than 0.05 m above the table"},
      {"peg_upright", "the peg's long axis is within 5 degrees of vertical"},
      {"peg_staged",
       "peg_grasped, peg_upright, the peg's lower end within 0.004 m of the hole axis and its "
       "lowest point 0.002-0.06 m above the fixture top"},
      {"peg_inserted",
       "peg_upright, the lower end within 0.004 m of the hole axis and at least 0.03 m below "
       "the fixture top"},
      {"success", "peg_inserted"},
  };
  info.layout_vars = {
      {"peg_dx", "m", "peg offset along world x in the box", kPegOffsetX, "peg"},
      {"peg_dy", "m", "peg offset along world y in the box", kPegOffsetY, "peg"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : arm_(model),
        peg_(model.BodyId("peg")),
        bar_(model.BodyId("handle")),
        peg_geom_(model.GeomId("peg_geom")),
        bar_geom_(model.GeomId("handle_bar")),
        hinge_(model.JointQposAdr("cover_hinge")) {}

  void ResetEpisode(const mjData* d) override { peg_z0_ = BodyPos(d, peg_).z(); }

  void Observe(const mjData* d, double* o) const override {
    Put(o, BodyPos(d, peg_));
    Put(o + 3, BodyQuat(d, peg_));
    Put(o + 7, Eigen::Vector3d(BodyRot(d, peg_).col(0)));
    o[10] = d->qpos[hinge_];
    Put(o + 11, BodyPos(d, bar_));
    Put(o + 14, kBoxPos);
    Put(o + 17, HoleTop());
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const double angle = d->qpos[hinge_];
    const PegGeom g = PegGeometry(BodyPos(d, peg_), BodyRot(d, peg_));
    const Eigen::Vector3d tcp = arm_.TcpPos(d), bar = BodyPos(d, bar_);
    const double hole_dist = (g.lower_end - kHolePos).head<2>().norm();
    const double depth = kFixtureTop - g.lowest;
    metrics[kMCoverAngle] = angle;
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMPegLift] = g.centre.z() - peg_z0_;
    metrics[kMPegTilt] = g.tilt;
    metrics[kMPegHoleDist] = hole_dist;
    metrics[kMPegDepth] = depth;
    metrics[kMTcpHandleDist] = (tcp - bar).norm();
    metrics[kMTcpPegDist] = (tcp - g.centre).norm();

    const Eigen::Vector3d in_box = g.centre - kBoxPos;
    const bool grasped = arm_.BothPadsTouchGeom(d, peg_geom_);
    const bool upright = g.tilt < kUprightTol;
    pred[kPCoverOpen] = angle > kOpenThreshold;
    pred[kPCoverClosed] = angle < kClosedThreshold;
    pred[kPHandleGrasped] = arm_.BothPadsTouchGeom(d, bar_geom_);
    pred[kPPegInBox] = std::abs(in_box.x()) <= kInnerHalfX && std::abs(in_box.y()) <= kInnerHalfY &&
                       in_box.z() < kWallTop;
    pred[kPPegGrasped] = grasped;
    pred[kPPegInHand] = grasped && g.lowest > kInHandHeight;
    pred[kPPegUpright] = upright;
    pred[kPPegStaged] = grasped && upright && hole_dist <= kAxisTol && -depth > 0.002 &&
                        -depth <= kStageMaxHeight;
    pred[kPPegInserted] = upright && hole_dist <= kAxisTol && depth >= kInsertDepth;
    pred[kPSuccess] = pred[kPPegInserted];
    return pred[kPSuccess] != 0;
  }

 private:
  PandaArm arm_;
  int peg_, bar_, peg_geom_, bar_geom_, hinge_;
  double peg_z0_ = 0;
};

std::string BuildScene(const PandaLayout& layout) {
  PandaSceneBuilder s("appl-covered-peg-assembly");
  // Box: four walls on the table (the table is its floor).
  auto& bx = s.worldbody().Add("body");
  bx.Set("name", "box").Set("pos", kBoxPos);
  const double wc = kWallTop / 2;
  AddBox(bx, "box_wall_front", {-kOuterHalfX + kWall / 2, 0, wc}, {kWall / 2, kOuterHalfY, wc}, "wood");
  AddBox(bx, "box_wall_back", {kOuterHalfX - kWall / 2, 0, wc}, {kWall / 2, kOuterHalfY, wc}, "wood");
  AddBox(bx, "box_wall_left", {0, kOuterHalfY - kWall / 2, wc}, {kInnerHalfX, kWall / 2, wc}, "wood");
  AddBox(bx, "box_wall_right", {0, -kOuterHalfY + kWall / 2, wc}, {kInnerHalfX, kWall / 2, wc}, "wood");

  // Cover on its hinge; the handle bar on its own passive hinge.
  auto& cv = bx.Add("body");
  cv.Set("name", "cover").Set("pos", kHingeInBox);
  cv.Add("joint").Set("name", "cover_hinge").Set("type", "hinge").Set("axis", {-1, 0, 0})
      .Set("limited", "true").Set("range", {0, kCoverMax}).Set("damping", 0.02)
      .Set("armature", 0.001).Set("solreflimit", {0.005, 1.0});
  AddBox(cv, "cover_slab", {0, -kOuterHalfY, kCoverThick / 2}, {kOuterHalfX, kOuterHalfY, kCoverThick / 2},
      "wood_light").Set("mass", 0.15);
  // posts: plates from the slab's front edge out and up to the bar
  const double post_top = kBarInCover.z(), post_bot = kCoverThick / 2;
  const double post_y0 = kBarInCover.y(), post_y1 = -2 * kOuterHalfY + 0.005;
  for (int side : {-1, 1}) {
    AddBox(cv, side > 0 ? "handle_post_l" : "handle_post_r",
        {side * 0.03, (post_y0 + post_y1) / 2, (post_top + post_bot) / 2},
        {0.003, (post_y1 - post_y0) / 2, (post_top - post_bot) / 2}, "metal").Set("mass", 0.005);
  }
  auto& bar = cv.Add("body");
  bar.Set("name", "handle").Set("pos", kBarInCover);
  bar.Add("joint").Set("name", "handle_hinge").Set("type", "hinge").Set("axis", {-1, 0, 0})
      .Set("stiffness", 0.005).Set("damping", 0.001).Set("armature", 1e-4);
  AddBox(bar, "handle_bar", {0, 0, 0}, {kBarHalfX, kBarHalfY, kBarHalfZ}, "metal").Set("mass", 0.02);

  // Fixture: four blocks around the square through hole.
  auto& fx = s.worldbody().Add("body");
  fx.Set("name", "fixture").Set("pos", kHolePos);
  const double fc = kFixtureTop / 2, off = kHoleHalf + kFixtureWall / 2;
  const double outer = kHoleHalf + kFixtureWall;
  AddBox(fx, "fixture_px", {off, 0, fc}, {kFixtureWall / 2, outer, fc}, "dark");
  AddBox(fx, "fixture_nx", {-off, 0, fc}, {kFixtureWall / 2, outer, fc}, "dark");
  AddBox(fx, "fixture_py", {0, off, fc}, {kHoleHalf, kFixtureWall / 2, fc}, "dark");
  AddBox(fx, "fixture_ny", {0, -off, fc}, {kHoleHalf, kFixtureWall / 2, fc}, "dark");

  s.AddBlock("peg", PegStart(layout), M_PI / 2, {kPegHalfLen, kPegHalf, kPegHalf}, kPegMass, "yellow");
  // The cover rests on its hinge limits, never on the walls.
  s.contact().Add("exclude").Set("body1", "box").Set("body2", "cover");
  return s.ToString();
}

}  // namespace

TaskParts Parts() {
  return {MakeInfo(), &BuildScene, &BindInstance<Instance>, &MakePlanner, &TaskLevelCases, &CompositionCases};
}

}  // namespace appl::tasks::panda::covered_peg_assembly
