#include "appl/tasks/gripper.h"

#include <algorithm>

namespace appl::tasks {
namespace {
using G = GripperSpec;
}  // namespace

void AddGripper(sim::XmlElement& worldbody, sim::XmlElement& equality,
                sim::XmlElement& actuator) {
  const Eigen::Vector3d home = G::kHome;
  worldbody.Add("body").Set("name", "mocap").Set("mocap", "true").Set("pos", home);

  auto& hand = worldbody.Add("body");
  hand.Set("name", "hand").Set("pos", home);
  for (const char* axis : {"x", "y", "z"}) {
    auto& j = hand.Add("joint");
    j.Set("name", std::string("hand_") + axis).Set("type", "slide").Set("damping", 2.0);
    j.Set("axis", axis[0] == 'x' ? "1 0 0" : axis[0] == 'y' ? "0 1 0" : "0 0 1");
  }
  hand.Add("inertial").Set("pos", {0, 0, 0}).Set("mass", 1.0).Set("diaginertia",
                                                                   {2e-3, 2e-3, 2e-3});
  // Palm (collides) and a wrist stub (visual only).
  hand.Add("geom").Set("name", "palm").Set("type", "box").Set("size", {0.035, 0.062, 0.012})
      .Set("material", "gripper").Set("mass", 0.0);
  hand.Add("geom").Set("name", "wrist").Set("type", "cylinder").Set("size", {0.022, 0.05})
      .Set("pos", {0, 0, 0.062}).Set("material", "gripper_dark").Set("contype", 0)
      .Set("conaffinity", 0).Set("mass", 0.0);
  hand.Add("site").Set("name", "tcp").Set("pos", {0, 0, G::kTcpOffsetZ}).Set("size", {0.004})
      .Set("rgba", {1, 1, 0, 0});

  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;  // left finger at +y
    const std::string tag = left ? "l" : "r";
    auto& f = hand.Add("body");
    f.Set("name", "finger_" + tag).Set("pos", {0, left ? G::kPadOpenY : -G::kPadOpenY, 0});
    f.Add("joint").Set("name", "finger_" + tag + "_joint").Set("type", "slide")
        .Set("axis", {0, left ? -1.0 : 1.0, 0}).Set("limited", "true")
        .Set("range", {0, G::kFingerTravel}).Set("damping", 100.0).Set("armature", 0.01)
        // A stiff limit: with the default softness the squeeze drives a closed finger
        // ~7 mm past its range and the pads collide.
        .Set("solreflimit", {0.005, 1.0}).Set("solimplimit", {0.95, 0.99, 0.001});
    f.Add("geom").Set("name", "pad_" + tag).Set("type", "box").Set("size", {0.012, 0.006, 0.022})
        .Set("pos", {0, 0, -0.037}).Set("mass", 0.05).Set("material", "pad")
        .Set("condim", 4).Set("friction", {1.5, 0.02, 0.0002})
        // Stiff contacts that take precedence over the touched geom's (priority): with
        // MuJoCo's default softness the 25 N squeeze sinks a pad millimetres into what it
        // holds (the aperture then under-reads the object's width and light objects creep
        // in the grasp), and a hard pull can drive a pad through a thin handle.
        .Set("priority", 2).Set("solref", {0.01, 1.0}).Set("solimp", {0.95, 0.99, 0.001});
    // A thin link up to the palm, visual only.
    f.Add("geom").Set("type", "box").Set("size", {0.006, 0.004, 0.008}).Set("pos", {0, 0, -0.012})
        .Set("material", "gripper_dark").Set("contype", 0).Set("conaffinity", 0).Set("mass", 0.0);
    actuator.Add("position").Set("name", "finger_" + tag + "_act")
        .Set("joint", "finger_" + tag + "_joint").Set("kp", 400.0).Set("ctrllimited", "true")
        .Set("ctrlrange", {-1, 1}).Set("forcelimited", "true")
        .Set("forcerange", {-G::kGripForce, G::kGripForce});
  }
  equality.Add("connect").Set("name", "hand_to_mocap").Set("body1", "hand").Set("body2", "mocap")
      .Set("anchor", {0, 0, 0}).Set("solref", {0.02, 1});
}

GripperBinding::GripperBinding(const sim::Model& model)
    : hand_body_(model.BodyId("hand")),
      mocap_(model.MocapId("mocap")),
      tcp_site_(model.SiteId("tcp")),
      pad_l_(model.GeomId("pad_l")),
      pad_r_(model.GeomId("pad_r")),
      finger_l_body_(model.BodyId("finger_l")),
      finger_r_body_(model.BodyId("finger_r")),
      act_l_(model.ActuatorId("finger_l_act")),
      act_r_(model.ActuatorId("finger_r_act")),
      dof_z_(model.JointDofAdr("hand_z")) {
  const mjModel* m = model.get();
  // Mass carried by the hand's z slide: the hand and both fingers.
  comp_force_ = (m->body_subtreemass[hand_body_]) * -m->opt.gravity[2];
}

void GripperBinding::Reset(const mjModel* m, mjData* d) const {
  for (int i = 0; i < 3; ++i) d->mocap_pos[3 * mocap_ + i] = G::kHome[i];
  d->qfrc_applied[dof_z_] = comp_force_;
  d->ctrl[act_l_] = -1.0;
  d->ctrl[act_r_] = -1.0;
}

void GripperBinding::Apply(const mjModel* m, mjData* d, const Action& action) const {
  for (int i = 0; i < 3; ++i) {
    const double a = std::clamp(action[i], -1.0, 1.0);
    const double hand = d->xpos[3 * hand_body_ + i];
    double& p = d->mocap_pos[3 * mocap_ + i];
    p = std::clamp(p + a * G::kStepScale, G::kLow[i], G::kHigh[i]);
    // A blocked hand must not wind the target up without bound (the coupling would then
    // push with hundreds of newtons); free motion trails by at most ~2.6 cm per axis.
    p = std::clamp(p, hand - G::kMaxLead, hand + G::kMaxLead);
  }
  const double g = std::clamp(action[3], -1.0, 1.0);
  d->ctrl[act_l_] = g;
  d->ctrl[act_r_] = g;
}

Eigen::Vector3d GripperBinding::Tcp(const mjData* d) const {
  return Eigen::Map<const Eigen::Vector3d>(d->site_xpos + 3 * tcp_site_);
}

double GripperBinding::Aperture(const mjData* d) const {
  const double dist = (Eigen::Map<const Eigen::Vector3d>(d->geom_xpos + 3 * pad_l_) -
                       Eigen::Map<const Eigen::Vector3d>(d->geom_xpos + 3 * pad_r_))
                          .norm();
  return std::clamp(dist / G::kApertureScale, 0.0, 1.0);
}

Eigen::Vector3d GripperBinding::Target(const mjData* d) const {
  return Eigen::Map<const Eigen::Vector3d>(d->mocap_pos + 3 * mocap_);
}

bool GripperBinding::PadTouches(const mjData* d, int geom, bool left) const {
  const int pad = left ? pad_l_ : pad_r_;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    if ((c.geom1 == pad && c.geom2 == geom) || (c.geom2 == pad && c.geom1 == geom)) return true;
  }
  return false;
}

bool GripperBinding::BothPadsTouchBody(const mjModel* m, const mjData* d, int body) const {
  bool l = false, r = false;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const int b1 = m->geom_bodyid[c.geom1], b2 = m->geom_bodyid[c.geom2];
    if ((c.geom1 == pad_l_ && b2 == body) || (c.geom2 == pad_l_ && b1 == body)) l = true;
    if ((c.geom1 == pad_r_ && b2 == body) || (c.geom2 == pad_r_ && b1 == body)) r = true;
  }
  return l && r;
}

bool GripperBinding::AnyFingerTouchesBody(const mjModel* m, const mjData* d, int body) const {
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const int b1 = m->geom_bodyid[c.geom1], b2 = m->geom_bodyid[c.geom2];
    const bool f1 = b1 == finger_l_body_ || b1 == finger_r_body_ || b1 == hand_body_;
    const bool f2 = b2 == finger_l_body_ || b2 == finger_r_body_ || b2 == hand_body_;
    if ((f1 && b2 == body) || (f2 && b1 == body)) return true;
  }
  return false;
}

}  // namespace appl::tasks
