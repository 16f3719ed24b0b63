// drawer-open (adapts drawer-open-v3): pull a drawer out of a cabinet by its handle bar.
//
// Cabinet frame (metres): origin on the table under the centre of the case, local -y
// toward the robot.  The whole cabinet — case, drawer slide and handle — is built at the
// sampled pose: translated to (cabinet_x, 0.88, 0) and turned by cabinet_yaw about world z.
// The drawer slides out along local -y on a joint limited to [0, 0.16] (damping 2,
// mass 0.38); a rear retaining rail stops it behind its closed position.  Its handle is a
// capsule bar along local x, 6 cm in front of the drawer face, at height 0.09.
// p = joint position / 0.16.  Success: p in [0.75, 1.01] for three consecutive control
// steps, with p in [-0.01, 1.01] after every step of the episode so far.
#include <cmath>

#include "single_skill.h"

namespace appl::tasks::single {
namespace {

// ---- layout ----------------------------------------------------------------------------
constexpr double kCabinetY = 0.88;  // nominal cabinet origin y
constexpr double kTravel = 0.16;    // drawer joint range [0, kTravel]
constexpr double kGoalProgress = 0.8;

// ---- case (cabinet frame) --------------------------------------------------------------
constexpr double kCaseHalfX = 0.12;   // outer 0.24 wide
constexpr double kCaseHalfY = 0.10;   // outer 0.20 deep, front at y = -0.10
constexpr double kCaseHeight = 0.17;
constexpr double kBoard = 0.01;       // board thickness

// ---- drawer (cabinet frame at p = 0) ----------------------------------------------------
constexpr double kFaceBackY = -0.102;  // 2 mm in front of the case
constexpr double kFaceThick = 0.012;
constexpr double kFaceFrontY = kFaceBackY - kFaceThick;  // -0.114
constexpr double kTrayBackY = 0.078;
constexpr double kHandleStandoff = 0.06;  // face front to bar axis
constexpr double kHandleY = kFaceFrontY - kHandleStandoff;  // -0.174
constexpr double kHandleZ = 0.09;
constexpr double kHandleRadius = 0.007;
constexpr double kHandleHalfLength = 0.056;
constexpr double kPostX = 0.05;
constexpr double kRailGap = 0.001;  // rail face behind the closed drawer's back
constexpr double kStopTimeConst = 0.005;  // stiff end stops (joint limit, rail)

// Success: HoldAndValidityRule (single_skill.h) on p = slide position / kTravel.

struct Pose {
  Eigen::Vector3d origin;
  double yaw;  // radians
};
Pose PoseOf(const Layout& l) {
  return {Eigen::Vector3d(l.factors[0], kCabinetY, 0.0), DegToRad(l.factors[1])};
}
/// Handle bar centre, world frame, at progress p.
Eigen::Vector3d HandleAt(const Pose& pose, double p) {
  return pose.origin + RotZ(pose.yaw) * Eigen::Vector3d(0.0, kHandleY - kTravel * p, kHandleZ);
}
Eigen::Vector3d GoalOf(const Layout& l) { return HandleAt(PoseOf(l), kGoalProgress); }

class Instance : public TaskInstance {
 public:
  Instance(const sim::Model& model, const Layout& layout)
      : cabinet_(model.BodyId("cabinet")),
        drawer_(model.BodyId("drawer")),
        handle_(model.SiteId("handle")),
        slide_adr_(model.JointQposAdr("drawer_slide")),
        yaw_(PoseOf(layout).yaw),
        goal_(GoalOf(layout)) {}

  void ObjectSlots(const mjData* d, double* out) const override {
    Put(out, SitePos(d, handle_));
    Put(out + 3, BodyQuat(d, drawer_));
    Put(out + 7, BodyPos(d, cabinet_));
    Put(out + 10, BodyQuat(d, cabinet_));
  }
  Eigen::Vector3d Goal() const override { return goal_; }
  void Extras(const mjData* d, double* out) const override { PutYaw(out, yaw_); }
  void ResetEpisode(const mjData* d) override { rule_.Reset(); }
  bool Evaluate(const mjData* d, double* metrics) override {
    const double p = d->qpos[slide_adr_] / kTravel;
    const bool success = rule_.Update(p);
    metrics[0] = p;
    metrics[1] = rule_.hold_steps();
    metrics[2] = rule_.valid() ? 1.0 : 0.0;
    metrics[3] = (SitePos(d, handle_) - goal_).norm();
    metrics[4] = success ? 1.0 : 0.0;
    return success;
  }

 private:
  int cabinet_, drawer_, handle_, slide_adr_;
  double yaw_;
  Eigen::Vector3d goal_;
  HoldAndValidityRule rule_;
};

// Scripted expert, gripper open throughout.  The +y finger pad is lowered into the gap
// between the handle bar and the drawer face (its centre on the bar's perpendicular
// through the bar centre), then the hand pulls along the drawer's opening direction so
// that pad hooks the bar.  The opening direction and the pad's extent across the bar
// come from the cabinet yaw (privileged, also in the observation).
class Expert : public SingleSkillController {
 public:
  void Reset(const SingleSkillEnv& env) override { phase_ = Phase::kAbove; }

  Action Act(const SingleSkillEnv& env) override {
    const Eigen::Vector3d tcp = env.gripper().Tcp(env.d());
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos");
    const auto yaw_v = env.Field("cabinet_yaw");
    const double c = yaw_v[0], s = yaw_v[1];
    const Eigen::Vector3d into(-s, c, 0.0);  // toward the cabinet, across the bar
    const double p = env.Metric("drawer_progress");
    // Half extent of the (world-aligned) pad across the bar.
    const double pad_across = kPadHalfX * std::abs(s) + kPadHalfY * std::abs(c);
    const double touch = kHandleRadius + pad_across;  // pad centre behind the bar axis
    const Eigen::Vector3d pad_offset(0.0, GripperSpec::kPadOpenY, 0.0);
    auto tcp_for = [&](double behind, double dz) {
      return Eigen::Vector3d(handle + behind * into - pad_offset + Eigen::Vector3d(0, 0, dz));
    };
    switch (phase_) {
      case Phase::kAbove: {
        const Eigen::Vector3d target = tcp_for(touch + kClearance, kAboveDz);
        if ((tcp.head<2>() - target.head<2>()).norm() < 0.003) phase_ = Phase::kDescend;
        return MoveToward(tcp, target, kApproachGain, -1.0);
      }
      case Phase::kDescend: {
        const Eigen::Vector3d target = tcp_for(touch + kClearance, kGripDz);
        if (std::abs(tcp.z() - target.z()) < 0.004) phase_ = Phase::kPull;
        return MoveToward(tcp, target, kApproachGain, -1.0);
      }
      case Phase::kPull: {
        // Along the opening direction: gain 50 on the drawer's remaining travel to
        // kPullProgress (plus the pad's gap to the bar), at most 1 cm per step; across the
        // bar and in height: hold the pad where it was lowered.
        const Eigen::Vector3d out = -into;
        const Eigen::Vector3d hook = tcp_for(touch, kGripDz);
        const double ahead = (hook - tcp).dot(out) + kTravel * (kPullProgress - p);
        const Eigen::Vector3d hold = hook - tcp - (hook - tcp).dot(out) * out;
        const Eigen::Vector3d v =
            std::clamp(kPullGain * ahead, -1.0, 1.0) * out + kApproachGain * hold;
        return MoveToward(Eigen::Vector3d::Zero(), v, 1.0, -1.0);
      }
    }
    return {0, 0, 0, -1};
  }

 private:
  static constexpr double kPadHalfX = 0.012, kPadHalfY = 0.006;  // finger pad box
  static constexpr double kClearance = 0.005;  // pad to bar while descending
  static constexpr double kAboveDz = 0.12;     // TCP above the bar: pads clear the case top
  static constexpr double kGripDz = -0.005;    // TCP relative to the bar while pulling
  static constexpr double kApproachGain = 10.0;
  static constexpr double kPullGain = 50.0;
  static constexpr double kPullProgress = 0.9;
  enum class Phase { kAbove, kDescend, kPull };
  Phase phase_ = Phase::kAbove;
};

class DrawerOpenTask : public SingleSkillTaskOf<Instance, Expert> {
 public:
  DrawerOpenTask() : SingleSkillTaskOf(MakeInfo()) {}

  std::string BuildScene(const Layout& layout) const override {
    const Pose pose = PoseOf(layout);
    SceneBuilder s("appl-drawer-open");
    auto& cab = s.worldbody().Add("body");
    cab.Set("name", "cabinet").Set("pos", pose.origin).Set("quat", sim::YawQuat(pose.yaw));
    auto box = [](sim::XmlElement& body, const char* name, const Eigen::Vector3d& centre,
                  const Eigen::Vector3d& half, const char* material) -> sim::XmlElement& {
      return body.Add("geom").Set("name", name).Set("type", "box").Set("pos", centre)
          .Set("size", half).Set("material", material);
    };
    // Case: bottom, top, two side walls, back; open at the front (local -y).
    const double inner_h = kCaseHeight - 2 * kBoard;
    box(cab, "case_bottom", {0, 0, kBoard / 2}, {kCaseHalfX, kCaseHalfY, kBoard / 2}, "wood");
    box(cab, "case_top", {0, 0, kCaseHeight - kBoard / 2}, {kCaseHalfX, kCaseHalfY, kBoard / 2},
        "wood");
    for (int side : {-1, 1}) {
      box(cab, side < 0 ? "case_wall_r" : "case_wall_l",
          {side * (kCaseHalfX - kBoard / 2), 0, kCaseHeight / 2},
          {kBoard / 2, kCaseHalfY, inner_h / 2}, "wood");
    }
    box(cab, "case_back", {0, kCaseHalfY - kBoard / 2, kCaseHeight / 2},
        {kCaseHalfX - kBoard, kBoard / 2, inner_h / 2}, "wood");
    // Rear retaining rail: a static stop just behind the closed drawer's back panel.
    const double rail_front = kTrayBackY + kRailGap, rail_back = kCaseHalfY - kBoard;
    box(cab, "rear_rail", {0, (rail_front + rail_back) / 2, 0.05},
        {0.09, (rail_back - rail_front) / 2, 0.008}, "dark")
        .Set("solref", {kStopTimeConst, 1.0});

    // Drawer: clear of the case everywhere (>= 3 mm), so it only touches the rail.
    auto& dr = cab.Add("body");
    dr.Set("name", "drawer").Set("pos", {0, 0, 0});
    dr.Add("joint").Set("name", "drawer_slide").Set("type", "slide").Set("axis", {0, -1, 0})
        .Set("limited", "true").Set("range", {0, kTravel}).Set("damping", 2.0)
        .Set("solreflimit", {kStopTimeConst, 1.0});
    box(dr, "drawer_face", {0, (kFaceBackY + kFaceFrontY) / 2, 0.08},
        {kCaseHalfX - 0.004, kFaceThick / 2, 0.066}, "white").Set("mass", 0.12);
    const double tray_front = kFaceBackY, tray_cy = (tray_front + kTrayBackY) / 2,
                 tray_hy = (kTrayBackY - tray_front) / 2;
    box(dr, "drawer_bottom", {0, tray_cy, 0.016}, {0.104, tray_hy, 0.003}, "white")
        .Set("mass", 0.08);
    for (int side : {-1, 1}) {
      box(dr, side < 0 ? "drawer_side_r" : "drawer_side_l", {side * 0.101, tray_cy, 0.055},
          {0.003, tray_hy, 0.036}, "white").Set("mass", 0.04);
    }
    box(dr, "drawer_back", {0, kTrayBackY - 0.003, 0.055}, {0.098, 0.003, 0.036}, "white")
        .Set("mass", 0.04);
    for (int side : {-1, 1}) {
      box(dr, side < 0 ? "handle_post_r" : "handle_post_l",
          {side * kPostX, (kFaceFrontY + kHandleY) / 2, kHandleZ},
          {0.006, kHandleStandoff / 2, 0.006}, "metal").Set("mass", 0.01);
    }
    dr.Add("geom").Set("name", "handle_bar").Set("type", "capsule")
        .Set("fromto", {-kHandleHalfLength, kHandleY, kHandleZ, kHandleHalfLength, kHandleY,
                        kHandleZ})
        .Set("size", {kHandleRadius}).Set("material", "metal").Set("mass", 0.04);
    dr.Add("site").Set("name", "handle").Set("pos", {0, kHandleY, kHandleZ}).Set("size", {0.004})
        .Set("rgba", {1, 1, 0, 0});
    s.AddGoalMarker(GoalOf(layout), 0.015);
    return s.ToString();
  }


 private:
  static TaskInfo MakeInfo() {
    TaskInfo info = SingleSkillInfo();
    info.name = "drawer-open";
    info.native_id = "drawer-open-v3";
    info.summary =
        "Open a drawer: a cabinet (0.24 x 0.2 x 0.17 m), shifted in x and turned about the "
        "vertical axis, holds a drawer on a 0.16 m slide with a handle bar in front of its "
        "face; pull the drawer out to at least 75% of its travel without forcing it past "
        "either end of the slide.";
    info.success_rule =
        "p = drawer joint position / 0.16 lies in [0.75, 1.01] for 3 consecutive control "
        "steps, and p has stayed in [-0.01, 1.01] after every control step of the episode";
    info.factors = {
        FactorSpec{"cabinet_x", "m", "cabinet origin x (origin y = 0.88, on the table)",
                   {-0.040, -0.020}, {0.020, 0.040}, {-0.100, -0.070}, {0.070, 0.100}},
        FactorSpec{"cabinet_yaw", "deg",
                   "rotation of the whole cabinet (and its drawer slide) about world z",
                   {-10, -5}, {5, 10}, {-37, -33}, {33, 37}}};
    info.schema = SingleSkillSchema(
        info.name,
        {"handle", "the drawer's handle bar (its centre; orientation of the drawer body)"},
        {"cabinet", "the cabinet case (origin on the table under the case centre)"},
        "the handle bar centre when the drawer is open to 80% of its travel",
        {{"cabinet_yaw", 2, FieldKind::kYaw, "world", "1",
          "cabinet heading as (cos yaw, sin yaw) about world z; the drawer opens along "
          "(sin yaw, -cos yaw, 0)"}});
    info.metrics = {
        {"drawer_progress", "1", "p: drawer joint position / 0.16 (0 closed, 1 fully open)"},
        {"hold_steps", "1", "consecutive control steps, up to now, with p in [0.75, 1.01]"},
        {"joint_valid", "bool", "1 while p has stayed in [-0.01, 1.01] after every step"},
        {"handle_goal_dist", "m", "distance from the handle bar centre to the goal"},
        SuccessMetric()};
    return info;
  }
};

}  // namespace

const SingleSkillTask& DrawerOpen() {
  static const DrawerOpenTask task;
  return task;
}

}  // namespace appl::tasks::single
