// covered-peg-assembly: the scripted planner.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "../goal_reader.h"
#include "../planner_base.h"
#include "covered_peg_assembly.h"

namespace appl::tasks::panda::covered_peg_assembly {
namespace {

// The predicates along the demonstrated sequence: the goals the planner reaches.
const char* const kReachable[] = {"handle_grasped", "cover_open",  "peg_grasped",  "peg_in_hand",
                                  "peg_upright",    "peg_staged",  "peg_inserted", "success"};

enum class Phase {
  kAboveHandle, kDownHandle, kGripHandle, kArc, kReleaseHandle, kUpFromHandle,  // lid
  kAbovePeg, kDownPeg, kGripPeg, kLiftPeg,                                      // retrieve
  kToStation, kReorient, kAboveHole, kDownStage,                                // stage
  kAlign, kInsert, kReleasePeg, kRetreat,                                       // insert
  kDone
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
class Planner : public PhasePlanner<PoseCarrot, Phase> {
 public:
  explicit Planner(std::vector<std::string> goal)
      : PhasePlanner(std::move(goal), {AtGoal::kHoldStill, PhaseEnd::kNext, kRotSpeed}) {}

 private:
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
  PhaseEnd Tick(const PandaEnv& env, const Eigen::Vector3d& tcp) override {
    switch (step_) {
      case Phase::kGripHandle: case Phase::kReleaseHandle: case Phase::kGripPeg:
      case Phase::kReleasePeg:
        return Gripper();
      case Phase::kArc: {
        const double angle = env.Metric("cover_angle");
        arc_ = std::min({arc_ + kArcSpeed * PandaSpec::kControlDt, angle + kArcLead, kArcEnd});
        carrot_.Reset(HandleAt(arc_) + grip_offset_, carrot_.rot());
        return angle >= kArcEnd - 0.02 ? PhaseEnd::kNext : PhaseEnd::kRunning;
      }
      case Phase::kAlign: {
        const Eigen::Vector3d e = kHolePos - Peg(env).lower_end;
        target_.pos.head<2>() += kAlignGain * e.head<2>();
        carrot_.Advance(target_.pos, target_.orient, kSlowSpeed, kRotSpeed);
        return (e.head<2>().norm() < kAlignTol && phase_steps_ >= 6) || phase_steps_ >= 40
                   ? PhaseEnd::kNext
                   : PhaseEnd::kRunning;
      }
      case Phase::kDone:
        return PhaseEnd::kWaiting;
      default:
        return Move(tcp);
    }
  }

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
  Phase Choose(const PandaEnv& env) const {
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

  // A sub-task: from the chosen phase to the last of its sub-task (after which the next is
  // chosen from the state), or to kDone.
  void Decide(const PandaEnv& env) override {
    for (Phase p = Choose(env);; p = static_cast<Phase>(static_cast<int>(p) + 1)) {
      Plan(p);
      if (p == Phase::kUpFromHandle || p == Phase::kLiftPeg || p == Phase::kDownStage ||
          p == Phase::kDone)
        break;
    }
  }

  void Enter(const PandaEnv& env) override {
    const Eigen::Vector3d handle = env.FieldVec3("handle_pos");
    const Eigen::Vector3d hole_top = HoleTop();
    switch (step_) {
      case Phase::kAboveHandle:
        gripper_ = -1;
        Go(handle + Eigen::Vector3d(0, 0, kAboveDz), TcpDown(0.0), kFastSpeed, kFreeTol);
        break;
      case Phase::kDownHandle: Go(handle, target_.orient, kSlowSpeed, kFineTol); break;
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
        target_.pos = carrot_.pos();
        target_.orient = UprightTcpRot(env);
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

  Eigen::Vector3d grip_offset_ = Eigen::Vector3d::Zero();
  double arc_ = 0;
};

}  // namespace

std::unique_ptr<PandaController> MakePlanner(const LongHorizonInfo& info, const std::vector<std::string>& goal) {
  const GoalReader r(info, goal);
  std::string sequence;
  for (const char* p : kReachable) sequence += (sequence.empty() ? "" : ", ") + std::string(p);
  for (const auto& g : goal) {
    bool ok = false;
    for (const char* p : kReachable) ok = ok || g == p;
    r.Require(ok, "goal predicate '", g, "' is not reached along the demonstrated sequence (", sequence, ")");
  }
  return std::make_unique<Planner>(goal);
}

}  // namespace appl::tasks::panda::covered_peg_assembly
