// stick-push: grasp a light stick, lift it and use it as a tool to push a heavy thermos
// toward a target.  Adapts stick-push-v3.
//
// Scene (world frame, metres): stick — box half-size (0.05, 0.02, 0.02), long axis x,
// mass 0.02, free — rests at (stick_x, 0.6, 0.02).  Thermos — cylinder r 0.06, height 0.2,
// with a box lug on its -x side that the stick pushes against, 3.3 kg in all — stands on
// two slide joints (x, y; each +-0.2, damping 1) with its reference point (the axis at the
// lug's height) at (0.2, 0.6, 0.05).  Target (0.4, target_y, 0.05).
// Success: thermos reference point within 0.12 of the target while a finger or the palm
// touches the stick and the stick is lifted by more than 1 cm.
#include <cmath>

#include "single_skill.h"

namespace appl::tasks::single {
namespace {

// Stick.
constexpr double kStickY = 0.6;
const Eigen::Vector3d kStickHalf{0.05, 0.02, 0.02};
constexpr double kStickMass = 0.02;
constexpr double kStickZ0 = 0.02;  // initial centre height (resting on the table)
constexpr double kLiftMargin = 0.01;

// Thermos.  Its body origin is the reference point (observed and judged).
const Eigen::Vector3d kThermosPos{0.2, 0.6, 0.05};
constexpr double kThermosRadius = 0.06;
constexpr double kThermosHalfHeight = 0.1;
constexpr double kThermosBottom = 0.001;  // clear of the table plane (no table contact)
constexpr double kThermosMass = 3.2;
const Eigen::Vector3d kLugHalf{0.015, 0.03, 0.025};
constexpr double kLugCentreX = -0.065;  // lug spans x in [-0.08, -0.05] about the axis
constexpr double kLugMass = 0.1;
constexpr double kSlideRange = 0.2;
constexpr double kSlideDamping = 1.0;
constexpr double kSlideFrictionLoss = 3.0;  // stands in for sliding friction on the table

// Target and success.
constexpr double kTargetX = 0.4;
constexpr double kSuccessDist = 0.12;

Eigen::Vector3d TargetOf(const Layout& l) { return {kTargetX, l.factors[1], kThermosPos.z()}; }

class Instance : public TaskInstance {
 public:
  Instance(const sim::Model& model, const Layout& layout)
      : stick_(model.BodyId("stick")),
        thermos_(model.BodyId("thermos")),
        target_(TargetOf(layout)),
        gripper_(model),
        m_(model.get()) {}

  void ObjectSlots(const mjData* d, double* out) const override {
    Put(out, BodyPos(d, stick_));
    Put(out + 3, BodyQuat(d, stick_));
    Put(out + 7, BodyPos(d, thermos_));
    Put(out + 10, BodyQuat(d, thermos_));
  }
  Eigen::Vector3d Goal() const override { return target_; }
  void Extras(const mjData* d, double* out) const override {}
  // The stick's initial height is fixed by the scene (kStickZ0), so there is no episode
  // memory to reset.
  void ResetEpisode(const mjData* d) override {}

  bool Evaluate(const mjData* d, double* metrics) override {
    const double dist = (BodyPos(d, thermos_) - target_).norm();
    const double lift = BodyPos(d, stick_).z() - kStickZ0;
    const bool contact = gripper_.AnyFingerTouchesBody(m_, d, stick_);
    const bool grasp_ok = contact && gripper_.Aperture(d) > 0.0 && lift > kLiftMargin;
    const bool success = dist <= kSuccessDist && grasp_ok;
    metrics[0] = dist;
    metrics[1] = lift;
    metrics[2] = contact ? 1.0 : 0.0;
    metrics[3] = grasp_ok ? 1.0 : 0.0;
    metrics[4] = success ? 1.0 : 0.0;
    return success;
  }

 private:
  int stick_, thermos_;
  Eigen::Vector3d target_;
  GripperBinding gripper_;
  const mjModel* m_;
};

// Scripted expert (gain 10): above the stick -> down -> close (0.7) -> lift the stick to
// the lug's height while lining its y up with the thermos -> bring the stick's +x end
// close to the lug -> push slowly in +x until the thermos stands 4 cm short of the target
// (success comes earlier, once it is within 12 cm).
class Expert : public SingleSkillController {
 public:
  void Reset(const SingleSkillEnv& env) override {
    phase_ = Phase::kAbove;
    grip_steps_ = 0;
    stick_ = env.model().BodyId("stick");
    thermos_ = env.model().BodyId("thermos");
  }

  Action Act(const SingleSkillEnv& env) override {
    const mjData* d = env.d();
    const Eigen::Vector3d hand = env.gripper().Tcp(d);
    const Eigen::Vector3d stick = BodyPos(d, stick_);
    const Eigen::Vector3d thermos = BodyPos(d, thermos_);
    // The stick's long axis and its +x end (the pushing face's centre).
    const Eigen::Vector3d axis(d->xmat[9 * stick_ + 0], d->xmat[9 * stick_ + 3],
                               d->xmat[9 * stick_ + 6]);
    const Eigen::Vector3d tip = stick + kStickHalf.x() * axis;
    const double lug_face_x = thermos.x() + kLugCentreX - kLugHalf.x();
    const Eigen::Vector3d grasp = stick + Eigen::Vector3d(kGraspOffsetX, 0, 0);
    switch (phase_) {
      case Phase::kAbove: {
        const Eigen::Vector3d target = grasp + Eigen::Vector3d(0, 0, 0.1);
        if ((hand.head<2>() - grasp.head<2>()).norm() < 0.006) phase_ = Phase::kDescend;
        return MoveToward(hand, target, kGain, -1.0);
      }
      case Phase::kDescend: {
        const Eigen::Vector3d target = grasp;
        if (std::abs(hand.z() - target.z()) < 0.005) phase_ = Phase::kGrip;
        return MoveToward(hand, target, kGain, -1.0);
      }
      case Phase::kGrip: {
        if (++grip_steps_ >= 16) phase_ = Phase::kLift;
        return MoveToward(hand, grasp, kGain, kGrip);
      }
      case Phase::kLift: {
        // Raise the stick to the push height and line it up with the thermos axis.
        const Eigen::Vector3d want(stick.x(), thermos.y(), kThermosPos.z());
        if (std::abs(stick.z() - want.z()) < 0.005 && std::abs(stick.y() - want.y()) < 0.004)
          phase_ = Phase::kApproach;
        return MoveToward(hand, hand + (want - stick), kGain, kGrip);
      }
      case Phase::kApproach: {
        // Tip to 1.5 cm short of the lug face, at full speed.
        const double want_tip_x = lug_face_x - 0.015;
        const Eigen::Vector3d err(want_tip_x - tip.x(), thermos.y() - stick.y(),
                                  kThermosPos.z() - stick.z());
        if (std::abs(err.x()) < 0.005) phase_ = Phase::kPush;
        return MoveToward(hand, hand + err, kGain, kGrip);
      }
      case Phase::kPush: {
        // Keep the tip a little ahead of the lug face so the stick presses on it gently,
        // until the thermos stands kStopShort before the target.
        const double final_tip_x = kTargetX - kStopShort + kLugCentreX - kLugHalf.x();
        const double want_tip_x = std::min(lug_face_x + kPushLead, final_tip_x);
        const Eigen::Vector3d err(want_tip_x - tip.x(), thermos.y() - stick.y(),
                                  kThermosPos.z() - stick.z());
        Action a = MoveToward(hand, hand + err, kGain, kGrip);
        a[0] = std::clamp(a[0], -kPushSpeed, kPushSpeed);
        return a;
      }
    }
    return {0, 0, 0, -1};
  }

 private:
  static constexpr double kGain = 10.0;
  static constexpr double kGrip = 0.7;
  static constexpr double kGraspOffsetX = 0.0;  // grasp the stick at its centre
  static constexpr double kPushLead = 0.035;
  static constexpr double kPushSpeed = 0.4;
  static constexpr double kStopShort = 0.04;
  enum class Phase { kAbove, kDescend, kGrip, kLift, kApproach, kPush };
  Phase phase_ = Phase::kAbove;
  int grip_steps_ = 0;
  int stick_ = -1, thermos_ = -1;
};

class StickPushTask : public SingleSkillTaskOf<Instance, Expert> {
 public:
  StickPushTask() : SingleSkillTaskOf(MakeInfo()) {}

  std::string BuildScene(const Layout& layout) const override {
    SceneBuilder s("appl-stick-push");
    auto& wb = s.worldbody();

    auto& stick = wb.Add("body");
    stick.Set("name", "stick").Set("pos", {layout.factors[0], kStickY, kStickZ0});
    stick.Add("freejoint").Set("name", "stick_free");
    // The pads' stiff, high-priority contacts (gripper.cc) keep the 25 N squeeze from
    // sinking into this 20 g body, so it does not creep out of the grasp while pushing.
    stick.Add("geom").Set("name", "stick_geom").Set("type", "box").Set("size", kStickHalf)
        .Set("mass", kStickMass).Set("condim", 4).Set("friction", {1.5, 0.02, 0.0002})
        .Set("material", "blue");

    auto& thermos = wb.Add("body");
    thermos.Set("name", "thermos").Set("pos", kThermosPos);
    for (const char* axis : {"x", "y"}) {
      thermos.Add("joint").Set("name", std::string("thermos_") + axis).Set("type", "slide")
          .Set("axis", axis[0] == 'x' ? "1 0 0" : "0 1 0").Set("limited", "true")
          .Set("range", {-kSlideRange, kSlideRange}).Set("damping", kSlideDamping)
          .Set("frictionloss", kSlideFrictionLoss);
    }
    const double centre_z = kThermosBottom + kThermosHalfHeight - kThermosPos.z();
    thermos.Add("geom").Set("name", "thermos_body").Set("type", "cylinder")
        .Set("size", {kThermosRadius, kThermosHalfHeight}).Set("pos", {0, 0, centre_z})
        .Set("mass", kThermosMass).Set("material", "metal");
    thermos.Add("geom").Set("name", "thermos_lug").Set("type", "box").Set("size", kLugHalf)
        .Set("pos", {kLugCentreX, 0, 0}).Set("mass", kLugMass).Set("condim", 4)
        .Set("friction", {1.0, 0.01, 0.0002}).Set("material", "dark");
    thermos.Add("geom").Set("name", "thermos_lid").Set("type", "cylinder")
        .Set("size", {0.045, 0.012}).Set("pos", {0, 0, centre_z + kThermosHalfHeight + 0.012})
        .Set("material", "red").Set("contype", 0).Set("conaffinity", 0).Set("mass", 0.0);
    thermos.Add("site").Set("name", "thermos_ref").Set("pos", {0, 0, 0}).Set("size", {0.005})
        .Set("rgba", {1, 1, 0, 0});
    // The thermos cannot move vertically; keep it out of contact with the table.
    s.contact().Add("exclude").Set("body1", "world").Set("body2", "thermos");

    s.AddGoalMarker(TargetOf(layout));
    return s.ToString();
  }


 private:
  static TaskInfo MakeInfo() {
    TaskInfo info = SingleSkillInfo();
    info.name = "stick-push";
    info.native_id = "stick-push-v3";
    info.summary =
        "Pick up a light stick lying on the table, lift it and use its end to push a heavy "
        "thermos (on x/y slides) along +x toward a target on the far side.";
    info.success_rule =
        "thermos reference point within 0.12 m of the target, and at the same time a finger "
        "or the palm touches the stick, the gripper aperture is positive and the stick centre "
        "is more than 0.01 m above its initial height (0.02 m)";
    info.factors = {
        FactorSpec{"stick_x", "m", "stick centre x (y = 0.6, resting on the table)",
                   {-0.065, -0.060}, {-0.050, -0.045}, {-0.080, -0.073}, {-0.037, -0.030}},
        FactorSpec{"target_y", "m", "target y (x = 0.4, at the reference point's height 0.05)",
                   {0.565, 0.572}, {0.580, 0.587}, {0.550, 0.557}, {0.593, 0.600}}};
    info.schema = SingleSkillSchema(
        info.name, {"stick", "the stick (box 0.1 x 0.04 x 0.04, 0.02 kg), its centre"},
        {"thermos",
         "the thermos reference point: its axis at the height of the lug the stick pushes "
         "(the thermos only translates, so its quaternion stays identity)"},
        "target for the thermos reference point", {});
    info.metrics = {
        {"thermos_target_dist", "m", "distance from the thermos reference point to the target"},
        {"stick_lift", "m", "stick centre height above its initial height (0.02)"},
        {"stick_contact", "bool", "a finger pad or the palm touches the stick"},
        {"grasp_ok", "bool", "stick touched, aperture positive and stick lifted by > 0.01"},
        SuccessMetric()};
    return info;
  }
};

}  // namespace

const SingleSkillTask& StickPush() {
  static const StickPushTask task;
  return task;
}

}  // namespace appl::tasks::single
