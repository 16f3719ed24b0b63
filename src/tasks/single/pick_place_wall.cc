// pick-place-wall: lift a puck over a low wall and bring it to a goal point in the air.
//
// Scene (world frame, metres): puck — cylinder r 0.02, half-height 0.02, mass 0.75,
// free — starts at (object_x, 0.6, 0.02).  Wall — static box, half-size
// (0.12, 0.01, 0.06), centred at (0.1, 0.75, 0.06) — stands between the puck and the
// goal at (goal_x, 0.85, 0.15).  Success: puck-to-goal distance <= 0.07.
#include <cmath>

#include "single_skill.h"

namespace appl::tasks::single {
namespace {

constexpr double kPuckY = 0.6;
constexpr double kPuckRadius = 0.02;
constexpr double kPuckHalfHeight = 0.02;
constexpr double kGoalY = 0.85;
constexpr double kGoalZ = 0.15;
const Eigen::Vector3d kWallPos{0.1, 0.75, 0.06};
const Eigen::Vector3d kWallHalf{0.12, 0.01, 0.06};
constexpr double kSuccessDist = 0.07;

Eigen::Vector3d GoalOf(const Layout& l) { return {l.factors[1], kGoalY, kGoalZ}; }

class Instance : public TaskInstance {
 public:
  Instance(const sim::Model& model, const Layout& layout)
      : puck_(model.BodyId("puck")), goal_(GoalOf(layout)), gripper_(model), m_(model.get()) {}

  void ObjectSlots(const mjData* d, double* out) const override {
    Put(out, BodyPos(d, puck_));
    Put(out + 3, BodyQuat(d, puck_));
    PutEmptySlot(out + 7);
  }
  Eigen::Vector3d Goal() const override { return goal_; }
  void Extras(const mjData* d, double* out) const override {
    Put(out, kWallPos);
    Put(out + 3, kWallHalf);
  }
  void ResetEpisode(const mjData* d) override {}
  bool Evaluate(const mjData* d, double* metrics) override {
    const Eigen::Vector3d puck = BodyPos(d, puck_);
    const double dist = (puck - goal_).norm();
    const bool success = dist <= kSuccessDist;
    metrics[0] = dist;
    metrics[1] = puck.z();
    metrics[2] = (gripper_.Tcp(d) - puck).norm();
    metrics[3] = gripper_.BothPadsTouchBody(m_, d, puck_) ? 1.0 : 0.0;
    metrics[4] = success ? 1.0 : 0.0;
    return success;
  }

 private:
  int puck_;
  Eigen::Vector3d goal_;
  GripperBinding gripper_;
  const mjModel* m_;
};

// Scripted expert (gain 10): above the puck -> down -> close -> straight up until clear
// of the wall -> over the goal -> to the goal.
class Expert : public SingleSkillController {
 public:
  void Reset(const SingleSkillEnv& env) override {
    phase_ = Phase::kAbove;
    grip_steps_ = 0;
  }

  Action Act(const SingleSkillEnv& env) override {
    const Eigen::Vector3d hand = env.gripper().Tcp(env.d());
    const Eigen::Vector3d puck = env.FieldVec3("puck_pos");
    const Eigen::Vector3d goal = env.FieldVec3("goal_pos");
    constexpr double kGain = 10.0;
    switch (phase_) {
      case Phase::kAbove: {
        const Eigen::Vector3d target = puck + Eigen::Vector3d(0, 0, 0.1);
        if ((hand.head<2>() - puck.head<2>()).norm() < 0.008) phase_ = Phase::kDescend;
        return MoveToward(hand, target, kGain, -1.0);
      }
      case Phase::kDescend: {
        const Eigen::Vector3d target = puck + Eigen::Vector3d(0, 0, 0.002);
        if (std::abs(hand.z() - target.z()) < 0.006) phase_ = Phase::kGrip;
        return MoveToward(hand, target, kGain, -1.0);
      }
      case Phase::kGrip: {
        if (++grip_steps_ >= 16) phase_ = Phase::kLift;
        return MoveToward(hand, puck + Eigen::Vector3d(0, 0, 0.002), kGain, 0.9);
      }
      case Phase::kLift: {
        // Straight up while the puck is inside the wall's footprint.
        const bool in_footprint = puck.x() > -0.15 && puck.x() < 0.35 && puck.y() > 0.6 - 1e-3 &&
                                  puck.y() < 0.8;
        if (!in_footprint || puck.z() > 0.25) phase_ = Phase::kOver;
        return MoveToward(hand, Eigen::Vector3d(hand.x(), hand.y(), 0.32), kGain, 0.9);
      }
      case Phase::kOver: {
        const Eigen::Vector3d over(goal.x(), goal.y(), std::max(goal.z(), 0.27));
        if ((hand.head<2>() - goal.head<2>()).norm() < 0.02) phase_ = Phase::kPlace;
        return MoveToward(hand, over, kGain, 0.9);
      }
      case Phase::kPlace:
        return MoveToward(hand, goal, kGain, 0.9);
    }
    return {0, 0, 0, -1};
  }

 private:
  enum class Phase { kAbove, kDescend, kGrip, kLift, kOver, kPlace };
  Phase phase_ = Phase::kAbove;
  int grip_steps_ = 0;
};

class PickPlaceWallTask : public SingleSkillTaskOf<Instance, Expert> {
 public:
  PickPlaceWallTask() : SingleSkillTaskOf(MakeInfo()) {}

  std::string BuildScene(const Layout& layout) const override {
    SceneBuilder s("appl-pick-place-wall");
    auto& wb = s.worldbody();
    auto& puck = wb.Add("body");
    puck.Set("name", "puck").Set("pos", {layout.factors[0], kPuckY, kPuckHalfHeight});
    puck.Add("freejoint").Set("name", "puck_free");
    puck.Add("geom").Set("name", "puck_geom").Set("type", "cylinder")
        .Set("size", {kPuckRadius, kPuckHalfHeight}).Set("mass", 0.75).Set("condim", 4)
        .Set("friction", {1.0, 0.01, 0.0002}).Set("material", "red");
    wb.Add("geom").Set("name", "wall").Set("type", "box").Set("size", kWallHalf)
        .Set("pos", kWallPos).Set("material", "wood");
    s.AddGoalMarker(GoalOf(layout));
    return s.ToString();
  }


 private:
  static TaskInfo MakeInfo() {
    TaskInfo info = SingleSkillInfo();
    info.name = "pick-place-wall";
    info.native_id = "pick-place-wall-v3";
    info.summary =
        "Pick up a heavy puck, lift it over a low wall and hold it at a goal point in the air "
        "behind the wall.";
    info.success_rule = "puck-to-goal Euclidean distance <= 0.07 m";
    info.factors = {FactorSpec{"object_x", "m", "puck start x (y = 0.6, on the table)",
                               {-0.030, -0.015}, {0.015, 0.030}, {-0.050, -0.040}, {0.040, 0.050}},
                    FactorSpec{"goal_x", "m", "goal x (y = 0.85, z = 0.15)",
                               {-0.030, -0.015}, {0.015, 0.030}, {-0.050, -0.040}, {0.040, 0.050}}};
    info.schema = SingleSkillSchema(
        info.name, {"puck", "the puck (cylinder r 0.02, height 0.04, 0.75 kg)"},
        EmptySlot(),
        "goal point for the puck centre",
        {{"wall_pos", 3, FieldKind::kPoint, "world", "m", "centre of the wall box"},
         {"wall_half_size", 3, FieldKind::kVector, "world", "m", "half extents of the wall box"}});
    info.metrics = {{"object_goal_dist", "m", "distance from the puck centre to the goal"},
                    {"object_height", "m", "height of the puck centre above the table"},
                    {"hand_object_dist", "m", "distance from the tool centre point to the puck"},
                    {"grasped", "bool", "both finger pads touch the puck"},
                    SuccessMetric()};
    return info;
  }
};

}  // namespace

const SingleSkillTask& PickPlaceWall() {
  static const PickPlaceWallTask task;
  return task;
}

}  // namespace appl::tasks::single
