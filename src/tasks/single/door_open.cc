// door-open: swing the door of a safe open by its handle (adapts door-open-v3).
//
// Scene (metres).  The safe is a box 0.44 x 0.21 x 0.30 built from five static plates and
// a door panel; its front faces the robot (-y).  The door hangs on a vertical hinge at the
// front edge of its -x side (range -2..0 rad, damping 2, 2.3 kg with the handle) and opens
// toward the robot.  The handle is T-shaped: a stub 0.12 long standing out of the door
// face 0.33 from the hinge, ending in a crossbar parallel to the door; the handle point is
// the crossbar centre, 0.127 in front of the hinge line, at height 0.15.
//
// Layout: the hinge axis stands at (door_x - 0.055, 0.815) and the whole safe is rotated
// by door_yaw about that axis (at yaw 0 the safe's base centre is at (door_x + 0.165,
// 0.92)).  Pivoting about the hinge keeps the handle's whole swing, for every yaw in
// +-37 deg, at x in [-0.41, 0.40], y in [0.46, 0.91], and the pulling hand at
// x in [-0.42, 0.42], y in [0.44, 0.96]: inside the hand workspace.
//
// Progress p = -q / 2 (0 closed, 1 at the -2 rad limit).  Success: p in [0.75, 1.01] for
// three consecutive control steps, and p in [-0.01, 1.01] at every step so far.
#include <cmath>

#include "single_skill.h"

namespace appl::tasks::single {
namespace {

// ---- geometry (safe frame: origin at the base centre, +y toward the back) ------------
const Eigen::Vector3d kSafeHalf{0.22, 0.105, 0.15};
constexpr double kWall = 0.02;           // plate thickness of the carcass and the door
constexpr double kHingeX0 = -0.055;      // hinge x at door_x = 0
constexpr double kHingeY = 0.815;        // hinge y (front face of the closed door)
constexpr double kDoorMass = 2.2;
constexpr double kDoorDamping = 2.0;
constexpr double kDoorRange = 2.0;       // the hinge opens from 0 to -2 rad
// A stiff hinge limit (2 physics steps): with MuJoCo's default 0.02 s, a hand pressing the
// closed door (its mocap target running ahead) bends the door 0.1-0.17 rad past the limit,
// which the validity rule would count against the episode.
constexpr double kLimitTimeConst = 0.005;
// Door frame: origin on the hinge axis at table height, +x along the panel toward the
// free edge, -y out of the door face (toward the robot when closed).
constexpr double kHandleZ = 0.15;
constexpr double kStubX = 0.33;          // stub centre line, from the hinge
constexpr double kStubHalfX = 0.008;
constexpr double kStubLength = 0.12;     // door face to the back of the crossbar
constexpr double kBarHalfX = 0.04;
constexpr double kBarHalfY = 0.007;
constexpr double kHandleHalfZ = 0.012;
const Eigen::Vector2d kHandleLocal{kStubX, -(kStubLength + kBarHalfY)};

// ---- success ----------------------------------------------------------------------------
// HoldAndValidityRule (single_skill.h) on p = -hinge angle / kDoorRange.
constexpr double kGoalProgress = 0.8;

double YawOf(const Layout& l) { return DegToRad(l.factors[1]); }
Eigen::Vector3d HingeOf(const Layout& l) { return {kHingeX0 + l.factors[0], kHingeY, 0.0}; }

// World position of a door-frame point (x, y) at height z when the door frame's heading
// is `heading` (safe yaw + hinge angle).
Eigen::Vector3d DoorPoint(const Eigen::Vector3d& hinge, double heading,
                          const Eigen::Vector2d& local, double z) {
  const Eigen::Vector3d w = hinge + RotZ(heading) * Eigen::Vector3d(local.x(), local.y(), 0);
  return {w.x(), w.y(), z};
}

Eigen::Vector3d GoalOf(const Layout& l) {
  return DoorPoint(HingeOf(l), YawOf(l) - kDoorRange * kGoalProgress, kHandleLocal, kHandleZ);
}

class Instance : public TaskInstance {
 public:
  Instance(const sim::Model& model, const Layout& layout)
      : door_(model.BodyId("door")),
        safe_(model.BodyId("safe")),
        handle_(model.SiteId("handle")),
        hinge_adr_(model.JointQposAdr("door_hinge")),
        yaw_(YawOf(layout)),
        goal_(GoalOf(layout)) {}

  void ObjectSlots(const mjData* d, double* out) const override {
    Put(out, SitePos(d, handle_));
    Put(out + 3, BodyQuat(d, door_));
    Put(out + 7, BodyPos(d, safe_));
    Put(out + 10, BodyQuat(d, safe_));
  }
  Eigen::Vector3d Goal() const override { return goal_; }
  void Extras(const mjData* d, double* out) const override { PutYaw(out, yaw_); }
  void ResetEpisode(const mjData* d) override { rule_.Reset(); }
  bool Evaluate(const mjData* d, double* metrics) override {
    const double p = -d->qpos[hinge_adr_] / kDoorRange;
    const bool success = rule_.Update(p);
    metrics[0] = p;
    metrics[1] = rule_.hold_steps();
    metrics[2] = rule_.valid() ? 1.0 : 0.0;
    metrics[3] = (SitePos(d, handle_) - goal_).norm();
    metrics[4] = success ? 1.0 : 0.0;
    return success;
  }

 private:
  int door_, safe_, handle_, hinge_adr_;
  double yaw_;
  Eigen::Vector3d goal_;
  HoldAndValidityRule rule_;
};

// ---- expert -------------------------------------------------------------------------------
// The closed finger pads, seen from above, are a world-aligned box of half-size
// (0.012, 0.018) at the finger limit (in MuJoCo 2.2.2 the 25 N squeeze pushes them a few
// millimetres past it, which only adds clearance here).  The hand works in the pocket between the door face and the crossbar,
// on the free-edge side of the stub: it pulls the crossbar (and presses the stub) so the
// door swings, following the door frame as it turns.
constexpr double kPadHalfX = 0.012;
constexpr double kPadHalfY = 0.018;
constexpr double kGain = 25.0;

// Proportional move whose command is scaled down as a whole (not clipped per axis), so
// the hand moves along the wanted direction.
Action MoveAlong(const Eigen::Vector3d& hand, const Eigen::Vector3d& target, double gain,
                 double grip) {
  Eigen::Vector3d a = gain * (target - hand);
  const double peak = a.cwiseAbs().maxCoeff();
  if (peak > 1.0) a /= peak;
  return {a.x(), a.y(), a.z(), grip};
}

class Expert : public SingleSkillController {
 public:
  void Reset(const SingleSkillEnv& env) override {
    door_ = env.model().BodyId("door");
    hinge_adr_ = env.model().JointQposAdr("door_hinge");
    phase_ = Phase::kFront;
  }

  Action Act(const SingleSkillEnv& env) override {
    const mjData* d = env.d();
    const Eigen::Vector3d hand = env.gripper().Tcp(d);
    const Eigen::Vector3d hinge = BodyPos(d, door_);
    const double* xmat = d->xmat + 9 * door_;
    const double heading = std::atan2(xmat[3], xmat[0]);
    const double progress = -d->qpos[hinge_adr_] / kDoorRange;
    // Extent of the pads along the door frame's axes at this heading.
    const double c = std::abs(std::cos(heading)), s = std::abs(std::sin(heading));
    const double pad_x = kPadHalfX * c + kPadHalfY * s;
    const double pad_y = kPadHalfX * s + kPadHalfY * c;
    // Hand centre touching both the stub's side and the crossbar's back (door frame).
    const Eigen::Vector2d corner{kStubX + kStubHalfX + pad_x, -kStubLength + pad_y};
    // Clear of both (about 8 mm from the stub, 10 mm from the crossbar, 2 cm from the door).
    const Eigen::Vector2d pocket = corner + Eigen::Vector2d(0.008, 0.010);
    const Eigen::Vector3d corner_w = DoorPoint(hinge, heading, corner, kHandleZ);
    const Eigen::Vector3d pocket_w = DoorPoint(hinge, heading, pocket, kHandleZ);
    switch (phase_) {
      case Phase::kFront: {
        // In front of the handle, above its height: reached on a straight line that stays
        // clear of the door whatever the yaw.
        const Eigen::Vector3d target =
            DoorPoint(hinge, heading, {pocket.x() - 0.02, kFrontY}, kHandleZ + kAboveZ);
        if ((hand - target).norm() < 0.015) Enter(Phase::kOver);
        return MoveAlong(hand, target, kGain, 1.0);
      }
      case Phase::kOver: {
        const Eigen::Vector3d target = pocket_w + Eigen::Vector3d(0, 0, kAboveZ);
        if ((hand.head<2>() - target.head<2>()).norm() < 0.006) Enter(Phase::kDescend);
        return MoveAlong(hand, target, kGain, 1.0);
      }
      case Phase::kDescend: {
        if (std::abs(hand.z() - kHandleZ) < 0.006 && env.gripper().Aperture(d) < 0.3)
          Enter(Phase::kPull);
        return MoveAlong(hand, pocket_w, kGain, 1.0);
      }
      case Phase::kPull: {
        if (progress >= kStopProgress) {
          Enter(Phase::kHold);
          return {0, 0, 0, 1.0};
        }
        // Lost the handle: go round again.
        if ((hand.head<2>() - corner_w.head<2>()).norm() > 0.03) {
          Enter(Phase::kFront);
          return {0, 0, 1.0, 1.0};
        }
        // Lead along the arc the corner point follows, with a small pull toward the hinge.
        const Eigen::Vector3d radial =
            RotZ(heading) * Eigen::Vector3d(corner.x(), corner.y(), 0).normalized();
        const Eigen::Vector3d tangent(radial.y(), -radial.x(), 0);  // opening direction
        const Eigen::Vector3d target = corner_w + kLead * tangent - kInward * radial;
        return MoveAlong(hand, target, kGain, 1.0);
      }
      case Phase::kHold:
        return {0, 0, 0, 1.0};
    }
    return {0, 0, 0, 1.0};
  }

 private:
  enum class Phase { kFront, kOver, kDescend, kPull, kHold };
  static constexpr double kFrontY = -0.19;  // door frame: 6 cm in front of the crossbar
  static constexpr double kAboveZ = 0.08;   // pads 5 cm above the handle
  static constexpr double kLead = 0.05;
  static constexpr double kInward = 0.005;
  static constexpr double kStopProgress = 0.82;
  void Enter(Phase p) { phase_ = p; }
  int door_ = -1, hinge_adr_ = -1;
  Phase phase_ = Phase::kFront;
};

class DoorOpenTask : public SingleSkillTaskOf<Instance, Expert> {
 public:
  DoorOpenTask() : SingleSkillTaskOf(MakeInfo()) {}

  std::string BuildScene(const Layout& layout) const override {
    SceneBuilder s("appl-door-open");
    auto& wb = s.worldbody();
    const double yaw = YawOf(layout);
    const Eigen::Vector3d hinge = HingeOf(layout);
    // Hinge in the safe frame: the front edge of the -x side.
    const Eigen::Vector3d hinge_in_safe{-kSafeHalf.x(), -kSafeHalf.y(), 0};
    const Eigen::Vector3d safe_pos = hinge - RotZ(yaw) * hinge_in_safe;
    const Eigen::Vector4d quat{std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)};

    auto& safe = wb.Add("body");
    safe.Set("name", "safe").Set("pos", safe_pos).Set("quat", quat);
    // Carcass: behind the door plane (y from -0.085 to 0.105).
    const double hx = kSafeHalf.x(), hy = kSafeHalf.y(), h = 2 * kSafeHalf.z();
    const double body_cy = kWall / 2;            // carcass centre y
    const double body_hy = hy - kWall / 2;       // carcass half depth
    auto plate = [&](const char* name, Eigen::Vector3d pos, Eigen::Vector3d half) {
      safe.Add("geom").Set("name", name).Set("type", "box").Set("size", half).Set("pos", pos)
          .Set("material", "metal");
    };
    plate("safe_bottom", {0, body_cy, kWall / 2}, {hx, body_hy, kWall / 2});
    plate("safe_top", {0, body_cy, h - kWall / 2}, {hx, body_hy, kWall / 2});
    plate("safe_left", {-hx + kWall / 2, body_cy, h / 2}, {kWall / 2, body_hy, h / 2 - kWall});
    plate("safe_right", {hx - kWall / 2, body_cy, h / 2}, {kWall / 2, body_hy, h / 2 - kWall});
    plate("safe_back", {0, hy - kWall / 2, h / 2}, {hx - kWall, kWall / 2, h / 2 - kWall});

    auto& door = safe.Add("body");
    door.Set("name", "door").Set("pos", hinge_in_safe);
    door.Add("joint").Set("name", "door_hinge").Set("type", "hinge").Set("axis", {0, 0, 1})
        .Set("limited", "true").Set("range", {-kDoorRange, 0.0}).Set("damping", kDoorDamping)
        .Set("solreflimit", {kLimitTimeConst, 1.0}).Set("solimplimit", {0.95, 0.99, 0.001});
    // Panel: fills the front, behind the hinge line, a little narrower than the safe.
    door.Add("geom").Set("name", "door_panel").Set("type", "box")
        .Set("size", {hx - 0.002, kWall / 2, h / 2 - 0.012}).Set("pos", {hx, kWall / 2, h / 2})
        .Set("mass", kDoorMass).Set("material", "dark");
    door.Add("geom").Set("name", "handle_stub").Set("type", "box")
        .Set("size", {kStubHalfX, kStubLength / 2, kHandleHalfZ})
        .Set("pos", {kStubX, -kStubLength / 2, kHandleZ}).Set("mass", 0.05)
        .Set("material", "yellow");
    door.Add("geom").Set("name", "handle_bar").Set("type", "box")
        .Set("size", {kBarHalfX, kBarHalfY, kHandleHalfZ})
        .Set("pos", {kHandleLocal.x(), kHandleLocal.y(), kHandleZ}).Set("mass", 0.05)
        .Set("material", "yellow");
    door.Add("site").Set("name", "handle").Set("type", "sphere").Set("size", {0.006})
        .Set("pos", {kHandleLocal.x(), kHandleLocal.y(), kHandleZ}).Set("rgba", {1, 0, 0, 0});
    // The door never needs to touch its own safe (the hinge limit keeps it out).
    s.contact().Add("exclude").Set("body1", "safe").Set("body2", "door");
    s.AddGoalMarker(GoalOf(layout));
    return s.ToString();
  }


 private:
  static TaskInfo MakeInfo() {
    TaskInfo info = SingleSkillInfo();
    info.name = "door-open";
    info.native_id = "door-open-v3";
    info.summary =
        "Swing open the hinged door of a safe by its handle until it stands at least 75% "
        "open (1.5 of its 2 rad).  The whole safe is shifted along x and turned about its "
        "hinge axis.";
    info.success_rule =
        "door progress p = -hinge angle / 2 rad in [0.75, 1.01] for 3 consecutive control "
        "steps, and p in [-0.01, 1.01] at every step of the episode so far";
    info.factors = {
        FactorSpec{"door_x", "m", "x shift of the safe (hinge axis at x = door_x - 0.055, y = 0.815)",
                   {0.030, 0.040}, {0.060, 0.070}, {0.000, 0.020}, {0.080, 0.100}},
        FactorSpec{"door_yaw", "deg", "rotation of the whole safe about its hinge axis",
                   {-10, -5}, {5, 10}, {-37, -33}, {33, 37}}};
    info.schema = SingleSkillSchema(
        info.name,
        {"handle", "the door handle (centre of its crossbar) with the door panel's orientation"},
        {"safe", "the safe (centre of its base) with its orientation"},
        "handle position when the door is 80% open (hinge at -1.6 rad)",
        {{"safe_yaw", 2, FieldKind::kYaw, "world", "1",
          "heading of the safe about world z as (cos yaw, sin yaw)"}});
    info.metrics = {
        {"door_progress", "1", "door opening: -hinge angle / 2 rad (0 closed, 1 fully open)"},
        {"hold_steps", "1", "consecutive control steps so far with progress in [0.75, 1.01]"},
        {"joint_valid", "bool", "1 while progress has stayed in [-0.01, 1.01] at every step"},
        {"handle_goal_dist", "m", "distance from the handle point to the goal"},
        SuccessMetric()};
    return info;
  }
};

}  // namespace

const SingleSkillTask& DoorOpen() {
  static const DoorOpenTask task;
  return task;
}

}  // namespace appl::tasks::single
