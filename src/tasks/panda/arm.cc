#include "appl/tasks/panda/arm.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "appl/core/error.h"

namespace appl::tasks::panda {
namespace {

using S = PandaSpec;

// A collision/visual capsule of a link, in the link's DH frame (m).
struct Capsule {
  Eigen::Vector3d from, to;
  double radius;
};

// The links' shapes.  The first capsule of each link is its main body: the link's
// inertia is that of a solid cylinder of the capsule's radius spanning its full length.
const std::array<std::vector<Capsule>, 8> kLinkShapes = {{
    // link0: base column
    {{{0, 0, 0.03}, {0, 0, 0.12}, 0.075}, {{-0.09, 0, 0.04}, {-0.02, 0, 0.04}, 0.05}},
    // link1: column up to joint 2 (origin at the shoulder, z up the column)
    {{{0, 0, -0.19}, {0, 0, -0.02}, 0.065}},
    // link2: shoulder housing along z (joint 2) and the lower upper arm along -y
    {{{0, 0, 0}, {0, -0.15, 0}, 0.06}, {{0, 0, -0.06}, {0, 0, 0.06}, 0.06}},
    // link3: upper upper arm along -z and the elbow offset along +x
    {{{0, 0, -0.15}, {0, 0, -0.03}, 0.06}, {{0, 0, -0.03}, {0.0825, 0, 0}, 0.055}},
    // link4: elbow housing along z (joint 4) and the start of the forearm
    {{{0, 0, -0.055}, {0, 0, 0.055}, 0.055}, {{0, 0, 0}, {-0.0825, 0.09, 0}, 0.05}},
    // link5: forearm along -z up to the wrist
    {{{0, 0, -0.29}, {0, 0, -0.03}, 0.05}},
    // link6: wrist housing along z (joint 6) and the arm to joint 7 along +x
    {{{0, 0, -0.04}, {0, 0, 0.04}, 0.05}, {{0, 0, 0}, {0.088, 0, 0}, 0.045}},
    // link7: flange column along +z
    {{{0, 0, -0.01}, {0, 0, 0.08}, 0.04}},
}};

// Hand housing and finger parts (hand / finger frame), half sizes and centres (m).
const Eigen::Vector3d kHandHalf{0.02, 0.095, 0.026};
const Eigen::Vector3d kHandCentre{0, 0, 0.032};
const Eigen::Vector3d kPadHalf{0.0095, 0.004, 0.0095};
const double kPadCentreZ = S::kTcpOffset - S::kFingerOffset;  // 0.045 from the finger origin
const Eigen::Vector3d kFingerLinkHalf{0.0095, 0.005, 0.018};
// Pad contact time constant (s): 2.5 physics steps (MuJoCo needs at least 2).  Softer pads
// let a held block creep: 1.7 mm over a 9 s transport at 0.01 s, 0.7 mm at 0.005 s.
constexpr double kPadTimeConst = 0.005;

std::string FullInertia(const Eigen::Matrix3d& i) {
  return sim::FormatVec({i(0, 0), i(1, 1), i(2, 2), i(0, 1), i(0, 2), i(1, 2)});
}

// Solid cylinder along the capsule (segment + 2 radius long).
Eigen::Matrix3d CapsuleInertia(const Capsule& c, double mass) {
  const Eigen::Vector3d seg = c.to - c.from;
  const double len = seg.norm() + 2 * c.radius;
  const Eigen::Vector3d u = seg.normalized();
  const double axial = mass * c.radius * c.radius / 2;
  const double perp = mass * (3 * c.radius * c.radius + len * len) / 12;
  return perp * (Eigen::Matrix3d::Identity() - u * u.transpose()) + axial * u * u.transpose();
}

Eigen::Matrix3d BoxInertia(const Eigen::Vector3d& half, double mass) {
  const Eigen::Vector3d s = 2 * half;
  return Eigen::Vector3d(mass * (s.y() * s.y() + s.z() * s.z()) / 12,
                         mass * (s.x() * s.x() + s.z() * s.z()) / 12,
                         mass * (s.x() * s.x() + s.y() * s.y()) / 12)
      .asDiagonal();
}

Eigen::Vector4d QuatRx(double alpha) {
  return {std::cos(alpha / 2), std::sin(alpha / 2), 0, 0};
}

void RobotGeom(sim::XmlElement& g) {
  g.Set("contype", 2).Set("conaffinity", 1).Set("mass", 0.0);
}

void AddCapsules(sim::XmlElement& body, const std::vector<Capsule>& shapes, const char* material) {
  for (const Capsule& c : shapes) {
    Eigen::VectorXd ft(6);
    ft << c.from, c.to;
    auto& g = body.Add("geom");
    g.Set("type", "capsule").Set("fromto", sim::FormatVec(ft)).Set("size", {c.radius})
        .Set("material", material);
    RobotGeom(g);
  }
}

}  // namespace

void AddPandaMaterials(sim::XmlElement& asset) {
  asset.Add("material").Set("name", "panda_white").Set("rgba", {0.93, 0.93, 0.92, 1})
      .Set("specular", 0.4).Set("shininess", 0.4);
  asset.Add("material").Set("name", "panda_dark").Set("rgba", {0.22, 0.22, 0.24, 1})
      .Set("specular", 0.3).Set("shininess", 0.3);
  asset.Add("material").Set("name", "panda_pad").Set("rgba", {0.1, 0.1, 0.1, 1});
}

void AddPanda(sim::XmlElement& worldbody, sim::XmlElement& actuator, const Eigen::Vector3d& base) {
  auto& link0 = worldbody.Add("body");
  link0.Set("name", "panda_link0").Set("pos", base);
  {
    const Capsule& c = kLinkShapes[0][0];
    link0.Add("inertial").Set("pos", Eigen::Vector3d((c.from + c.to) / 2))
        .Set("mass", S::kLinkMass[0])
        .Set("fullinertia", FullInertia(CapsuleInertia(c, S::kLinkMass[0])));
    AddCapsules(link0, kLinkShapes[0], "panda_white");
  }
  sim::XmlElement* parent = &link0;
  for (int i = 0; i < kArmDof; ++i) {
    const DhRow& row = S::kDh[i];
    // Rx(alpha)·Tx(a)·Tz(d); the joint's Rz(q) commutes with Tz(d)
    const Eigen::Vector3d pos(row.a, -std::sin(row.alpha) * row.d, std::cos(row.alpha) * row.d);
    auto& link = parent->Add("body");
    link.Set("name", "panda_link" + std::to_string(i + 1)).Set("pos", pos)
        .Set("quat", QuatRx(row.alpha));
    const Capsule& main = kLinkShapes[i + 1][0];
    link.Add("inertial").Set("pos", Eigen::Vector3d((main.from + main.to) / 2))
        .Set("mass", S::kLinkMass[i + 1])
        .Set("fullinertia", FullInertia(CapsuleInertia(main, S::kLinkMass[i + 1])));
    link.Add("joint").Set("name", ArmJointName(i)).Set("type", "hinge").Set("axis", {0, 0, 1})
        .Set("limited", "true").Set("range", {S::kQMin[i], S::kQMax[i]})
        .Set("armature", S::kArmature);
    AddCapsules(link, kLinkShapes[i + 1], i == kArmDof - 1 ? "panda_dark" : "panda_white");
    const double kp = S::kKp, kv = S::kKv;
    actuator.Add("general").Set("name", "panda_act" + std::to_string(i + 1))
        .Set("joint", ArmJointName(i)).Set("gaintype", "fixed").Set("biastype", "affine")
        .Set("gainprm", {kp}).Set("biasprm", {0, -kp, -kv}).Set("ctrllimited", "true")
        .Set("ctrlrange", {S::kQMin[i], S::kQMax[i]}).Set("forcelimited", "true")
        .Set("forcerange", {-S::kForceLimit, S::kForceLimit});
    parent = &link;
  }

  auto& hand = parent->Add("body");
  hand.Set("name", "panda_hand").Set("pos", {0, 0, S::kFlangeD})
      .Set("quat", {std::cos(S::kHandYaw / 2), 0, 0, std::sin(S::kHandYaw / 2)});
  hand.Add("inertial").Set("pos", kHandCentre).Set("mass", S::kHandMass)
      .Set("fullinertia", FullInertia(BoxInertia(kHandHalf, S::kHandMass)));
  auto& housing = hand.Add("geom");
  housing.Set("name", "hand_housing").Set("type", "box").Set("size", kHandHalf)
      .Set("pos", kHandCentre).Set("material", "panda_white");
  RobotGeom(housing);
  hand.Add("site").Set("name", "tcp").Set("pos", {0, 0, S::kTcpOffset}).Set("size", {0.004})
      .Set("rgba", {1, 0.8, 0, 0});

  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;  // left finger opens toward hand +y
    const double sy = left ? 1.0 : -1.0;
    const std::string tag = left ? "l" : "r";
    auto& f = hand.Add("body");
    f.Set("name", "panda_finger_" + tag).Set("pos", {0, 0, S::kFingerOffset});
    const Eigen::Vector3d link_c(0, sy * (0.005 + kFingerLinkHalf.y()), kFingerLinkHalf.z());
    f.Add("inertial").Set("pos", link_c).Set("mass", S::kFingerMass)
        .Set("fullinertia", FullInertia(BoxInertia(kFingerLinkHalf, S::kFingerMass)));
    f.Add("joint").Set("name", "panda_finger_joint_" + tag).Set("type", "slide")
        .Set("axis", {0, sy, 0}).Set("limited", "true").Set("range", {0, S::kFingerTravel})
        .Set("armature", S::kFingerArmature)
        // stiff limits: the closed target lies past the travel, and a soft limit would
        // let the pads sink into each other
        .Set("solreflimit", {0.005, 1.0}).Set("solimplimit", {0.95, 0.99, 0.001});
    auto& link_geom = f.Add("geom");
    link_geom.Set("name", "finger_link_" + tag).Set("type", "box").Set("size", kFingerLinkHalf)
        .Set("pos", link_c).Set("material", "panda_white");
    RobotGeom(link_geom);
    auto& pad = f.Add("geom");
    pad.Set("name", "pad_" + tag).Set("type", "box").Set("size", kPadHalf)
        .Set("pos", {0, sy * kPadHalf.y(), kPadCentreZ}).Set("material", "panda_pad");
    RobotGeom(pad);
    // stiff, high-friction pad contacts that take precedence over what they touch
    pad.Set("condim", 4).Set("friction", {S::kPadFriction, 0.01, 0.0001}).Set("priority", 2)
        .Set("solref", {kPadTimeConst, 1.0}).Set("solimp", {0.95, 0.99, 0.001});
    const double kp = S::kFingerKp, kv = S::kFingerKv;
    actuator.Add("general").Set("name", "panda_finger_act_" + tag)
        .Set("joint", "panda_finger_joint_" + tag).Set("gaintype", "fixed")
        .Set("biastype", "affine").Set("gainprm", {kp}).Set("biasprm", {0, -kp, -kv})
        .Set("ctrllimited", "true").Set("ctrlrange", {S::kFingerClosedTarget, S::kFingerOpenTarget})
        .Set("forcelimited", "true")
        .Set("forcerange", {-S::kFingerForceLimit, S::kFingerForceLimit});
  }
}

PandaArm::PandaArm(const sim::Model& model) {
  const mjModel* m = model.get();
  for (int i = 0; i < kArmDof; ++i) {
    qpos_adr_[i] = model.JointQposAdr(ArmJointName(i));
    dof_adr_[i] = model.JointDofAdr(ArmJointName(i));
    act_[i] = model.ActuatorId("panda_act" + std::to_string(i + 1));
    comp_joints_.push_back(model.JointId(ArmJointName(i)));
  }
  for (int s = 0; s < 2; ++s) {
    const std::string tag = s == 0 ? "l" : "r";
    finger_qpos_[s] = model.JointQposAdr("panda_finger_joint_" + tag);
    finger_dof_[s] = model.JointDofAdr("panda_finger_joint_" + tag);
    finger_act_[s] = model.ActuatorId("panda_finger_act_" + tag);
    pad_geom_[s] = model.GeomId("pad_" + tag);
    comp_joints_.push_back(model.JointId("panda_finger_joint_" + tag));
  }
  root_body_ = model.BodyId("panda_link0");
  hand_body_ = model.BodyId("panda_hand");
  tcp_site_ = model.SiteId("tcp");
  APPL_DEMAND(m->body_rootid[hand_body_] == root_body_, "panda_hand is not under panda_link0");
}

void PandaArm::SetConfiguration(mjData* d, const JointVector& q, double finger) const {
  for (int i = 0; i < kArmDof; ++i) {
    d->qpos[qpos_adr_[i]] = q[i];
    d->qvel[dof_adr_[i]] = 0.0;
    d->ctrl[act_[i]] = q[i];
  }
  for (int s = 0; s < 2; ++s) {
    d->qpos[finger_qpos_[s]] = finger;
    d->qvel[finger_dof_[s]] = 0.0;
    d->ctrl[finger_act_[s]] = finger;
  }
}

void PandaArm::SetCommand(mjData* d, const JointVector& q_target, double gripper) const {
  APPL_CHECK(std::isfinite(gripper) && gripper >= -1.0 && gripper <= 1.0,
             "gripper command: expected a value in [-1, 1] (+1 closes, -1 opens), got ", gripper);
  for (int i = 0; i < kArmDof; ++i) {
    APPL_CHECK(std::isfinite(q_target[i]), "joint target ", i + 1,
               ": expected a finite value, got ", q_target[i]);
    d->ctrl[act_[i]] = std::clamp(q_target[i], S::kQMin[i], S::kQMax[i]);
  }
  const double f = S::FingerTarget(gripper);
  for (int s = 0; s < 2; ++s) d->ctrl[finger_act_[s]] = f;
}

void PandaArm::CompensateGravity(const mjModel* m, mjData* d) const {
  const Eigen::Map<const Eigen::Vector3d> g(m->opt.gravity);
  for (int j : comp_joints_) {
    const int body = m->jnt_bodyid[j];
    const Eigen::Vector3d weight = m->body_subtreemass[body] * g;
    const Eigen::Map<const Eigen::Vector3d> axis(d->xaxis + 3 * j), anchor(d->xanchor + 3 * j),
        com(d->subtree_com + 3 * body);
    // generalized gravity force of the subtree on this dof; apply its opposite
    const double f = m->jnt_type[j] == mjJNT_HINGE ? axis.dot((com - anchor).cross(weight))
                                                   : axis.dot(weight);
    d->qfrc_applied[m->jnt_dofadr[j]] = -f;
  }
}

void PandaArm::Substep(const mjModel* m, mjData* d) const {
  mj_step1(m, d);
  CompensateGravity(m, d);
  mj_step2(m, d);
}

void PandaArm::ControlStep(const mjModel* m, mjData* d, const JointVector& q_target,
                           double gripper) const {
  SetCommand(d, q_target, gripper);
  for (int i = 0; i < S::kSubsteps; ++i) Substep(m, d);
  Refresh(m, d);
}

void PandaArm::Refresh(const mjModel* m, mjData* d) {
  mj_kinematics(m, d);
  mj_comPos(m, d);
  mj_collision(m, d);
}

JointVector PandaArm::JointPos(const mjData* d) const {
  JointVector q;
  for (int i = 0; i < kArmDof; ++i) q[i] = d->qpos[qpos_adr_[i]];
  return q;
}

JointVector PandaArm::JointVel(const mjData* d) const {
  JointVector v;
  for (int i = 0; i < kArmDof; ++i) v[i] = d->qvel[dof_adr_[i]];
  return v;
}

JointVector PandaArm::JointTarget(const mjData* d) const {
  JointVector q;
  for (int i = 0; i < kArmDof; ++i) q[i] = d->ctrl[act_[i]];
  return q;
}

double PandaArm::GripperCommand(const mjData* d) const {
  const double f = d->ctrl[finger_act_[0]];
  return -1.0 + 2.0 * (f - S::kFingerOpenTarget) / (S::kFingerClosedTarget - S::kFingerOpenTarget);
}

std::array<double, 2> PandaArm::FingerPos(const mjData* d) const {
  return {d->qpos[finger_qpos_[0]], d->qpos[finger_qpos_[1]]};
}

double PandaArm::GripperWidth(const mjData* d) const {
  return d->qpos[finger_qpos_[0]] + d->qpos[finger_qpos_[1]];
}

Eigen::Vector3d PandaArm::TcpPos(const mjData* d) const {
  return Eigen::Map<const Eigen::Vector3d>(d->site_xpos + 3 * tcp_site_);
}

Eigen::Matrix3d PandaArm::TcpRot(const mjData* d) const {
  // site_xmat is row-major
  using RowMajor3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  return Eigen::Map<const RowMajor3>(d->site_xmat + 9 * tcp_site_);
}

Eigen::Vector4d PandaArm::TcpQuat(const mjData* d) const {
  Eigen::Vector4d q;
  mju_mat2Quat(q.data(), d->site_xmat + 9 * tcp_site_);
  return q;
}

bool PandaArm::PadTouchesBody(const mjModel* m, const mjData* d, int body, bool left) const {
  const int pad = pad_geom_[left ? 0 : 1];
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    if ((c.geom1 == pad && m->geom_bodyid[c.geom2] == body) ||
        (c.geom2 == pad && m->geom_bodyid[c.geom1] == body))
      return true;
  }
  return false;
}

bool PandaArm::BothPadsTouchBody(const mjModel* m, const mjData* d, int body) const {
  return PadTouchesBody(m, d, body, true) && PadTouchesBody(m, d, body, false);
}

bool PandaArm::BothPadsTouchGeom(const mjData* d, int geom) const {
  bool touch[2] = {false, false};
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    for (int s = 0; s < 2; ++s) {
      const int pad = pad_geom_[s];
      if ((c.geom1 == pad && c.geom2 == geom) || (c.geom2 == pad && c.geom1 == geom)) {
        touch[s] = true;
      }
    }
  }
  return touch[0] && touch[1];
}

bool PandaArm::RobotTouchesBody(const mjModel* m, const mjData* d, int body) const {
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const int b1 = m->geom_bodyid[c.geom1], b2 = m->geom_bodyid[c.geom2];
    if ((b1 == body && IsRobotBody(m, b2)) || (b2 == body && IsRobotBody(m, b1))) return true;
  }
  return false;
}

bool PandaArm::IsRobotBody(const mjModel* m, int body) const {
  return m->body_rootid[body] == root_body_;
}

}  // namespace appl::tasks::panda
