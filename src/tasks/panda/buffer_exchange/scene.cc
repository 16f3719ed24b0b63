// buffer-exchange: the spec (MakeInfo), the scene and the per-scene binding.
#include <initializer_list>
#include <memory>
#include <string>

#include "appl/core/error.h"
#include "buffer_exchange.h"

namespace appl::tasks::panda::buffer_exchange {
namespace {

// metric and predicate order (must match MakeInfo)
enum MetricIdx {
  kMGripperWidth, kMRedLift, kMBlueLift, kMRedBlueRegionDist, kMBlueRedRegionDist,
  kMRedBufferDist, kMBlueBufferDist, kMRedStartDist, kMBlueStartDist, kMTcpRedDist,
  kMTcpBlueDist, kNumMetrics
};
enum PredicateIdx {
  kPRedGrasped, kPBlueGrasped, kPRedHeld, kPBlueHeld, kPRedInRedRegion, kPRedInBlueRegion,
  kPRedInBuffer, kPBlueInRedRegion, kPBlueInBlueRegion, kPBlueInBuffer, kPRedRegionFree,
  kPBlueRegionFree, kPBufferFree, kPRedAtStart, kPBlueAtStart, kPRedPlacedFirst, kPSuccess,
  kNumPredicates
};

LongHorizonInfo MakeInfo() {
  LongHorizonInfo info;
  info.name = kName;
  info.summary =
      "Three marked square regions lie on the table: the red region on the robot's left "
      "holds the red block, the blue region on its right holds the blue block, and a free "
      "buffer region lies in front of the robot.  Swap the blocks through the buffer: move "
      "the red block to the buffer, the blue block into the red region, then the red block "
      "from the buffer into the blue region.";
  info.success_rule =
      "red_in_blue_region and blue_in_red_region: each block rests in the region where the "
      "other started, both released";
  info.schema = LongHorizonSchema(
      kName,
      {{"red_pos", 3, FieldKind::kPoint, "world", "m", "red block centre"},
       {"red_quat", 4, FieldKind::kQuat, "world", "1", "red block orientation (w, x, y, z)"},
       {"blue_pos", 3, FieldKind::kPoint, "world", "m", "blue block centre"},
       {"blue_quat", 4, FieldKind::kQuat, "world", "1", "blue block orientation (w, x, y, z)"},
       {"red_region_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the red region on the table (where the red block starts): the blue block's goal"},
       {"blue_region_pos", 3, FieldKind::kPoint, "world", "m",
        "centre of the blue region on the table (where the blue block starts): the red block's goal"},
       {"buffer_pos", 3, FieldKind::kPoint, "world", "m", "centre of the buffer region on the table"}});
  info.metrics = {
      {"gripper_width", "m", "distance between the finger pads"},
      {"red_lift", "m", "red block height above its height at the episode start"},
      {"blue_lift", "m", "blue block height above its height at the episode start"},
      {"red_blue_region_dist", "m",
       "horizontal distance of the red block centre from the blue region centre (its goal)"},
      {"blue_red_region_dist", "m",
       "horizontal distance of the blue block centre from the red region centre (its goal)"},
      {"red_buffer_dist", "m", "horizontal distance of the red block centre from the buffer centre"},
      {"blue_buffer_dist", "m", "horizontal distance of the blue block centre from the buffer centre"},
      {"red_start_dist", "m",
       "horizontal distance of the red block centre from its position at the episode start"},
      {"blue_start_dist", "m",
       "horizontal distance of the blue block centre from its position at the episode start"},
      {"tcp_red_dist", "m", "distance of the TCP from the red block centre"},
      {"tcp_blue_dist", "m", "distance of the TCP from the blue block centre"},
  };
  info.predicates = {
      {"red_grasped", "both finger pads touch the red block"},
      {"blue_grasped", "both finger pads touch the blue block"},
      {"red_held", "red_grasped and the red block's centre is above 0.05 m (lifted 3 cm off the table)"},
      {"blue_held", "blue_grasped and the blue block's centre is above 0.05 m"},
      {"red_in_red_region",
       "the red block's centre lies within 0.035 m per axis of the red region's centre, it rests "
       "on the table (centre height 0.01-0.03 m) and no robot geom touches it"},
      {"red_in_blue_region", "as red_in_red_region, in the blue region"},
      {"red_in_buffer", "as red_in_red_region, in the buffer"},
      {"blue_in_red_region", "as red_in_red_region, for the blue block in the red region"},
      {"blue_in_blue_region", "as blue_in_red_region, in the blue region"},
      {"blue_in_buffer", "as blue_in_red_region, in the buffer"},
      {"red_region_free",
       "no block's footprint overlaps the red region's 10 cm square (centre within 0.07 m per "
       "axis) while the block is below 0.06 m"},
      {"blue_region_free", "as red_region_free, for the blue region"},
      {"buffer_free", "as red_region_free, for the buffer"},
      {"red_at_start",
       "the red block's centre is within 0.01 m (horizontal) of its position at the episode "
       "start, it rests on the table and no robot geom touches it"},
      {"blue_at_start", "as red_at_start, for the blue block"},
      {"red_placed_first",
       "episode memory: red_in_blue_region has held at a step before blue_in_red_region first "
       "held (the red block was placed at its goal before the blue block); restarts false "
       "with every reset or restored state"},
      {"success", "red_in_blue_region and blue_in_red_region"},
  };
  info.layout_vars = {
      {"red_dx", "m", "red block offset along world x from the red region's centre", kOffsetHalfWidth, "red"},
      {"red_dy", "m", "red block offset along world y from the red region's centre", kOffsetHalfWidth, "red"},
      {"blue_dx", "m", "blue block offset along world x from the blue region's centre", kOffsetHalfWidth, "blue"},
      {"blue_dy", "m", "blue block offset along world y from the blue region's centre", kOffsetHalfWidth, "blue"},
  };
  APPL_DEMAND(info.metrics.size() == kNumMetrics && info.predicates.size() == kNumPredicates);
  return info;
}

class Instance : public LongHorizonInstance {
 public:
  explicit Instance(const sim::Model& model)
      : m_(model.get()),
        arm_(model),
        red_(model.BodyId("red")),
        blue_(model.BodyId("blue")),
        red_geom_(model.GeomId("red_geom")),
        blue_geom_(model.GeomId("blue_geom")) {}

  void ResetEpisode(const mjData* d) override {
    red_start_ = BodyPos(d, red_);
    blue_start_ = BodyPos(d, blue_);
    red_was_in_goal_ = blue_was_in_goal_ = red_first_ = false;
  }

  void Observe(const mjData* d, double* o) const override {
    Put(o, BodyPos(d, red_));
    Put(o + 3, BodyQuat(d, red_));
    Put(o + 7, BodyPos(d, blue_));
    Put(o + 10, BodyQuat(d, blue_));
    Put(o + 14, kRegionCentre[kRedRegion]);
    Put(o + 17, kRegionCentre[kBlueRegion]);
    Put(o + 20, kRegionCentre[kBuffer]);
  }

  bool Evaluate(const mjData* d, double* metrics, uint8_t* pred) override {
    const Eigen::Vector3d red = BodyPos(d, red_), blue = BodyPos(d, blue_), tcp = arm_.TcpPos(d);
    auto hdist = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return (a - b).head<2>().norm();
    };
    metrics[kMGripperWidth] = arm_.GripperWidth(d);
    metrics[kMRedLift] = red.z() - red_start_.z();
    metrics[kMBlueLift] = blue.z() - blue_start_.z();
    metrics[kMRedBlueRegionDist] = hdist(red, kRegionCentre[kBlueRegion]);
    metrics[kMBlueRedRegionDist] = hdist(blue, kRegionCentre[kRedRegion]);
    metrics[kMRedBufferDist] = hdist(red, kRegionCentre[kBuffer]);
    metrics[kMBlueBufferDist] = hdist(blue, kRegionCentre[kBuffer]);
    metrics[kMRedStartDist] = hdist(red, red_start_);
    metrics[kMBlueStartDist] = hdist(blue, blue_start_);
    metrics[kMTcpRedDist] = (tcp - red).norm();
    metrics[kMTcpBlueDist] = (tcp - blue).norm();

    const bool red_grasped = arm_.BothPadsTouchGeom(d, red_geom_);
    const bool blue_grasped = arm_.BothPadsTouchGeom(d, blue_geom_);
    const bool red_free = !arm_.RobotTouchesBody(m_, d, red_);
    const bool blue_free = !arm_.RobotTouchesBody(m_, d, blue_);
    pred[kPRedGrasped] = red_grasped;
    pred[kPBlueGrasped] = blue_grasped;
    pred[kPRedHeld] = red_grasped && red.z() > kHeldZ;
    pred[kPBlueHeld] = blue_grasped && blue.z() > kHeldZ;
    pred[kPRedInRedRegion] = InRegion(red, kRedRegion) && red_free;
    pred[kPRedInBlueRegion] = InRegion(red, kBlueRegion) && red_free;
    pred[kPRedInBuffer] = InRegion(red, kBuffer) && red_free;
    pred[kPBlueInRedRegion] = InRegion(blue, kRedRegion) && blue_free;
    pred[kPBlueInBlueRegion] = InRegion(blue, kBlueRegion) && blue_free;
    pred[kPBlueInBuffer] = InRegion(blue, kBuffer) && blue_free;
    pred[kPRedRegionFree] = !Occupies(red, kRedRegion) && !Occupies(blue, kRedRegion);
    pred[kPBlueRegionFree] = !Occupies(red, kBlueRegion) && !Occupies(blue, kBlueRegion);
    pred[kPBufferFree] = !Occupies(red, kBuffer) && !Occupies(blue, kBuffer);
    pred[kPRedAtStart] = hdist(red, red_start_) <= kAtStartTol && Resting(red) && red_free;
    pred[kPBlueAtStart] = hdist(blue, blue_start_) <= kAtStartTol && Resting(blue) && blue_free;
    // order memory: red reached its goal at a step when blue had never been in its goal
    const bool red_in_goal = pred[kPRedInBlueRegion], blue_in_goal = pred[kPBlueInRedRegion];
    if (red_in_goal && !blue_was_in_goal_ && !blue_in_goal) red_first_ = true;
    red_was_in_goal_ = red_was_in_goal_ || red_in_goal;
    blue_was_in_goal_ = blue_was_in_goal_ || blue_in_goal;
    pred[kPRedPlacedFirst] = red_first_;
    pred[kPSuccess] = red_in_goal && blue_in_goal;
    return pred[kPSuccess] != 0;
  }

 private:
  const mjModel* m_;
  PandaArm arm_;
  int red_, blue_, red_geom_, blue_geom_;
  Eigen::Vector3d red_start_ = Eigen::Vector3d::Zero(), blue_start_ = Eigen::Vector3d::Zero();
  bool red_was_in_goal_ = false, blue_was_in_goal_ = false, red_first_ = false;
};

std::string BuildScene(const PandaLayout& layout) {
  PandaSceneBuilder s("appl-buffer-exchange");
  auto mat = [&](const char* name, std::initializer_list<double> rgba) {
    s.asset().Add("material").Set("name", name).Set("rgba", rgba).Set("specular", 0.1)
        .Set("shininess", 0.1);
  };
  mat("region_red", {0.93, 0.62, 0.58, 1});
  mat("region_blue", {0.6, 0.7, 0.93, 1});
  mat("region_buffer", {0.92, 0.86, 0.5, 1});
  // Marked regions: visual only, so blocks rest on the table plane.
  const char* const names[kNumRegions] = {"red_region", "blue_region", "buffer"};
  const char* const mats[kNumRegions] = {"region_red", "region_blue", "region_buffer"};
  for (int r = 0; r < kNumRegions; ++r) AddMark(s, names[r], kRegionCentre[r], kRegionHalf, mats[r]);
  const Eigen::Vector3d half(kBlockHalf, kBlockHalf, kBlockHalf);
  s.AddBlock("red", RedStart(layout), 0.0, half, kBlockMass, "red");
  s.AddBlock("blue", BlueStart(layout), 0.0, half, kBlockMass, "blue");
  return s.ToString();
}

}  // namespace

TaskParts Parts() {
  return {MakeInfo(), &BuildScene, &BindInstance<Instance>, &MakePlanner, &TaskLevelCases, &CompositionCases};
}

}  // namespace appl::tasks::panda::buffer_exchange
