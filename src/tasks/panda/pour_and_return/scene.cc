// pour-and-return: the spec (MakeInfo), the scene and the per-scene binding.
#include <algorithm>
#include <memory>
#include <string>

#include "appl/core/error.h"
#include "pour_and_return.h"

namespace appl::tasks::panda::pour_and_return {
namespace {

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMGripperWidth, kMContainerLift, kMContainerElevation, kMContainerTilt, kMRegionDist,
  kMBowlDist, kMTcpContainerDist, kMInBowl, kMInContainer, kMSpilled, kNumMetrics
};
enum PredicateIdx {
  kPGrasped, kPLifted, kPUpright, kPOverBowl, kPOverRegion, kPInRegion, kPBowlGe10,
  kPInContainer, kPEmpty, kPSuccess, kNumPredicates
};

constexpr double kLiftedElevation = 0.03;    // container_lifted: centre this far above rest
constexpr double kOverBowlElevation = 0.06;  // container_over_bowl: bottom 2 cm above the rim
constexpr double kRestElevation = 0.005;     // container_in_region: resting (centre within)
constexpr double kUprightTilt = 10.0 * M_PI / 180.0;

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "A cup holding 12 small spheres stands on its start mark to the robot's right, a bowl "
      "stands in front of the robot and a green return region is marked on the table to its "
      "left.  Grasp and lift the cup, pour the spheres into the bowl by tilting the cup about a "
      "horizontal axis, bring it back upright and stand it in the return region.";
  info.success_rule =
      "particles_in_bowl_ge_10 (at least 10 of the 12 particles inside the bowl) and "
      "container_in_region (resting in the return region, released) and container_upright";
  std::vector<FieldSpec> fields = {
      {"container_pos", 3, FieldKind::kPoint, "world", "m", "cup centre (geometric, 5.5 cm above its bottom)"},
      {"container_quat", 4, FieldKind::kQuat, "world", "1",
       "cup orientation (w, x, y, z); its z axis runs from the bottom to the mouth"},
  };
  for (int i = 0; i < kNumParticles; ++i)
    fields.push_back({std::string(kParticleNames[i]) + "_pos", 3, FieldKind::kPoint, "world", "m",
                      "centre of particle " + std::to_string(i)});
  fields.push_back({"bowl_pos", 3, FieldKind::kPoint, "world", "m",
                    "centre of the bowl's floor top: the particles' goal"});
  fields.push_back({"region_pos", 3, FieldKind::kPoint, "world", "m",
                    "centre of the return region on the table: the cup's goal"});
  fields.push_back({"particles_in_bowl", 1, FieldKind::kScalar, "", "1",
                    "number of particles inside the bowl"});
  fields.push_back({"particles_in_container", 1, FieldKind::kScalar, "", "1",
                    "number of particles inside the cup"});
  info.schema = LongHorizonSchema(kName, std::move(fields));
  info.metrics = {
      {"gripper_width", "m", "distance between the finger pads"},
      {"container_lift", "m", "cup centre height above its height at the episode start"},
      {"container_elevation", "m",
       "cup centre height above its height when standing on the table (0.055 m)"},
      {"container_tilt", "rad", "angle between the cup's axis and world z"},
      {"container_region_dist", "m",
       "horizontal distance of the cup centre from the return region centre"},
      {"container_bowl_dist", "m", "horizontal distance of the cup centre from the bowl centre"},
      {"tcp_container_dist", "m", "distance of the TCP from the cup's grasp point"},
      {"particles_in_bowl", "1", "particles whose centre lies inside the bowl"},
      {"particles_in_container", "1", "particles whose centre lies inside the cup"},
      {"particles_spilled", "1", "particles neither in the bowl nor in the cup"},
  };
  info.predicates = {
      {"container_grasped", "both finger pads touch the cup"},
      {"container_lifted", "container_grasped and the cup centre at least 0.03 m above its resting height"},
      {"container_upright", "the cup's axis within 10 degrees of world z"},
      {"container_over_bowl",
       "container_grasped, the cup centre horizontally inside the bowl's interior (0.07 m per "
       "axis) and the cup bottom at least 0.02 m above the bowl rim (centre 0.06 m above rest)"},
      {"container_over_region",
       "container_grasped, the cup centre within 0.025 m per axis of the return region centre "
       "and at least 0.01 m above its resting height"},
      {"container_in_region",
       "the cup centre within 0.025 m per axis of the return region centre, the cup resting on "
       "the table (centre within 0.005 m of its resting height) and no robot part touching it"},
      {"particles_in_bowl_ge_10", "at least 10 of the 12 particles inside the bowl"},
      {"particles_in_container", "all 12 particles inside the cup"},
      {"container_empty", "no particle inside the cup"},
      {"success", "particles_in_bowl_ge_10 and container_in_region and container_upright"},
  };
  info.layout_vars = {
      {"container_dx", "m", "cup start offset along world x from its start mark", kOffsetHalfWidth,
       "container"},
      {"container_dy", "m", "cup start offset along world y from its start mark", kOffsetHalfWidth,
       "container"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

// Geometry read from the simulator, shared by the binding and the planner.
struct CupState {
  Eigen::Vector3d pos;
  Eigen::Matrix3d rot;
  int in_bowl = 0, in_cup = 0;
  double tilt = 0;
};

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : arm_(model), m_(model.get()), cup_(model.BodyId("container")) {
    for (int i = 0; i < kNumParticles; ++i) particles_[i] = model.BodyId(kParticleNames[i]);
  }

  void ResetEpisode(const mjData* d) override { cup_z0_ = BodyPos(d, cup_).z(); }

  CupState Read(const mjData* d) const {
    CupState s;
    s.pos = BodyPos(d, cup_);
    s.rot = BodyRot(d, cup_);
    s.tilt = std::acos(std::clamp(s.rot(2, 2), -1.0, 1.0));
    for (int i = 0; i < kNumParticles; ++i) {
      const Eigen::Vector3d p = BodyPos(d, particles_[i]);
      s.in_bowl += InBowl(p);
      s.in_cup += InCup(s.rot.transpose() * (p - s.pos));
    }
    return s;
  }

  void Observe(const mjData* d, double* o) const override {
    const CupState s = Read(d);
    Put(o, s.pos);
    Put(o + 3, BodyQuat(d, cup_));
    for (int i = 0; i < kNumParticles; ++i) Put(o + 7 + 3 * i, BodyPos(d, particles_[i]));
    double* g = o + 7 + 3 * kNumParticles;
    Put(g, Eigen::Vector3d(kBowlCentre + Eigen::Vector3d(0, 0, kBowlFloorTop)));
    Put(g + 3, kRegionCentre);
    g[6] = s.in_bowl;
    g[7] = s.in_cup;
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const CupState s = Read(d);
    const Eigen::Vector3d tcp = arm_.TcpPos(d);
    const double elevation = s.pos.z() - kCupHalfZ;
    const Eigen::Vector3d to_region = s.pos - kRegionCentre;
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMContainerLift] = s.pos.z() - cup_z0_;
    metrics[kMContainerElevation] = elevation;
    metrics[kMContainerTilt] = s.tilt;
    metrics[kMRegionDist] = to_region.head<2>().norm();
    metrics[kMBowlDist] = (s.pos - kBowlCentre).head<2>().norm();
    metrics[kMTcpContainerDist] = (tcp - (s.pos + s.rot * kGraspInCup)).norm();
    metrics[kMInBowl] = s.in_bowl;
    metrics[kMInContainer] = s.in_cup;
    metrics[kMSpilled] = kNumParticles - s.in_bowl - s.in_cup;

    const bool grasped = arm_.BothPadsTouchBody(m_, d, cup_);
    const bool near_region =
        std::abs(to_region.x()) <= kRegionTol && std::abs(to_region.y()) <= kRegionTol;
    const Eigen::Vector3d to_bowl = s.pos - kBowlCentre;
    pred[kPGrasped] = grasped;
    pred[kPLifted] = grasped && elevation >= kLiftedElevation;
    pred[kPUpright] = s.tilt <= kUprightTilt;
    pred[kPOverBowl] = grasped && std::abs(to_bowl.x()) <= kBowlInner &&
                       std::abs(to_bowl.y()) <= kBowlInner && elevation >= kOverBowlElevation;
    pred[kPOverRegion] = grasped && near_region && elevation >= 0.01;
    pred[kPInRegion] = near_region && std::abs(elevation) <= kRestElevation &&
                       !arm_.RobotTouchesBody(m_, d, cup_);
    pred[kPBowlGe10] = s.in_bowl >= kBowlGoalCount;
    pred[kPInContainer] = s.in_cup == kNumParticles;
    pred[kPEmpty] = s.in_cup == 0;
    pred[kPSuccess] = pred[kPBowlGe10] && pred[kPInRegion] && pred[kPUpright];
    return pred[kPSuccess] != 0;
  }

 private:
  PandaArm arm_;
  const mjModel* m_;
  int cup_;
  std::array<int, kNumParticles> particles_{};
  double cup_z0_ = 0;
};

std::string BuildScene(const PandaLayout& layout) {
  PandaSceneBuilder s("appl-pour-and-return");
  // 12 free particles make 72 of the model's 87 dofs, and each contact touches at most
  // two bodies: the sparse constraint Jacobian is about twice as fast as the dense one.
  s.root().Child("option").Set("jacobian", "sparse");
  // Marks: visual only, so the cup stands on the table plane.
  AddMark(s, "start_mark", kStartMark, kStartMarkHalf, "yellow");
  AddMark(s, "region", kRegionCentre, kRegionHalf, "pad_green");

  // Bowl: static boxes standing on the table (floor between the walls).
  auto& bowl = s.worldbody().Add("body");
  bowl.Set("name", "bowl").Set("pos", kBowlCentre);
  const double fz = (kBowlFloorTop + kBowlBase) / 2, fh = (kBowlFloorTop - kBowlBase) / 2;
  AddBox(bowl, "bowl_floor", {0, 0, fz}, {kBowlInner, kBowlInner, fh}, "white");
  const double wc = kBowlInner + kBowlWall / 2, wz = (kBowlWallTop + kBowlBase) / 2,
               wh = (kBowlWallTop - kBowlBase) / 2;
  AddBox(bowl, "bowl_wall_px", {wc, 0, wz}, {kBowlWall / 2, kBowlInner + kBowlWall, wh}, "white");
  AddBox(bowl, "bowl_wall_nx", {-wc, 0, wz}, {kBowlWall / 2, kBowlInner + kBowlWall, wh}, "white");
  AddBox(bowl, "bowl_wall_py", {0, wc, wz}, {kBowlInner, kBowlWall / 2, wh}, "white");
  AddBox(bowl, "bowl_wall_ny", {0, -wc, wz}, {kBowlInner, kBowlWall / 2, wh}, "white");

  // Cup: a free body of five boxes (floor and walls), origin at its geometric centre.
  const Eigen::Vector3d cup = ContainerStart(layout);
  auto& c = s.worldbody().Add("body");
  c.Set("name", "container").Set("pos", cup);
  c.Add("freejoint").Set("name", "container_free");
  AddBox(c, "container_floor", {0, 0, -kCupHalfZ + kCupFloor / 2}, {kCupHalf, kCupHalf, kCupFloor / 2},
      "blue").Set("mass", kCupFloorMass);
  const double wall_z = (kCupFloorTop + kCupHalfZ) / 2, wall_h = (kCupHalfZ - kCupFloorTop) / 2;
  const double wy = kCupHalf - kCupWall / 2;
  AddBox(c, "container_wall_py", {0, wy, wall_z}, {kCupHalf, kCupWall / 2, wall_h}, "blue")
      .Set("mass", kCupWallMass);
  AddBox(c, "container_wall_ny", {0, -wy, wall_z}, {kCupHalf, kCupWall / 2, wall_h}, "blue")
      .Set("mass", kCupWallMass);
  AddBox(c, "container_wall_px", {wy, 0, wall_z}, {kCupWall / 2, kCupInner, wall_h}, "blue")
      .Set("mass", kCupWallMass);
  AddBox(c, "container_wall_nx", {-wy, 0, wall_z}, {kCupWall / 2, kCupInner, wall_h}, "blue")
      .Set("mass", kCupWallMass);

  // Particles: free spheres.  Sphere-box and sphere-sphere contacts only; see the doc for
  // why these sizes, masses and contact settings neither tunnel nor jitter.
  for (int i = 0; i < kNumParticles; ++i) {
    auto& b = s.worldbody().Add("body");
    b.Set("name", kParticleNames[i]).Set("pos", ParticleStart(cup, i));
    auto& fj = b.Add("joint").Set("type", "free").Set("name", std::string(kParticleNames[i]) + "_free");
    fj.Set("damping", kParticleDamping);
    b.Add("geom").Set("name", std::string(kParticleNames[i]) + "_geom").Set("type", "sphere")
        .Set("size", {kParticleRadius}).Set("mass", kParticleMass).Set("material", "red")
        .Set("condim", 3).Set("friction", {kParticleFriction, 0.005, 0.0001}).Set("priority", 1)
        .Set("solref", {kParticleTimeConst, 1.0}).Set("solimp", {0.95, 0.99, 0.001});
  }
  return s.ToString();
}

}  // namespace

TaskParts Parts() {
  return {MakeInfo(), &BuildScene, &BindInstance<Instance>, &MakePlanner, &TaskLevelCases, &CompositionCases};
}

}  // namespace appl::tasks::panda::pour_and_return
