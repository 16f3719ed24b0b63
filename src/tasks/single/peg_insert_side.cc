// peg-insert-side: pick up a peg lying on the table and push its head sideways into a
// square tunnel through the front face of a block (adapts peg-insert-side-v3).
//
// Scene (world frame, metres):
//   peg   — box 0.24 x 0.03 x 0.03 (long axis x), 0.2 kg, centre starts at
//           (0, peg_y, 0.015).  It moves on three world-axis slide joints, so its
//           orientation is fixed by construction.  Sites: "peg_head" at -0.1 x from the
//           centre (the end that goes in), "peg_grasp" at (+0.03, 0, +0.01).
//   block — static 0.2 m cube centred at (-0.3, box_y, 0.1) (spans z 0..0.2), with a
//           6 x 6 cm square tunnel along x, z 0.10..0.16, |y - box_y| <= 0.03, open at the
//           +x face (x = -0.2) and closed by a 2 cm back plate (x -0.40..-0.38).
//   target ("hole") — site at (-0.27, box_y, 0.13): on the tunnel axis, 7 cm inside the
//           mouth.
// Success: || (head - target) .* (1, 2, 2) || <= 0.07.
#include <cmath>

#include "single_skill.h"

namespace appl::tasks::single {
namespace {

// Peg.
const Eigen::Vector3d kPegHalf{0.12, 0.015, 0.015};
constexpr double kPegMass = 0.2;
const Eigen::Vector3d kHeadOffset{-0.10, 0.0, 0.0};
const Eigen::Vector3d kGraspOffset{0.03, 0.0, 0.01};
// Block: cube of edge 0.2 whose +x face (the mouth) is at x = -0.2.
constexpr double kBlockX = -0.3;
constexpr double kBlockHalf = 0.1;
constexpr double kTunnelHalf = 0.03;   // half of the 6 cm square section
constexpr double kTunnelZ = 0.13;      // tunnel axis height (z 0.10..0.16)
constexpr double kBackPlate = 0.02;    // thickness of the plate closing the tunnel's far end
constexpr double kTargetDepth = 0.07;  // target distance inside the mouth
// Success.
const Eigen::Vector3d kErrWeights{1.0, 2.0, 2.0};
constexpr double kSuccessErr = 0.07;

constexpr double kMouthX = kBlockX + kBlockHalf;

Eigen::Vector3d TargetOf(const Layout& l) {
  return {kMouthX - kTargetDepth, l.factors[1], kTunnelZ};
}

double WeightedErr(const Eigen::Vector3d& head, const Eigen::Vector3d& target) {
  return (head - target).cwiseProduct(kErrWeights).norm();
}

class Instance : public TaskInstance {
 public:
  Instance(const sim::Model& model, const Layout& layout)
      : peg_(model.BodyId("peg")),
        head_(model.SiteId("peg_head")),
        grasp_(model.SiteId("peg_grasp")),
        target_(TargetOf(layout)),
        gripper_(model),
        m_(model.get()) {}

  void ObjectSlots(const mjData* d, double* out) const override {
    Put(out, SitePos(d, grasp_));
    Put(out + 3, BodyQuat(d, peg_));
    PutEmptySlot(out + 7);
  }
  Eigen::Vector3d Goal() const override { return target_; }
  void Extras(const mjData* d, double* out) const override { Put(out, SitePos(d, head_)); }
  void ResetEpisode(const mjData* d) override {}
  bool Evaluate(const mjData* d, double* metrics) override {
    const Eigen::Vector3d head = SitePos(d, head_);
    const double err = WeightedErr(head, target_);
    const bool success = err <= kSuccessErr;
    metrics[0] = err;
    metrics[1] = (head - target_).norm();
    metrics[2] = BodyPos(d, peg_).z();
    metrics[3] = gripper_.BothPadsTouchBody(m_, d, peg_) ? 1.0 : 0.0;
    metrics[4] = success ? 1.0 : 0.0;
    return success;
  }

 private:
  int peg_, head_, grasp_;
  Eigen::Vector3d target_;
  GripperBinding gripper_;
  const mjModel* m_;
};

// Scripted expert (gain 25): above the grasp point -> down -> close -> lift the peg and
// bring its head onto the tunnel axis (y, z) while it is still outside the block -> slide
// in along -x.  While carrying, the hand is steered by the head's error (the peg is rigid
// in the grasp, so moving the hand by the head's error moves the head onto its target).
class Expert : public SingleSkillController {
 public:
  void Reset(const SingleSkillEnv& env) override {
    phase_ = Phase::kAbove;
    grip_steps_ = 0;
    settle_steps_ = 0;
    prev_hand_ = env.gripper().Tcp(env.d());
  }

  Action Act(const SingleSkillEnv& env) override {
    const Eigen::Vector3d hand = env.gripper().Tcp(env.d());
    const Eigen::Vector3d grasp = env.FieldVec3("peg_pos");
    const Eigen::Vector3d head = env.FieldVec3("peg_head_pos");
    const Eigen::Vector3d target = env.FieldVec3("goal_pos");
    const double speed = (hand - prev_hand_).norm();  // metres per control step
    prev_hand_ = hand;
    constexpr double kGain = 25.0;
    constexpr double kGrip = 0.6;
    switch (phase_) {
      case Phase::kAbove: {
        const Eigen::Vector3d above = grasp + Eigen::Vector3d(0, 0, 0.08);
        if ((hand.head<2>() - grasp.head<2>()).norm() < 0.006 && speed < 0.003)
          phase_ = Phase::kDescend;
        return MoveToward(hand, above, kGain, -1.0);
      }
      case Phase::kDescend: {
        const Eigen::Vector3d at = grasp + Eigen::Vector3d(0, 0, -0.004);
        if (std::abs(hand.z() - at.z()) < 0.004 && speed < 0.002) phase_ = Phase::kGrip;
        return MoveToward(hand, at, kGain, -1.0);
      }
      case Phase::kGrip: {
        if (++grip_steps_ >= 14) phase_ = Phase::kAlign;
        return MoveToward(hand, grasp + Eigen::Vector3d(0, 0, -0.004), kGain, kGrip);
      }
      case Phase::kAlign: {
        // Head to the pre-insertion point on the tunnel axis, 8 cm in front of the mouth.
        const Eigen::Vector3d pre(kMouthX + 0.08, target.y(), target.z());
        const Eigen::Vector3d err = pre - head;
        const bool aligned = std::abs(err.y()) < 0.003 && std::abs(err.z()) < 0.003 &&
                             std::abs(err.x()) < 0.01 && speed < 0.002;
        settle_steps_ = aligned ? settle_steps_ + 1 : 0;
        if (settle_steps_ >= 2) phase_ = Phase::kInsert;
        return MoveToward(hand, hand + err, kGain, kGrip);
      }
      case Phase::kInsert: {
        // Slide along the axis; aim 1 cm past the target so the error keeps shrinking.
        const Eigen::Vector3d in(target.x() - 0.01, target.y(), target.z());
        return MoveToward(hand, hand + (in - head), kGain, kGrip);
      }
    }
    return {0, 0, 0, -1};
  }

 private:

  enum class Phase { kAbove, kDescend, kGrip, kAlign, kInsert };
  Phase phase_ = Phase::kAbove;
  int grip_steps_ = 0;
  int settle_steps_ = 0;
  Eigen::Vector3d prev_hand_ = Eigen::Vector3d::Zero();
};

class PegInsertSideTask : public SingleSkillTaskOf<Instance, Expert> {
 public:
  PegInsertSideTask() : SingleSkillTaskOf(MakeInfo()) {}

  std::string BuildScene(const Layout& layout) const override {
    SceneBuilder s("appl-peg-insert-side");
    auto& wb = s.worldbody();

    auto& peg = wb.Add("body");
    peg.Set("name", "peg").Set("pos", {0.0, layout.factors[0], kPegHalf.z()});
    for (const char* axis : {"x", "y", "z"}) {
      peg.Add("joint").Set("name", std::string("peg_") + axis).Set("type", "slide")
          .Set("axis", axis[0] == 'x' ? "1 0 0" : axis[0] == 'y' ? "0 1 0" : "0 0 1")
          .Set("damping", 0.05);
    }
    peg.Add("geom").Set("name", "peg_geom").Set("type", "box").Set("size", kPegHalf)
        .Set("mass", kPegMass).Set("friction", {1.0, 0.01, 0.0002}).Set("material", "green");
    // A red band marks the head end.
    peg.Add("geom").Set("name", "peg_tip").Set("type", "box")
        .Set("size", {0.02, kPegHalf.y() + 0.0005, kPegHalf.z() + 0.0005})
        .Set("pos", {-kPegHalf.x() + 0.02, 0, 0}).Set("material", "red").Set("contype", 0)
        .Set("conaffinity", 0).Set("mass", 0.0);
    peg.Add("site").Set("name", "peg_head").Set("pos", kHeadOffset).Set("size", {0.005})
        .Set("rgba", {1, 1, 0, 1});
    peg.Add("site").Set("name", "peg_grasp").Set("pos", kGraspOffset).Set("size", {0.004})
        .Set("rgba", {0, 0, 1, 0});

    // The block, from five static boxes around the tunnel.
    const double y = layout.factors[1];
    const double t = kTunnelHalf, h = kBlockHalf;
    const double z_lo = kTunnelZ - t, z_hi = kTunnelZ + t;
    auto box = [&](const char* name, Eigen::Vector3d centre, Eigen::Vector3d half) {
      wb.Add("geom").Set("name", name).Set("type", "box").Set("pos", centre).Set("size", half)
          .Set("material", "wood");
    };
    box("block_bottom", {kBlockX, y, z_lo / 2}, {h, h, z_lo / 2});
    box("block_top", {kBlockX, y, (z_hi + 2 * h) / 2}, {h, h, (2 * h - z_hi) / 2});
    const double side_half = (h - t) / 2;
    box("block_left", {kBlockX, y + t + side_half, kTunnelZ}, {h, side_half, t});
    box("block_right", {kBlockX, y - t - side_half, kTunnelZ}, {h, side_half, t});
    box("block_back", {kBlockX - h + kBackPlate / 2, y, kTunnelZ}, {kBackPlate / 2, t, t});

    wb.Add("site").Set("name", "hole").Set("type", "sphere").Set("size", {0.008})
        .Set("pos", TargetOf(layout)).Set("material", "goal");
    return s.ToString();
  }


 private:
  static TaskInfo MakeInfo() {
    TaskInfo info = SingleSkillInfo();
    info.name = "peg-insert-side";
    info.native_id = "peg-insert-side-v3";
    info.summary =
        "Grasp a long square peg lying on the table, lift it, line its head up with a 6 x 6 cm "
        "square tunnel in the front face of a block and push it in sideways (along -x).";
    info.success_rule =
        "|| (peg head - target) * (1, 2, 2) || <= 0.07 m (element-wise weights on x, y, z; "
        "target on the tunnel axis 7 cm inside the mouth)";
    info.factors = {
        FactorSpec{"peg_y", "m", "peg start y (centre at x = 0, lying on the table)",
                   {0.550, 0.575}, {0.625, 0.650}, {0.500, 0.525}, {0.675, 0.700}},
        FactorSpec{"box_y", "m", "y of the block and its tunnel (block centre x = -0.3)",
                   {0.500, 0.525}, {0.575, 0.600}, {0.425, 0.450}, {0.650, 0.675}}};
    info.schema = SingleSkillSchema(
        info.name,
        {"peg", "the peg (box 0.24 x 0.03 x 0.03 m, 0.2 kg, orientation fixed), located by "
                "its grasp point (+0.03 x, +0.01 z from its centre)"},
        EmptySlot(),
        "target point for the peg head, on the tunnel axis 7 cm inside the mouth",
        {{"peg_head_pos", 3, FieldKind::kPoint, "world", "m",
          "the peg head (0.1 m from the centre toward the end that goes in)"}});
    info.metrics = {
        {"peg_head_target_err", "m", "|| (peg head - target) * (1, 2, 2) ||, the success measure"},
        {"peg_head_target_dist", "m", "Euclidean distance from the peg head to the target"},
        {"peg_height", "m", "height of the peg centre above the table"},
        {"grasped", "bool", "both finger pads touch the peg"},
        SuccessMetric()};
    return info;
  }
};

}  // namespace

const SingleSkillTask& PegInsertSide() {
  static const PegInsertSideTask task;
  return task;
}

}  // namespace appl::tasks::single
