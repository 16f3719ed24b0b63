// covered-peg-assembly: open the hinged cover of a box, take out the square peg lying in
// it, stand the peg up in the hand and insert it into the square hole of a fixture.
//
// World frame (metres), robot base at (-0.615, 0, 0), table z = 0.
//
// Box (static, body "box", origin on the table at kBoxPos = (-0.06, 0.23), the robot's
// left): four walls 8 mm thick and 35 mm tall around an interior of 180 (x) × 150 (y) mm;
// its floor is the table.  Cover (body "cover", hinge "cover_hinge" along the top outer
// edge of the far (+y) wall, range [0, 1.92] rad, 0 = closed): a 6 mm slab over the whole
// box; gravity holds it closed on the joint's lower limit (cover-box contacts are
// excluded) and, once past vertical, open on the upper one.  Handle: a square bar 12 mm
// thick and 80 mm long (along x) on two posts, 20 mm in front of the slab's near (-y) edge
// and 26 mm above its underside; the bar is its own body on a passive hinge
// ("handle_hinge", parallel to the cover's, weak spring), so the fingers hold it fixed
// while the cover swings about it.  The cover is opened by gripping the bar from above
// (fingers closing along y) and carrying it along the cover's arc.
//
// Peg (free body "peg"): a 20 × 20 × 80 mm square bar of 0.08 kg lying on the table in the
// box, its long axis (body x) along world y.  Fixture (static, body "fixture") at kHolePos
// = (-0.04, -0.2), the robot's right: a 64 mm square block 50 mm tall with a 24 mm square
// through hole (2 mm clearance per side), faces along the world axes.
//
// Reorientation (documented choice): the peg is picked from above 22 mm from its near (-y)
// end, fingers closing along x; it is carried to a station between box and fixture and
// turned with the hand by 90° about world x, so that the hand points along -y (toward the
// fixture side, wrist behind it) and the peg hangs upright below the fingers; it is then
// staged 15 mm above the hole, centred on the hole axis and lowered in.  (Turning the hand
// to point along ±x instead runs joint 6 into its limit or the arm out of reach.)
// Success: the peg stands in the hole (lower end at least 30 mm below the fixture top,
// within 4 mm of the hole axis) with its axis within 5° of vertical.
//
// Layout: the peg's offset in the box along x (±10 mm) and y (±12 mm).
#include <algorithm>
#include <cmath>

#include "appl/core/error.h"
#include "appl/tasks/panda/cases.h"
#include "long_horizon.h"

namespace appl::tasks::panda {
namespace {

constexpr char kName[] = "covered-peg-assembly";

// ---- box and cover (box frame: origin on the table under the interior centre) -----------
const Eigen::Vector3d kBoxPos{-0.06, 0.23, 0.0};
constexpr double kInnerHalfX = 0.09, kInnerHalfY = 0.075;
constexpr double kWall = 0.008;
constexpr double kWallTop = 0.035;
constexpr double kOuterHalfX = kInnerHalfX + kWall, kOuterHalfY = kInnerHalfY + kWall;
constexpr double kCoverThick = 0.006;
constexpr double kCoverMax = 1.92;     // hinge range [0, kCoverMax] (110°)
constexpr double kOpenThreshold = 1.6;  // cover_open: past vertical, it stays open
constexpr double kClosedThreshold = 0.05;
// Hinge axis (world -x, so that a positive angle lifts the front edge) through this point
// of the box frame: the top outer edge of the far (+y) wall.
const Eigen::Vector3d kHingeInBox{0.0, kOuterHalfY, kWallTop};
// The handle bar's centre in the cover frame (origin on the hinge axis, axes the world's
// when closed): 20 mm in front of the slab's front (-y) edge, 26 mm above its underside.
const Eigen::Vector3d kBarInCover{0.0, -2 * kOuterHalfY - 0.020, 0.026};
constexpr double kBarHalfX = 0.04, kBarHalfY = 0.006, kBarHalfZ = 0.006;

// ---- peg --------------------------------------------------------------------------------
constexpr double kPegHalfLen = 0.04, kPegHalf = 0.01;
constexpr double kPegMass = 0.08;
constexpr double kPegOffsetX = 0.010, kPegOffsetY = 0.012;  // demonstrated half widths

// ---- fixture with the square hole -------------------------------------------------------
const Eigen::Vector3d kHolePos{-0.04, -0.2, 0.0};  // hole axis on the table
constexpr double kHoleHalf = 0.012;      // 24 mm square
constexpr double kFixtureWall = 0.02;    // outer half 0.032
constexpr double kFixtureTop = 0.05;
// success thresholds
constexpr double kInsertDepth = 0.03;        // lower end below the fixture top
constexpr double kAxisTol = 0.004;           // lower end centre from the hole axis
constexpr double kUprightTol = 5.0 * M_PI / 180;
constexpr double kStageMaxHeight = 0.06;     // peg_staged: lowest point at most this above the top
constexpr double kInHandHeight = 0.05;       // peg_in_hand: lowest point above this

Eigen::Vector3d PegStart(const PandaLayout& l) {
  return kBoxPos + Eigen::Vector3d(l.offsets[0], l.offsets[1], kPegHalf);
}
Eigen::Vector3d HingePos() { return kBoxPos + kHingeInBox; }
// World position of the handle bar's centre for cover angle `a` (rad).
Eigen::Vector3d HandleAt(double a) {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(a, -Eigen::Vector3d::UnitX()).toRotationMatrix();
  return HingePos() + r * kBarInCover;
}
Eigen::Vector3d HoleTop() { return kHolePos + Eigen::Vector3d(0, 0, kFixtureTop); }

// The peg's geometry from its pose: long axis (unit), lowest point height, and the centre of
// its lower end face.
struct PegGeom {
  Eigen::Vector3d centre, axis, lower_end;
  double lowest = 0;  // m: height of the lowest corner
  double tilt = 0;    // rad: angle between the long axis and the vertical
};
PegGeom PegGeometry(const Eigen::Vector3d& c, const Eigen::Matrix3d& r) {
  PegGeom g;
  g.centre = c;
  g.axis = r.col(0);
  g.lowest = c.z() - (std::abs(r(2, 0)) * kPegHalfLen + std::abs(r(2, 1)) * kPegHalf +
                      std::abs(r(2, 2)) * kPegHalf);
  g.tilt = std::acos(std::min(1.0, std::abs(r(2, 0))));
  g.lower_end = c - (r(2, 0) >= 0 ? 1.0 : -1.0) * kPegHalfLen * g.axis;
  return g;
}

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

// Scripted planner, acting only through TCP pose targets (PoseCarrot) and the binary
// gripper.  Four sub-tasks, chosen from the state whenever one ends (so it resumes from
// any demonstrated stage and skips what is already done):
//   open_hinged_lid         over the handle, down, close, carry the bar along the cover's
//                           arc (the target leads the measured angle) to 1.75 rad, open, up
//   retrieve_peg_from_box   over the peg's grasp point (22 mm from its -y end), down, close,
//                           lift to 0.2 m
//   reorient_and_stage_peg  carry it to the station, turn the hand about the TCP until the
//                           peg stands upright, carry it over the hole, lower it to 15 mm
//                           above the fixture (TCP targets from the measured grasp)
//   align_and_insert_peg    centre the peg's lower end on the hole axis (feedback on the
//                           measured peg), lower it 40 mm into the hole, open, up
// A peg that is not in the box (e.g. on the table) is retrieved without opening the cover.
// It stops (holds its target) as soon as its goal holds.
class Planner : public PandaController {
 public:
  explicit Planner(std::vector<std::string> goal) : goal_(std::move(goal)) {}

  void Reset(const PandaEnv& env) override {
    carrot_.Reset(env.FieldVec3("tcp_pos"), env.arm().TcpRot(env.d()));
    gripper_ = env.arm().GripperCommand(env.d()) > 0 ? 1.0 : -1.0;
    Enter(env, Decide(env));
  }

  PandaAction Act(const PandaEnv& env) override {
    bool goal_holds = true;
    for (const auto& g : goal_) goal_holds = goal_holds && env.Predicate(g);
    if (goal_holds) return carrot_.Action(gripper_);  // done: hold still
    ++phase_steps_;
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    switch (phase_) {
      case Phase::kGripHandle: case Phase::kReleaseHandle: case Phase::kGripPeg:
      case Phase::kReleasePeg:
        if (phase_steps_ >= kGripperSteps) Enter(env, Next(env, phase_));
        break;
      case Phase::kArc: {
        const double angle = env.Metric("cover_angle");
        arc_ = std::min({arc_ + kArcSpeed * PandaSpec::kControlDt, angle + kArcLead, kArcEnd});
        carrot_.Reset(HandleAt(arc_) + grip_offset_, carrot_.rot());
        if (angle >= kArcEnd - 0.02 || Timeout()) Enter(env, Next(env, phase_));
        break;
      }
      case Phase::kAlign: {
        const Eigen::Vector3d e = kHolePos - Peg(env).lower_end;
        goal_pos_.head<2>() += kAlignGain * e.head<2>();
        carrot_.Advance(goal_pos_, goal_rot_, kSlowSpeed, kRotSpeed);
        if ((e.head<2>().norm() < kAlignTol && phase_steps_ >= 6) || phase_steps_ >= 40)
          Enter(env, Next(env, phase_));
        break;
      }
      case Phase::kDone:
        break;
      default: {
        const bool at = carrot_.Advance(goal_pos_, goal_rot_, speed_, kRotSpeed);
        if ((at && (tcp - goal_pos_).norm() <= tol_) || Timeout()) Enter(env, Next(env, phase_));
      }
    }
    return carrot_.Action(gripper_);
  }

 private:
  enum class Phase {
    kAboveHandle, kDownHandle, kGripHandle, kArc, kReleaseHandle, kUpFromHandle,  // lid
    kAbovePeg, kDownPeg, kGripPeg, kLiftPeg,                                      // retrieve
    kToStation, kReorient, kAboveHole, kDownStage,                                // stage
    kAlign, kInsert, kReleasePeg, kRetreat,                                       // insert
    kDone
  };

  static constexpr double kTravelZ = 0.15;     // TCP height between places (hand down)
  static constexpr double kLiftZ = 0.20;       // TCP height of the lifted peg / reorientation
  static constexpr double kAboveDz = 0.08;     // approach height over the handle
  static constexpr double kFastSpeed = 0.2;    // m/s in free space
  static constexpr double kCarrySpeed = 0.12;  // m/s with the peg
  static constexpr double kSlowSpeed = 0.06;   // m/s for the last centimetres
  static constexpr double kInsertSpeed = 0.03;
  static constexpr double kRotSpeed = 0.8;     // rad/s
  static constexpr double kArcSpeed = 0.5;     // rad/s of the cover while carrying the handle
  static constexpr double kArcLead = 0.12;     // rad the handle target may lead the cover
  static constexpr double kArcEnd = 1.75;      // cover angle to carry the handle to
  static constexpr double kGraspFromEnd = 0.022;  // grasp point from the peg's -y end
  static constexpr double kGraspDz = 0.003;    // TCP above the peg centre at the grasp
  static constexpr double kStageDz = 0.015;    // lower end above the fixture top when staged
  static constexpr double kAboveHoleDz = 0.06; // lower end above the fixture top, on arrival
  static constexpr double kInsertTo = 0.04;    // lower end below the fixture top
  static constexpr double kAlignGain = 0.3, kAlignTol = 0.0007;
  static constexpr double kFreeTol = 0.01, kFineTol = 0.003;
  static constexpr int kGripperSteps = 8;
  static constexpr int kTimeout = 300;

  bool Timeout() const { return phase_steps_ >= kTimeout; }
  // Where the lying peg is turned upright: between the box and the hole, clear of the open
  // cover (the wrist ends 0.21 m beyond the TCP, toward +y).
  static Eigen::Vector3d Station() { return kHolePos + Eigen::Vector3d(0, 0.17, kLiftZ); }

  static PegGeom Peg(const PandaEnv& env) {
    const auto q = env.Field("peg_quat");
    const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    return PegGeometry(env.FieldVec3("peg_pos"), quat.normalized().toRotationMatrix());
  }
  static Eigen::Matrix3d PegRot(const PandaEnv& env) {
    const auto q = env.Field("peg_quat");
    return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  }

  // Grasp of the lying peg: over its long axis, 22 mm from the end with the smaller y (the
  // end toward the hole), fingers closing across the peg and the hand's x axis pointing
  // from that end along the peg (so that, turned upright, the hand's x points down).
  static void PegGrasp(const PandaEnv& env, Eigen::Vector3d* pos, double* yaw) {
    const Eigen::Vector3d c = env.FieldVec3("peg_pos");
    Eigen::Vector3d a = PegRot(env).col(0);
    a.z() = 0;
    a.normalize();
    if (a.y() > 0) a = -a;  // toward the grasped end
    *pos = c + (kPegHalfLen - kGraspFromEnd) * a + Eigen::Vector3d(0, 0, kGraspDz);
    *yaw = std::atan2(-a.y(), -a.x());
  }

  // The TCP rotation that stands the held peg upright (the end nearer the TCP up) with its
  // faces along the world axes: of the four such peg orientations, the one needing the
  // smallest turn of the hand.
  static Eigen::Matrix3d UprightTcpRot(const PandaEnv& env) {
    const Eigen::Matrix3d rt = env.arm().TcpRot(env.d()), rp = PegRot(env);
    const Eigen::Matrix3d rel = rt.transpose() * rp;  // peg in the TCP frame
    const Eigen::Vector3d to_tcp = env.FieldVec3("tcp_pos") - env.FieldVec3("peg_pos");
    const double s = rp.col(0).dot(to_tcp) >= 0 ? 1.0 : -1.0;  // body s·x points up
    const Eigen::Matrix3d base =
        Eigen::AngleAxisd(-s * M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
    Eigen::Matrix3d best = rt;
    double best_angle = 1e9;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Matrix3d des =
          Eigen::AngleAxisd(k * M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix() * base;
      const Eigen::Matrix3d tcp = des * rel.transpose();
      const double angle = Eigen::AngleAxisd(tcp * rt.transpose()).angle();
      if (angle < best_angle) {
        best_angle = angle;
        best = tcp;
      }
    }
    return best;
  }

  // The TCP position that puts the peg's lower end at `end_goal` when the TCP has rotation
  // `rot`, for the current grasp.
  static Eigen::Vector3d TcpForLowerEnd(const PandaEnv& env, const Eigen::Vector3d& end_goal,
                                        const Eigen::Matrix3d& rot) {
    const Eigen::Matrix3d rt = env.arm().TcpRot(env.d());
    const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
    const Eigen::Vector3d c = env.FieldVec3("peg_pos"), a = PegRot(env).col(0);
    const double s = a.dot(tcp - c) >= 0 ? 1.0 : -1.0;
    const Eigen::Vector3d lower = c - s * kPegHalfLen * a;  // the end away from the hand
    const Eigen::Vector3d in_tcp = rt.transpose() * (lower - tcp);
    return end_goal - rot * in_tcp;
  }

  // The next sub-task from the state.
  Phase Decide(const PandaEnv& env) const {
    if (env.Predicate("peg_grasped")) {
      if (!env.Predicate("peg_upright")) {
        const Eigen::Vector3d tcp = env.FieldVec3("tcp_pos");
        if (tcp.z() < kLiftZ - 0.02) return Phase::kLiftPeg;
        return (tcp - Station()).head<2>().norm() > 0.01 ? Phase::kToStation : Phase::kReorient;
      }
      if (env.Predicate("peg_inserted")) return Phase::kReleasePeg;
      const PegGeom g = Peg(env);
      const double above = g.lowest - kFixtureTop;
      if ((g.lower_end - kHolePos).head<2>().norm() < 0.006 && above > -0.002 && above < 0.03)
        return Phase::kAlign;
      return Phase::kAboveHole;
    }
    if (env.Predicate("handle_grasped")) return Phase::kArc;
    if (env.Predicate("peg_inserted")) return Phase::kRetreat;
    if (env.Predicate("peg_in_box") && !env.Predicate("cover_open")) return Phase::kAboveHandle;
    return Phase::kAbovePeg;
  }

  Phase Next(const PandaEnv& env, Phase p) const {
    switch (p) {
      case Phase::kUpFromHandle: case Phase::kLiftPeg: case Phase::kDownStage:
        return Decide(env);  // a sub-task ended: choose the next from the state
      case Phase::kRetreat: case Phase::kDone: return Phase::kDone;
      default: return static_cast<Phase>(static_cast<int>(p) + 1);
    }
  }

  void Go(const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot, double speed, double tol) {
    goal_pos_ = pos;
    goal_rot_ = rot;
    speed_ = speed;
    tol_ = tol;
  }

  void Enter(const PandaEnv& env, Phase p) {
    phase_ = p;
    phase_steps_ = 0;
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos");
    const Eigen::Vector3d hole_top = HoleTop();
    switch (p) {
      case Phase::kAboveHandle:
        gripper_ = -1;
        Go(handle + Eigen::Vector3d(0, 0, kAboveDz), TcpDown(0.0), kFastSpeed, kFreeTol);
        break;
      case Phase::kDownHandle: Go(handle, goal_rot_, kSlowSpeed, kFineTol); break;
      case Phase::kGripHandle: case Phase::kGripPeg: gripper_ = 1; break;
      case Phase::kReleaseHandle: case Phase::kReleasePeg: gripper_ = -1; break;
      case Phase::kArc:
        gripper_ = 1;
        arc_ = env.Metric("cover_angle");
        grip_offset_ = env.FieldVec3("tcp_pos") - handle;
        break;
      case Phase::kUpFromHandle:
        Go(carrot_.pos() + Eigen::Vector3d(0, 0, 0.06), carrot_.rot(), kSlowSpeed, kFreeTol);
        break;
      case Phase::kAbovePeg: {
        gripper_ = -1;
        Eigen::Vector3d grasp;
        double yaw;
        PegGrasp(env, &grasp, &yaw);
        Go(Eigen::Vector3d(grasp.x(), grasp.y(), kTravelZ), TcpDown(yaw), kFastSpeed, kFreeTol);
        break;
      }
      case Phase::kDownPeg: {
        Eigen::Vector3d grasp;
        double yaw;
        PegGrasp(env, &grasp, &yaw);
        Go(grasp, TcpDown(yaw), kSlowSpeed, kFineTol);
        break;
      }
      case Phase::kLiftPeg:
        gripper_ = 1;
        Go(Eigen::Vector3d(carrot_.pos().x(), carrot_.pos().y(), kLiftZ), carrot_.rot(),
           kSlowSpeed, kFreeTol);
        break;
      case Phase::kToStation:
        gripper_ = 1;
        Go(Station(), carrot_.rot(), kCarrySpeed, kFreeTol);
        break;
      case Phase::kReorient:
        gripper_ = 1;
        Go(carrot_.pos(), UprightTcpRot(env), kSlowSpeed, kFineTol);
        break;
      case Phase::kAboveHole: {
        gripper_ = 1;
        const Eigen::Matrix3d rot = UprightTcpRot(env);
        Go(TcpForLowerEnd(env, hole_top + Eigen::Vector3d(0, 0, kAboveHoleDz), rot), rot,
           kCarrySpeed, kFreeTol);
        break;
      }
      case Phase::kDownStage: {
        const Eigen::Matrix3d rot = UprightTcpRot(env);
        Go(TcpForLowerEnd(env, hole_top + Eigen::Vector3d(0, 0, kStageDz), rot), rot,
           kSlowSpeed, kFineTol);
        break;
      }
      case Phase::kAlign:
        gripper_ = 1;
        goal_pos_ = carrot_.pos();
        goal_rot_ = UprightTcpRot(env);
        break;
      case Phase::kInsert: {
        const double down = Peg(env).lower_end.z() - (kFixtureTop - kInsertTo);
        Go(carrot_.pos() - Eigen::Vector3d(0, 0, down), carrot_.rot(), kInsertSpeed, kFineTol);
        break;
      }
      case Phase::kRetreat:
        gripper_ = -1;
        Go(carrot_.pos() + Eigen::Vector3d(0, 0, 0.1), carrot_.rot(), kSlowSpeed, kFreeTol);
        break;
      case Phase::kDone: break;
    }
  }

  std::vector<std::string> goal_;
  PoseCarrot carrot_;
  Phase phase_ = Phase::kDone;
  int phase_steps_ = 0;
  Eigen::Vector3d goal_pos_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d goal_rot_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d grip_offset_ = Eigen::Vector3d::Zero();
  double speed_ = 0, tol_ = 0, gripper_ = -1, arc_ = 0;
};

class CoveredPegAssemblyTask : public LongHorizonTaskBase {
 public:
  CoveredPegAssemblyTask() : LongHorizonTaskBase(MakeInfo()) {}

  std::string BuildScene(const PandaLayout& layout) const override {
    ValidateLayout(layout);
    PandaSceneBuilder s("appl-covered-peg-assembly");
    auto box = [](sim::XmlElement& body, const char* name, const Eigen::Vector3d& centre,
                  const Eigen::Vector3d& half, const char* material) -> sim::XmlElement& {
      return body.Add("geom").Set("name", name).Set("type", "box").Set("pos", centre)
          .Set("size", half).Set("material", material);
    };
    // Box: four walls on the table (the table is its floor).
    auto& bx = s.worldbody().Add("body");
    bx.Set("name", "box").Set("pos", kBoxPos);
    const double wc = kWallTop / 2;
    box(bx, "box_wall_front", {-kOuterHalfX + kWall / 2, 0, wc}, {kWall / 2, kOuterHalfY, wc}, "wood");
    box(bx, "box_wall_back", {kOuterHalfX - kWall / 2, 0, wc}, {kWall / 2, kOuterHalfY, wc}, "wood");
    box(bx, "box_wall_left", {0, kOuterHalfY - kWall / 2, wc}, {kInnerHalfX, kWall / 2, wc}, "wood");
    box(bx, "box_wall_right", {0, -kOuterHalfY + kWall / 2, wc}, {kInnerHalfX, kWall / 2, wc}, "wood");

    // Cover on its hinge; the handle bar on its own passive hinge.
    auto& cv = bx.Add("body");
    cv.Set("name", "cover").Set("pos", kHingeInBox);
    cv.Add("joint").Set("name", "cover_hinge").Set("type", "hinge").Set("axis", {-1, 0, 0})
        .Set("limited", "true").Set("range", {0, kCoverMax}).Set("damping", 0.02)
        .Set("armature", 0.001).Set("solreflimit", {0.005, 1.0});
    box(cv, "cover_slab", {0, -kOuterHalfY, kCoverThick / 2}, {kOuterHalfX, kOuterHalfY, kCoverThick / 2},
        "wood_light").Set("mass", 0.15);
    // posts: plates from the slab's front edge out and up to the bar
    const double post_top = kBarInCover.z(), post_bot = kCoverThick / 2;
    const double post_y0 = kBarInCover.y(), post_y1 = -2 * kOuterHalfY + 0.005;
    for (int side : {-1, 1}) {
      box(cv, side > 0 ? "handle_post_l" : "handle_post_r",
          {side * 0.03, (post_y0 + post_y1) / 2, (post_top + post_bot) / 2},
          {0.003, (post_y1 - post_y0) / 2, (post_top - post_bot) / 2}, "metal").Set("mass", 0.005);
    }
    auto& bar = cv.Add("body");
    bar.Set("name", "handle").Set("pos", kBarInCover);
    bar.Add("joint").Set("name", "handle_hinge").Set("type", "hinge").Set("axis", {-1, 0, 0})
        .Set("stiffness", 0.005).Set("damping", 0.001).Set("armature", 1e-4);
    box(bar, "handle_bar", {0, 0, 0}, {kBarHalfX, kBarHalfY, kBarHalfZ}, "metal").Set("mass", 0.02);

    // Fixture: four blocks around the square through hole.
    auto& fx = s.worldbody().Add("body");
    fx.Set("name", "fixture").Set("pos", kHolePos);
    const double fc = kFixtureTop / 2, off = kHoleHalf + kFixtureWall / 2;
    const double outer = kHoleHalf + kFixtureWall;
    box(fx, "fixture_px", {off, 0, fc}, {kFixtureWall / 2, outer, fc}, "dark");
    box(fx, "fixture_nx", {-off, 0, fc}, {kFixtureWall / 2, outer, fc}, "dark");
    box(fx, "fixture_py", {0, off, fc}, {kHoleHalf, kFixtureWall / 2, fc}, "dark");
    box(fx, "fixture_ny", {0, -off, fc}, {kHoleHalf, kFixtureWall / 2, fc}, "dark");

    s.AddBlock("peg", PegStart(layout), M_PI / 2, {kPegHalfLen, kPegHalf, kPegHalf}, kPegMass, "yellow");
    // The cover rests on its hinge limits, never on the walls.
    s.contact().Add("exclude").Set("body1", "box").Set("body2", "cover");
    return s.ToString();
  }

  std::unique_ptr<LongHorizonInstance> Bind(const sim::Model& model,
                                            const PandaLayout& layout) const override {
    return std::make_unique<Instance>(model);
  }

  std::unique_ptr<PandaController> MakePlanner(const std::vector<std::string>& goal) const override {
    static const char* kReachable[] = {"success",     "peg_inserted", "peg_staged",
                                       "peg_upright", "peg_in_hand",  "peg_grasped",
                                       "cover_open",  "handle_grasped"};
    for (const auto& g : goal) {
      bool ok = false;
      for (const char* r : kReachable) ok = ok || g == r;
      APPL_CHECK(ok, "covered-peg-assembly planner: goal predicate '", g,
                 "' is not reached along the demonstrated sequence (handle_grasped, cover_open, "
                 "peg_grasped, peg_in_hand, peg_upright, peg_staged, peg_inserted, success)");
    }
    return std::make_unique<Planner>(goal);
  }

  std::vector<CaseSpec> TaskLevelCases() const override;
  std::vector<CaseSpec> CompositionCases() const override;

 private:
  CaseSpec Case(const std::string& suite, const std::string& id, const std::string& description,
                CaseStart start, std::vector<std::string> goal) const {
    CaseSpec c;
    c.task = name();
    c.suite = suite;
    c.id = suite + "/" + id;
    c.description = description;
    c.layout = NominalLayout();
    c.start = std::move(start);
    c.goal = std::move(goal);
    return c;
  }
};

CaseStart PrefixStart(const std::string& until) {
  CaseStart s;
  s.prefix_until = until;
  s.robot_home = false;
  return s;
}

std::vector<CaseSpec> CoveredPegAssemblyTask::TaskLevelCases() const {
  std::vector<CaseSpec> out;
  // resume near a demonstrated stage (the arm where the demonstration left it)
  out.push_back(Case("task", "resume-handle-grasped",
                     "complete the task with the hand already closed on the cover's handle",
                     PrefixStart("handle_grasped"), {"success"}));
  out.push_back(Case("task", "resume-cover-open",
                     "complete the task from the moment the cover is open, hand still on the handle",
                     PrefixStart("cover_open"), {"success"}));
  out.push_back(Case("task", "resume-peg-in-hand",
                     "complete the task with the peg already lifted out of the box in the hand",
                     PrefixStart("peg_in_hand"), {"success"}));
  out.push_back(Case("task", "resume-peg-staged",
                     "insert the peg, already held upright above the hole",
                     PrefixStart("peg_staged"), {"success"}));
  // demonstrated prefixes from the start
  CaseStart home;
  out.push_back(Case("task", "open-cover-only", "open the cover and stop", home, {"cover_open"}));
  out.push_back(Case("task", "retrieve-peg-and-hold",
                     "open the cover, take the peg out of the box and hold it", home,
                     {"peg_in_hand"}));
  out.push_back(Case("task", "stand-peg-upright",
                     "open the cover, take the peg out and hold it upright", home,
                     {"peg_in_hand", "peg_upright"}));
  out.push_back(Case("task", "stage-peg-above-hole",
                     "open the cover, take the peg out and hold it upright above the hole", home,
                     {"peg_staged"}));
  return out;
}

std::vector<CaseSpec> CoveredPegAssemblyTask::CompositionCases() const {
  std::vector<CaseSpec> out;
  CaseStart open;
  open.joints = {{"cover_hinge", kCoverMax}};
  out.push_back(Case("composition", "complete-from-open-cover",
                     "complete the task with the cover already open and the arm at home", open,
                     {"success"}));
  out.push_back(Case("composition", "retrieve-from-open-box",
                     "take the peg out of the already open box and hold it, arm starting at home",
                     open, {"peg_in_hand"}));
  CaseStart table;
  const Eigen::Vector3d beside = kBoxPos + Eigen::Vector3d(-kOuterHalfX - 0.07, 0, kPegHalf);
  const double c = std::cos(M_PI / 4), sn = std::sin(M_PI / 4);  // long axis along y, as in the box
  table.placements = {{"peg", {beside.x(), beside.y(), beside.z(), c, 0, 0, sn}}};
  out.push_back(Case("composition", "peg-on-table",
                     "insert a peg that lies on the table beside the closed box", table,
                     {"success"}));
  return out;
}

}  // namespace

const LongHorizonTask& CoveredPegAssembly() {
  static const CoveredPegAssemblyTask kTask;
  return kTask;
}

}  // namespace appl::tasks::panda
