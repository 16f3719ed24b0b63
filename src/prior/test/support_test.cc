#include "appl/prior/support.h"

#include <gtest/gtest.h>

#include <cmath>

#include "appl/core/rng.h"
#include "appl/prior/describe.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::prior {
namespace {

using nlohmann::json;

const ObservationSchema& Drawer() { return tasks::FindSingleSkillTask("drawer-open").info().schema; }

Program Compile(const json& j) { return Program::Compile(j, Drawer(), tasks::SingleSkillActionSchema()); }

void Set(Trajectory& tr, int t, const std::string& field, const std::vector<double>& v) {
  const int off = Drawer().OffsetOf(field);
  for (size_t i = 0; i < v.size(); ++i) tr.obs[static_cast<size_t>(t) * Drawer().dim() + off + i] = v[i];
}

// Episodes in which the hand approaches a handle placed at x in [-0.05, 0.05] in a cabinet
// yawed by up to 10 degrees, acting with a proportional controller.
std::vector<Trajectory> Episodes(int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<Trajectory> out;
  const int D = Drawer().dim();
  for (int k = 0; k < n; ++k) {
    Trajectory tr;
    tr.length = 30;
    tr.obs.assign(static_cast<size_t>(tr.length) * D, 0.0);
    const double yaw = rng.Uniform(-0.17, 0.17);
    const double hx = rng.Uniform(-0.05, 0.05);
    double hand[3] = {rng.Uniform(-0.02, 0.02), 0.5, 0.2};
    for (int t = 0; t < tr.length; ++t) {
      Set(tr, t, "hand_pos", {hand[0], hand[1], hand[2]});
      Set(tr, t, "handle_pos", {hx, 0.75, 0.1});
      Set(tr, t, "cabinet_pos", {hx, 0.88, 0.0});
      Set(tr, t, "cabinet_yaw", {std::cos(yaw), std::sin(yaw)});
      Set(tr, t, "goal_pos", {hx, 0.6, 0.1});
      const double a[3] = {std::clamp(10 * (hx - hand[0]), -1.0, 1.0), std::clamp(10 * (0.75 - hand[1]), -1.0, 1.0),
                           std::clamp(10 * (0.1 - hand[2]), -1.0, 1.0)};
      for (int i = 0; i < 3; ++i) {
        tr.actions.push_back(a[i]);
        hand[i] += 0.01 * a[i];
      }
      tr.actions.push_back(-1);
    }
    out.push_back(tr);
  }
  return out;
}

json Program2(json action = json::object()) {
  json j = {{"id", "drawer-open.support"},
            {"task", "drawer-open"},
            {"summary", "relative position and absolute hand"},
            {"frames", {{"C", {{"type", "yaw"}, {"origin", "cabinet_pos"}, {"yaw", "cabinet_yaw"}}}}},
            {"inputs", {{{"name", "rel"}, {"expr", "handle_pos - hand_pos"}}, {{"name", "hand"}, {"expr", "hand_pos"}}}}};
  if (!action.empty()) j["action"] = action;
  return j;
}

TEST(SupportTest, TrainingStatesAreInsideAndFarStatesOutside) {
  const Program p = Compile(Program2());
  const auto data = Episodes(20, 1);
  const Support s = Support::Fit(p, data);
  EXPECT_EQ(s.n_states(), 600);
  EXPECT_EQ(s.n_entries(), 20);
  EXPECT_EQ(s.names()[0], "rel[0]");
  EXPECT_EQ(s.names()[5], "hand[2]");
  for (const auto& tr : data) {
    const Timeline tl = tr.timeline(Drawer().dim());
    for (int t = 0; t < tr.length; ++t) EXPECT_TRUE(s.CheckAt(p, tl, t, false).inside) << "t " << t;
    EXPECT_TRUE(s.CheckAt(p, tl, 0, true).inside);
  }
  // A handle 30 cm to the side: outside, and the worst component is rel[0] or hand-free.
  Trajectory far = data[0];
  for (int t = 0; t < far.length; ++t) Set(far, t, "handle_pos", {0.3, 0.75, 0.1});
  const Applicability a = s.CheckAt(p, far.timeline(Drawer().dim()), 0, false);
  EXPECT_FALSE(a.inside);
  EXPECT_FALSE(a.ranges_ok);
  EXPECT_EQ(a.worst_name, "rel[0]");
  EXPECT_LT(a.margin[a.worst], 0);
  EXPECT_EQ(a.outside, std::vector<std::string>{"rel[0]"});
  // A mid-episode state is inside the all-states support but not an entry state.
  const Applicability mid = s.CheckAt(p, data[0].timeline(Drawer().dim()), 25, true);
  EXPECT_FALSE(mid.inside);
  EXPECT_TRUE(s.CheckAt(p, data[0].timeline(Drawer().dim()), 25, false).inside);
}

TEST(SupportTest, DistanceCatchesUnseenCombinationsWithinRanges) {
  // Two components that move together in training: each value is seen, the pair is not.
  const json j = {{"id", "drawer-open.pair"}, {"task", "drawer-open"}, {"summary", "pair"},
                  {"inputs", {{{"name", "a"}, {"expr", "hand_pos.x"}}, {{"name", "b"}, {"expr", "handle_pos.x"}}}}};
  const Program p = Compile(j);
  std::vector<Trajectory> data;
  Rng rng(2);
  for (int k = 0; k < 10; ++k) {
    Trajectory tr;
    tr.length = 20;
    tr.obs.assign(static_cast<size_t>(tr.length) * Drawer().dim(), 0.0);
    tr.actions.assign(static_cast<size_t>(tr.length) * 4, 0.0);
    for (int t = 0; t < tr.length; ++t) {
      const double x = rng.Uniform(-1, 1);
      Set(tr, t, "hand_pos", {x, 0, 0});
      Set(tr, t, "handle_pos", {x + 0.01 * rng.Normal(), 0, 0});
    }
    data.push_back(tr);
  }
  const Support s = Support::Fit(p, data);
  const double inside[2] = {0.5, 0.5}, across[2] = {0.9, -0.9};
  EXPECT_TRUE(s.Check(inside, false).inside);
  const Applicability a = s.Check(across, false);
  EXPECT_TRUE(a.ranges_ok);
  EXPECT_FALSE(a.inside);
  EXPECT_GT(a.distance, a.threshold);
}

TEST(SupportTest, JsonRoundTripGivesTheSameVerdicts) {
  const Program p = Compile(Program2());
  const auto data = Episodes(8, 3);
  const Support s = Support::Fit(p, data);
  const Support back = Support::FromJson(json::parse(s.ToJson().dump()));
  Rng rng(4);
  for (int trial = 0; trial < 100; ++trial) {
    double phi[6];
    for (double& v : phi) v = rng.Uniform(-0.3, 0.8);
    const Applicability a = s.Check(phi, trial % 2), b = back.Check(phi, trial % 2);
    EXPECT_EQ(a.inside, b.inside);
    EXPECT_NEAR(a.distance, b.distance, 1e-9 * (1 + a.distance));
  }
  json bad = s.ToJson();
  bad["distance"]["precision"] = {1.0};
  APPL_EXPECT_THROWS_MESSAGE(Support::FromJson(bad), Error, "distance.precision has 1 values");
  bad = s.ToJson();
  bad.erase("components");
  APPL_EXPECT_THROWS_MESSAGE(Support::FromJson(bad), Error, "malformed SUPPORT.json");
}

TEST(DescribeTest, InvariancesAreMeasuredNotAsserted) {
  const auto data = Episodes(6, 5);
  auto find = [](const std::vector<Invariance>& v, const std::string& name) {
    for (const auto& x : v)
      if (x.name == name) return x;
    ADD_FAILURE() << "no transformation " << name;
    return Invariance{};
  };
  // Native world deltas.
  Program p = Compile(Program2());
  auto inv = MeasureInvariances(p, data);
  EXPECT_EQ(find(inv, "translate-scene").inputs_changed, std::vector<std::string>{"hand"});
  EXPECT_TRUE(find(inv, "translate-scene").actions_invariant());
  EXPECT_EQ(find(inv, "move:handle").inputs_changed, std::vector<std::string>{"rel"});
  EXPECT_EQ(find(inv, "move:hand").inputs_changed, (std::vector<std::string>{"rel", "hand"}));
  EXPECT_EQ(find(inv, "rotate-scene").actions_changed, std::vector<std::string>{"move"});
  // "empty" never varies in the data, so it is not a group.
  for (const auto& x : inv) EXPECT_NE(x.name, "move:empty");

  // Displacements in the cabinet's yaw frame do not change when the whole scene rotates.
  p = Compile(Program2({{"move", {{"codec", "frame"}, {"frame", "C"}}}}));
  inv = MeasureInvariances(p, data);
  EXPECT_TRUE(find(inv, "rotate-scene").actions_invariant());
  EXPECT_EQ(find(inv, "rotate-scene").inputs_changed, (std::vector<std::string>{"rel", "hand"}));

  const Support s = Support::Fit(p, data);
  const std::string md = DescribeMarkdown(p, s, inv, "6 synthetic episodes.");
  for (const char* section : {"# Prior `drawer-open.support`", "## Inputs", "## Action coordinates",
                              "move: the displacement in frame C axes", "## Fields ignored", "## Invariances",
                              "| rotate-scene", "## Training support", "| rel[0] |"})
    EXPECT_NE(md.find(section), std::string::npos) << section;
  const json dj = DescribeJson(p, s, inv);
  EXPECT_EQ(dj["fields_read"], (json{"cabinet_yaw", "hand_pos", "handle_pos"}));
  EXPECT_EQ(dj["invariances"].size(), inv.size());
}

}  // namespace
}  // namespace appl::prior
