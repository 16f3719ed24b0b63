// assembly: pick up a wrench by its handle and drop its ring over a peg (adapts
// assembly-v3).
//
// Scene (world frame, metres).  Wrench — one free body whose frame sits at the ring
// centre, starting at (nut_x, 0.6, 0.01) on the table:
//   ring   — 10 boxes on a circle, radial half-thickness 0.006, half-height 0.01, inner
//            faces 0.029 from the centre (the clearance radius); 0.0025 kg each;
//   bar    — box from the ring to the handle along +x, half-size (0.03, 0.006, 0.007),
//            0.015 kg;
//   handle — box centred 0.13 in +x from the ring centre, half-size (0.035, 0.012, 0.015),
//            0.18 kg, so the centre of mass (x = 0.111) lies near the grasp point
//            (x = 0.115); 2.4 cm wide in y, the direction the pads pinch.
// Total mass 0.22 kg.  Peg — static cylinder r 0.02, height 0.1, standing at
// (peg_goal_x, 0.8); the goal is its top centre (peg_goal_x, 0.8, 0.1).
// Success: ring centre within 0.02 of the goal horizontally and below the goal height.
#include <cmath>

#include "single_skill.h"

namespace appl::tasks::single {
namespace {

constexpr double kNutY = 0.6;
constexpr double kPegY = 0.8;
constexpr double kPegRadius = 0.02;
constexpr double kPegHeight = 0.1;

constexpr int kRingSegments = 10;
constexpr double kRingClearance = 0.029;  // inner radius (centre to a segment's inner face)
constexpr double kRingHalfThick = 0.006;  // radial half-thickness of a segment
constexpr double kRingHalfHeight = 0.01;
constexpr double kRingSegmentMass = 0.0025;
constexpr double kHandleOffsetX = 0.13;  // handle centre from the ring centre
constexpr double kHandleHalfHeight = 0.015;
const Eigen::Vector3d kHandleHalf{0.035, 0.012, kHandleHalfHeight};
constexpr double kHandleMass = 0.18;
const Eigen::Vector3d kBarHalf{0.03, 0.006, 0.007};
constexpr double kBarMass = 0.015;
// Grasp point on the handle, 1.5 cm inboard of its centre: the pads (2.4 cm long in x)
// stay 8 mm inside the handle's inner end while pinching 4 mm from the wrench's centre
// of mass (x = 0.111), so gravity barely twists the wrench in the grasp.
constexpr double kGraspX = 0.115;
// Handle bottom on the table: its centre is this much above the ring centre.
constexpr double kHandleRise = kHandleHalfHeight - kRingHalfHeight;

constexpr double kSuccessXy = 0.02;

Eigen::Vector3d GoalOf(const Layout& l) { return {l.factors[1], kPegY, kPegHeight}; }

class Instance : public TaskInstance {
 public:
  Instance(const sim::Model& model, const Layout& layout)
      : wrench_(model.BodyId("wrench")),
        grasp_(model.SiteId("wrench_grasp")),
        ring_(model.SiteId("ring_center")),
        goal_(GoalOf(layout)),
        gripper_(model),
        m_(model.get()) {}

  void ObjectSlots(const mjData* d, double* out) const override {
    Put(out, SitePos(d, grasp_));
    Put(out + 3, BodyQuat(d, wrench_));
    PutEmptySlot(out + 7);
  }
  Eigen::Vector3d Goal() const override { return goal_; }
  void Extras(const mjData* d, double* out) const override { Put(out, SitePos(d, ring_)); }
  void ResetEpisode(const mjData* d) override {}
  bool Evaluate(const mjData* d, double* metrics) override {
    const Eigen::Vector3d ring = SitePos(d, ring_);
    const double xy_err = (ring.head<2>() - goal_.head<2>()).norm();
    const double below = goal_.z() - ring.z();
    const bool success = xy_err < kSuccessXy && below > 0.0;
    metrics[0] = xy_err;
    metrics[1] = below;
    metrics[2] = ring.z();
    metrics[3] = gripper_.BothPadsTouchBody(m_, d, wrench_) ? 1.0 : 0.0;
    metrics[4] = success ? 1.0 : 0.0;
    return success;
  }

 private:
  int wrench_, grasp_, ring_;
  Eigen::Vector3d goal_;
  GripperBinding gripper_;
  const mjModel* m_;
};

// Scripted expert (gain 10): above the handle -> down -> close (0.6) -> lift until the
// ring clears the peg top -> carry so the ring centre is over the peg -> push down while
// keeping the ring centred.  The ring is servoed from its measured position, so a wrench
// that turned or tilted in the grasp is still placed correctly; a wrench that slipped out
// of the grasp is picked up again.
class Expert : public SingleSkillController {
 public:
  void Reset(const SingleSkillEnv& env) override { Enter(Phase::kAbove); }

  Action Act(const SingleSkillEnv& env) override {
    const Eigen::Vector3d hand = env.gripper().Tcp(env.d());
    const Eigen::Vector3d grasp = env.FieldVec3("wrench_pos");
    const Eigen::Vector3d ring = env.FieldVec3("ring_pos");
    const Eigen::Vector3d goal = env.FieldVec3("goal_pos");
    constexpr double kGain = 10.0;
    constexpr double kGrip = 0.6;
    // Ring centre height while carried: its bottom face 3 cm above the peg top.
    constexpr double kCarryRingZ = kPegHeight + kRingHalfHeight + 0.03;
    ++steps_in_phase_;
    // Lost the wrench while carrying it (the grasp point left the pads): start over.
    const bool carrying = phase_ == Phase::kLift || phase_ == Phase::kOver ||
                          phase_ == Phase::kInsert;
    if (carrying && (hand - grasp).norm() > 0.03) Enter(Phase::kAbove);
    switch (phase_) {
      case Phase::kAbove: {
        Eigen::Vector3d target = grasp + Eigen::Vector3d(0, 0, 0.08);
        const double xy_err = (hand.head<2>() - grasp.head<2>()).norm();
        // Far off and low (after losing the wrench): rise first, do not sweep it.
        if (xy_err > 0.02 && hand.z() < grasp.z() + 0.05) target.head<2>() = hand.head<2>();
        if (xy_err < 0.006) Enter(Phase::kDescend);
        return MoveToward(hand, target, kGain, -1.0);
      }
      case Phase::kDescend: {
        const Eigen::Vector3d target = grasp + Eigen::Vector3d(0, 0, 0.003);
        if (std::abs(hand.z() - target.z()) < 0.005) Enter(Phase::kGrip);
        return MoveToward(hand, target, kGain, -1.0);
      }
      case Phase::kGrip: {
        if (steps_in_phase_ >= 18) Enter(Phase::kLift);
        return MoveToward(hand, grasp + Eigen::Vector3d(0, 0, 0.003), kGain, kGrip);
      }
      case Phase::kLift: {
        // Straight up until the ring's bottom is well above the peg top.
        const Eigen::Vector3d target(hand.x(), hand.y(), hand.z() + kCarryRingZ - ring.z());
        if (ring.z() > kCarryRingZ - 0.005) Enter(Phase::kOver);
        return MoveToward(hand, target, kGain, kGrip);
      }
      case Phase::kOver: {
        // Place the hand where it puts the ring centre above the peg.
        Eigen::Vector3d target = hand + (goal - ring);
        target.z() = hand.z() + kCarryRingZ - ring.z();
        const double err = (ring.head<2>() - goal.head<2>()).norm();
        if (err < 0.003) {
          if (++settled_ >= 4) Enter(Phase::kInsert);
        } else {
          settled_ = 0;
        }
        return MoveToward(hand, target, kGain, kGrip);
      }
      case Phase::kInsert: {
        // Keep the ring centred on the peg axis and push it down to mid-peg.
        Eigen::Vector3d target = hand + (goal - ring);
        target.z() = hand.z() + (kPegHeight * 0.5 - ring.z());
        return MoveToward(hand, target, kGain * 0.5, kGrip);
      }
    }
    return {0, 0, 0, -1};
  }

 private:
  enum class Phase { kAbove, kDescend, kGrip, kLift, kOver, kInsert };
  void Enter(Phase p) {
    phase_ = p;
    steps_in_phase_ = 0;
    settled_ = 0;
  }
  Phase phase_ = Phase::kAbove;
  int steps_in_phase_ = 0;
  int settled_ = 0;
};

class AssemblyTask : public SingleSkillTaskOf<Instance, Expert> {
 public:
  AssemblyTask() : SingleSkillTaskOf(MakeInfo()) {}

  std::string BuildScene(const Layout& layout) const override {
    SceneBuilder s("appl-assembly");
    auto& wb = s.worldbody();

    auto& wrench = wb.Add("body");
    wrench.Set("name", "wrench").Set("pos", {layout.factors[0], kNutY, kRingHalfHeight});
    wrench.Add("freejoint").Set("name", "wrench_free");
    const double seg_r = kRingClearance + kRingHalfThick;
    // Tangential half-length that closes the gaps between neighbours at the outer radius.
    const double seg_t = (kRingClearance + 2 * kRingHalfThick) * std::tan(M_PI / kRingSegments) +
                         0.0005;
    for (int k = 0; k < kRingSegments; ++k) {
      const double a = 2 * M_PI * k / kRingSegments;
      wrench.Add("geom").Set("name", "ring_" + std::to_string(k)).Set("type", "box")
          .Set("size", {kRingHalfThick, seg_t, kRingHalfHeight})
          .Set("pos", {seg_r * std::cos(a), seg_r * std::sin(a), 0.0})
          .Set("quat", sim::YawQuat(a)).Set("mass", kRingSegmentMass)
          .Set("friction", {0.6, 0.01, 0.0002}).Set("material", "metal");
    }
    const double ring_outer = kRingClearance + 2 * kRingHalfThick;
    const double handle_inner = kHandleOffsetX - kHandleHalf.x();
    wrench.Add("geom").Set("name", "wrench_bar").Set("type", "box").Set("size", kBarHalf)
        .Set("pos", {0.5 * (ring_outer + handle_inner), 0.0, 0.0}).Set("mass", kBarMass)
        .Set("friction", {0.6, 0.01, 0.0002}).Set("material", "metal");
    wrench.Add("geom").Set("name", "wrench_handle").Set("type", "box").Set("size", kHandleHalf)
        .Set("pos", {kHandleOffsetX, 0.0, kHandleRise}).Set("mass", kHandleMass)
        .Set("friction", {1.0, 0.02, 0.0002}).Set("material", "blue");
    wrench.Add("site").Set("name", "wrench_grasp").Set("pos", {kGraspX, 0.0, kHandleRise})
        .Set("size", {0.004}).Set("rgba", {1, 1, 0, 0});
    wrench.Add("site").Set("name", "ring_center").Set("pos", {0, 0, 0}).Set("size", {0.004})
        .Set("rgba", {1, 1, 0, 0});

    const Eigen::Vector3d goal = GoalOf(layout);
    wb.Add("geom").Set("name", "peg").Set("type", "cylinder")
        .Set("size", {kPegRadius, 0.5 * kPegHeight})
        .Set("pos", {goal.x(), goal.y(), 0.5 * kPegHeight}).Set("friction", {0.5, 0.01, 0.0002})
        .Set("material", "red");
    s.AddGoalMarker(goal, 0.008);
    return s.ToString();
  }


 private:
  static TaskInfo MakeInfo() {
    TaskInfo info = SingleSkillInfo();
    info.name = "assembly";
    info.native_id = "assembly-v3";
    info.summary =
        "Pick up a wrench by its handle, carry it so its ring is above a peg standing on the "
        "table, and push the ring down over the peg.";
    info.success_rule =
        "horizontal distance from the ring centre to the peg top < 0.02 m and the ring centre "
        "below the peg top (peg top z - ring centre z > 0)";
    info.factors = {
        FactorSpec{"nut_x", "m", "wrench ring-centre start x (y = 0.6, resting on the table)",
                   {-0.040, -0.020}, {0.020, 0.040}, {-0.080, -0.060}, {0.060, 0.080}},
        FactorSpec{"peg_goal_x", "m", "peg x (y = 0.8); the goal is the peg top at z = 0.1",
                   {-0.050, -0.030}, {0.030, 0.050}, {-0.100, -0.080}, {0.080, 0.100}}};
    info.schema = SingleSkillSchema(
        info.name,
        {"wrench", "the wrench, located at the grasp point on its handle"},
        EmptySlot(),
        "top centre of the peg",
        {{"ring_pos", 3, FieldKind::kPoint, "world", "m", "centre of the wrench's ring"}});
    info.metrics = {
        {"ring_target_xy_err", "m", "horizontal distance from the ring centre to the peg top"},
        {"ring_below_target", "m", "peg top height minus ring centre height"},
        {"ring_height", "m", "height of the ring centre above the table"},
        {"grasped", "bool", "both finger pads touch the wrench"},
        SuccessMetric()};
    return info;
  }
};

}  // namespace

const SingleSkillTask& Assembly() {
  static const AssemblyTask task;
  return task;
}

}  // namespace appl::tasks::single
