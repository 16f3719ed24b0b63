#include "appl/prior/program.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "appl/core/rng.h"
#include "appl/tasks/registry.h"
#include "appl/testing/expect_throws.h"

namespace appl::prior {
namespace {

using nlohmann::json;

const ObservationSchema& Drawer() { return tasks::FindSingleSkillTask("drawer-open").info().schema; }
const ObservationSchema& Actions() { return tasks::SingleSkillActionSchema(); }

Program Compile(const json& j) { return Program::Compile(j, Drawer(), Actions()); }

json Base(json inputs) {
  return {{"id", "drawer-open.test"}, {"task", "drawer-open"}, {"summary", "test"}, {"inputs", std::move(inputs)}};
}

// The diagnostics of a program that must not compile.
std::vector<Diagnostic> Diags(const json& j) {
  try {
    Compile(j);
  } catch (const ProgramError& e) {
    return e.diagnostics();
  }
  ADD_FAILURE() << "compiled: " << j.dump();
  return {};
}

// A drawer-open observation trajectory with chosen values in a few fields.
struct Traj {
  int length;
  std::vector<double> obs;
  explicit Traj(int n) : length(n), obs(static_cast<size_t>(n) * Drawer().dim(), 0.0) {}
  void Set(int t, const std::string& field, std::vector<double> v) {
    const int off = Drawer().OffsetOf(field);
    for (size_t i = 0; i < v.size(); ++i) obs[static_cast<size_t>(t) * Drawer().dim() + off + i] = v[i];
  }
  Timeline tl() const { return Timeline{obs.data(), length, Drawer().dim(), nullptr}; }
};

std::vector<double> Inputs(const Program& p, const Timeline& tl, int t) {
  std::vector<double> phi(p.input_dim()), gate(p.input_dim());
  p.Inputs(tl, t, phi.data(), gate.data());
  return phi;
}

TEST(ProgramTest, MinimalProgramLaysOutInputs) {
  const Program p = Compile(Base({{{"name", "rel"}, {"expr", "hand_pos - handle_pos"}},
                                  {{"name", "g"}, {"expr", "gripper_aperture"}},
                                  {{"name", "all"}, {"expr", "obs"}}}));
  ASSERT_EQ(p.inputs().size(), 3u);
  EXPECT_EQ(p.inputs()[0].dim, 3);
  EXPECT_EQ(p.inputs()[1].offset, 3);
  EXPECT_EQ(p.inputs()[2].offset, 4);
  EXPECT_EQ(p.input_dim(), 4 + Drawer().dim());
  EXPECT_EQ(p.inputs()[0].fields, (std::vector<std::string>{"hand_pos", "handle_pos"}));
  EXPECT_EQ(p.cond_dim(), p.input_dim());
  EXPECT_EQ(p.codecs().size(), 2u);  // move and grip default to native
  EXPECT_EQ(p.codecs()[0].codec, Codec::kNative);
  EXPECT_EQ(p.Sha256().size(), 64u);
}

TEST(ProgramTest, DiagnosticsNameThePathValueAndRule) {
  auto d = Diags(Base({{{"name", "rel"}, {"expr", "hand_pos - handel_pos"}}}));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].path, "/inputs/0/expr");
  EXPECT_EQ(d[0].rule, "unknown-field");
  EXPECT_EQ(d[0].value, "hand_pos - handel_pos");
  EXPECT_EQ(d[0].program, "drawer-open.test");
  EXPECT_NE(d[0].message.find("unknown name 'handel_pos'"), std::string::npos);
  EXPECT_NE(d[0].message.find("handle_pos"), std::string::npos) << "lists the known fields";

  d = Diags(Base({{{"name", "x"}, {"expr", "hand_pos + gripper_aperture"}}}));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "dimension-mismatch");

  d = Diags(Base({{{"name", "x"}, {"expr", "hand_pos +"}}}));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "syntax");

  // Several problems are all reported, each with its own path.
  json j = Base({{{"name", "a"}, {"expr", "nope"}}, {{"name", "a"}, {"expr", "hand_pos"}}});
  j["colour"] = "red";
  d = Diags(j);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].rule, "unknown-key");
  EXPECT_EQ(d[1].path, "/inputs/0/expr");
  EXPECT_EQ(d[2].rule, "duplicate");

  // One-line message through what().
  APPL_EXPECT_THROWS_MESSAGE(Compile(Base({{{"name", "x"}, {"expr", "foo(1)"}}})), ProgramError,
                             "drawer-open.test: /inputs/0/expr: at column 1: unknown function 'foo'");
}

TEST(ProgramTest, MissingKeysWrongTaskAndWrongTypes) {
  auto d = Diags(json{{"id", "x"}, {"task", "drawer-open"}, {"summary", "s"}});
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "missing-key");
  json j = Base({{{"name", "x"}, {"expr", "hand_pos"}}});
  j["task"] = "door-open";
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].path, "/task");
  d = Diags(Base({{{"name", "x"}, {"expr", 3}}}));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "type");
  d = Diags(json::array());
  ASSERT_EQ(d.size(), 1u);
}

TEST(ProgramTest, FrameMethodsCheckPointsAgainstVectors) {
  json j = Base({{{"name", "e"}, {"expr", "C.point(hand_pos - handle_pos)"}}});
  j["frames"] = {{"C", {{"type", "yaw"}, {"origin", "cabinet_pos"}, {"yaw", "cabinet_yaw"}}}};
  auto d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "frame-mismatch");
  EXPECT_NE(d[0].message.find("use C.vec()"), std::string::npos);

  j["inputs"] = {{{"name", "e"}, {"expr", "C.vec(hand_pos)"}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "frame-mismatch");

  j["inputs"] = {{{"name", "e"}, {"expr", "C"}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_NE(d[0].message.find("is a frame, not a value"), std::string::npos);

  j["inputs"] = {{{"name", "e"}, {"expr", "D.vec(hand_pos - handle_pos)"}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_NE(d[0].message.find("unknown frame 'D'"), std::string::npos);
}

TEST(ProgramTest, YawFrameMatchesHandComputedCoordinates) {
  json j = Base({{{"name", "e"}, {"expr", "C.vec(hand_pos - handle_pos)"}},
                 {{"name", "p"}, {"expr", "C.point(hand_pos)"}},
                 {{"name", "back"}, {"expr", "C.world_point(C.point(hand_pos))"}}});
  j["frames"] = {{"C", {{"type", "yaw"}, {"origin", "cabinet_pos"}, {"yaw", "cabinet_yaw"}}}};
  const Program p = Compile(j);
  Traj tr(1);
  const double yaw = 0.6;
  tr.Set(0, "hand_pos", {0.1, 0.7, 0.2});
  tr.Set(0, "handle_pos", {0.05, 0.6, 0.15});
  tr.Set(0, "cabinet_pos", {0.0, 0.88, 0.0});
  tr.Set(0, "cabinet_yaw", {std::cos(yaw), std::sin(yaw)});
  const auto phi = Inputs(p, tr.tl(), 0);
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double ex = 0.05, ey = 0.1, ez = 0.05;
  EXPECT_NEAR(phi[0], c * ex + s * ey, 1e-12);
  EXPECT_NEAR(phi[1], -s * ex + c * ey, 1e-12);
  EXPECT_NEAR(phi[2], ez, 1e-12);
  const double px = 0.1, py = 0.7 - 0.88;
  EXPECT_NEAR(phi[3], c * px + s * py, 1e-12);
  EXPECT_NEAR(phi[4], -s * px + c * py, 1e-12);
  EXPECT_NEAR(phi[6], 0.1, 1e-12);
  EXPECT_NEAR(phi[7], 0.7, 1e-12);
  EXPECT_NEAR(phi[8], 0.2, 1e-12);
  EXPECT_EQ(p.inputs()[0].frames, std::vector<std::string>{"C"});
  EXPECT_EQ(p.inputs()[0].fields,
            (std::vector<std::string>{"cabinet_yaw", "hand_pos", "handle_pos"}));
}

TEST(ProgramTest, PrevLatchAndFutureFollowTheTimeline) {
  json j = Base({{{"name", "now"}, {"expr", "hand_pos.x"}},
                 {{"name", "before"}, {"expr", "prev(hand_pos.x)"}},
                 {{"name", "two"}, {"expr", "prev(hand_pos.x, 2)"}},
                 {{"name", "start"}, {"expr", "latch(hand_pos.x, \"call\")"}},
                 {{"name", "rise"}, {"expr", "hand_pos.z - latch(hand_pos.z, \"call\") > 0.02"}}});
  j["encoders"] = {{{"name", "enc"}, {"type", "mlp"}, {"inputs", {"now"}}, {"out", 4}}};
  j["aux"] = {{{"name", "ahead"}, {"from", "enc"}, {"target", "future(hand_pos.x, 2)"}, {"loss", "mse"},
               {"weight", 0.1}}};
  const Program p = Compile(j);
  EXPECT_EQ(p.lookback(), 2);
  EXPECT_TRUE(p.inputs()[3].latched);
  Traj tr(5);
  for (int t = 0; t < 5; ++t) tr.Set(t, "hand_pos", {0.1 * t, 0, 0.01 * t});
  auto phi = Inputs(p, tr.tl(), 0);
  EXPECT_DOUBLE_EQ(phi[1], 0.0);  // before the call: the first row repeats
  phi = Inputs(p, tr.tl(), 3);
  EXPECT_DOUBLE_EQ(phi[0], 0.3);
  EXPECT_DOUBLE_EQ(phi[1], 0.2);
  EXPECT_DOUBLE_EQ(phi[2], 0.1);
  EXPECT_DOUBLE_EQ(phi[3], 0.0);
  EXPECT_DOUBLE_EQ(phi[4], 1.0);  // 0.03 above the start
  EXPECT_DOUBLE_EQ(Inputs(p, tr.tl(), 2)[4], 0.0);
  double y;
  EXPECT_TRUE(p.AuxTarget(tr.tl(), 1, 0, &y));
  EXPECT_DOUBLE_EQ(y, 0.3);
  EXPECT_FALSE(p.AuxTarget(tr.tl(), 3, 0, &y)) << "t + 2 is past the end: masked";
}

TEST(ProgramTest, CallStepsCountsTheRowsSinceTheCallBegan) {
  const Program p = Compile(Base({{{"name", "phase"}, {"expr", "call_steps()"}},
                                  {{"name", "late"}, {"expr", "select(call_steps() > 2, 1, 0)"}}}));
  EXPECT_EQ(p.inputs()[0].fields, std::vector<std::string>{});
  Traj tr(5);
  for (int t : {0, 1, 3, 4, 9}) {
    const std::vector<double> phi = Inputs(p, tr.tl(), t);
    EXPECT_EQ(phi[0], std::min(t, 4)) << t;  // clamped to the timeline like every read
    EXPECT_EQ(phi[1], std::min(t, 4) > 2 ? 1 : 0) << t;
  }
  const auto d = Diags(Base({{{"name", "x"}, {"expr", "call_steps(1)"}}}));
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "syntax");
}

TEST(ProgramTest, FutureIsRefusedOutsideAuxiliaryTargets) {
  auto d = Diags(Base({{{"name", "x"}, {"expr", "future(hand_pos, 3)"}}}));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "non-causal");
  // Also through a let and through a codec.
  json j = Base({{{"name", "x"}, {"expr", "ahead"}}});
  j["let"] = {{"ahead", "future(hand_pos, 1) - hand_pos"}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "non-causal");
  j = Base({{{"name", "x"}, {"expr", "hand_pos"}}});
  j["action"] = {{"move", {{"codec", "residual"}, {"base", "future(hand_pos, 1) - hand_pos"}, {"gain", 1}}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "non-causal");
  EXPECT_EQ(d[0].path, "/action/move/base");
  // And through a frame, wherever it is used.
  j = Base({{{"name", "x"}, {"expr", "ahead.point(handle_pos)"}}});
  j["frames"] = {{"ahead", {{"type", "point"}, {"origin", "future(hand_pos, 2)"}}}};
  d = Diags(j);
  ASSERT_GE(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "non-causal");
  EXPECT_EQ(d[0].path, "/frames/ahead");
}

TEST(ProgramTest, LetsResolveInAnyOrderAndCyclesAreRefused) {
  json j = Base({{{"name", "x"}, {"expr", "b"}}});
  j["let"] = {{"b", "2 * a"}, {"a", "hand_pos - handle_pos"}};
  const Program p = Compile(j);
  EXPECT_EQ(p.inputs()[0].dim, 3);
  j["let"] = {{"b", "2 * a"}, {"a", "b + hand_pos"}};
  const auto d = Diags(j);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "cycle");
}

TEST(ProgramTest, ExponentialOrDeepExpansionIsRefused) {
  // Each let uses the previous one twice: 2^30 nodes if expanded naively.
  json j = Base({{{"name", "x"}, {"expr", "a30"}}});
  j["let"] = json::object();
  j["let"]["a0"] = "hand_pos";
  for (int k = 1; k <= 30; ++k) j["let"]["a" + std::to_string(k)] = "a" + std::to_string(k - 1) + " + a" + std::to_string(k - 1);
  auto d = Diags(j);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "range");
  // A long chain of lets nests too deep to evaluate safely.
  j["let"] = json::object();
  j["let"]["b0"] = "hand_pos";
  for (int k = 1; k <= 2000; ++k) j["let"]["b" + std::to_string(k)] = "b" + std::to_string(k - 1) + " + hand_pos";
  j["inputs"] = {{{"name", "x"}, {"expr", "b2000"}}};
  d = Diags(j);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "range");
  EXPECT_LE(d.size(), 51u) << "at most 50 problems and a note are reported";
  // Frames that use each other's methods twice per level.
  j = Base({{{"name", "x"}, {"expr", "F20.point(hand_pos)"}}});
  j["frames"] = {{"F0", {{"type", "point"}, {"origin", "hand_pos"}}}};
  for (int k = 1; k <= 20; ++k) {
    const std::string prev = "F" + std::to_string(k - 1);
    j["frames"]["F" + std::to_string(k)] = {{"type", "point"},
                                            {"origin", prev + ".world_point(" + prev + ".point(handle_pos))"}};
  }
  d = Diags(j);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "range");
}

TEST(ProgramTest, GatesGiveMultipliersPerComponent) {
  json j = Base({{{"name", "goal"}, {"expr", "goal_pos - handle_pos"}},
                 {{"name", "hand"}, {"expr", "hand_pos"}},
                 {{"name", "soft"}, {"expr", "gripper_aperture"}}});
  j["gates"] = {{{"name", "lifted"}, {"when", "handle_pos.z > 0.1"}, {"apply_to", {"goal"}}, {"mode", "zero"}},
                {{"name", "closing"}, {"when", "smooth(0.5 - gripper_aperture, 0.1)"}, {"apply_to", {"soft"}},
                 {"mode", "scale"}, {"factor", 0.5}}};
  const Program p = Compile(j);
  Traj tr(2);
  tr.Set(0, "handle_pos", {0, 0, 0.05});
  tr.Set(1, "handle_pos", {0, 0, 0.2});
  tr.Set(0, "gripper_aperture", {0.5});
  std::vector<double> phi(7), gate(7);
  p.Inputs(tr.tl(), 0, phi.data(), gate.data());
  EXPECT_EQ(gate, (std::vector<double>{0, 0, 0, 1, 1, 1, 0.75}));
  p.Inputs(tr.tl(), 1, phi.data(), gate.data());
  EXPECT_DOUBLE_EQ(gate[0], 1.0);
  EXPECT_NEAR(gate[6], 1.0 / (1 + std::exp(-5.0)) + (1 - 1.0 / (1 + std::exp(-5.0))) * 0.5, 1e-12);

  j["gates"][0]["apply_to"] = {"nope"};
  auto d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].path, "/gates/0/apply_to/0");
}

TEST(ProgramTest, EncodersCountParametersAndCheckTheirInputs) {
  json j = Base({{{"name", "v1"}, {"expr", "hand_pos - handle_pos"}},
                 {{"name", "v2"}, {"expr", "goal_pos - handle_pos"}},
                 {{"name", "v3"}, {"expr", "hand_pos - cabinet_pos"}},
                 {{"name", "state"}, {"expr", "obs"}}});
  j["encoders"] = {{{"name", "rel"}, {"type", "mlp"}, {"inputs", {"v1", "v2"}}, {"hidden", {64}}, {"out", 32}},
                   {{"name", "set"}, {"type", "relation"}, {"set", {"v1", "v2", "v3"}}, {"hidden", {16}},
                    {"out", 8}, {"pool", "attention"}}};
  const Program p = Compile(j);
  ASSERT_EQ(p.encoders().size(), 2u);
  EXPECT_EQ(p.encoders()[0].in_dim, 6);
  EXPECT_EQ(p.encoders()[0].Params(), 7 * 64 + 65 * 32);
  EXPECT_EQ(p.encoders()[1].Params(), 4 * 16 + 17 * 8 + 2 * 9 * 8 + 8);
  EXPECT_EQ(p.passthrough_inputs(), std::vector<int>{3});
  EXPECT_EQ(p.cond_dim(), Drawer().dim() + 32 + 8);

  j["encoders"][1]["set"] = {"v1", "state"};
  auto d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "dimension-mismatch");
  j["encoders"][1]["set"] = {"v1", "v2"};
  j["encoders"][1]["pool"] = "sum";
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  j["encoders"][1]["pool"] = "max";
  j["encoders"][1]["hidden"] = {100000};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "range");
}

// Random observation rows over every field, plausible magnitudes.
Traj RandomTraj(int n, uint64_t seed) {
  Traj tr(n);
  Rng rng(seed);
  for (double& v : tr.obs) v = rng.Uniform(-1, 1);
  return tr;
}

TEST(ProgramTest, EveryCodecRoundTripsAtChunkAndStep) {
  json j = Base({{{"name", "x"}, {"expr", "hand_pos"}}});
  j["frames"] = {{"C", {{"type", "yaw"}, {"origin", "cabinet_pos"}, {"yaw", "cabinet_yaw"}}},
                 {"O", {{"type", "pose"}, {"origin", "handle_pos"}, {"quat", "handle_quat"}}},
                 {"H", {{"type", "tcp"}}},
                 {"S", {{"type", "switch"}, {"when", "gripper_aperture < 0"}, {"then", "C"}, {"else", "O"}}}};
  j["let"] = {{"e", "C.vec(hand_pos - handle_pos)"}};
  const std::vector<json> moves = {
      {{"codec", "native"}},
      {{"codec", "frame"}, {"frame", "O"}},
      {{"codec", "frame"}, {"frame", "S"}, {"at", "step"}},
      {{"codec", "target"}, {"frame", "C"}, {"origin", "hand_pos"}, {"scale", 0.01}},
      {{"codec", "target"}, {"frame", "H"}, {"origin", "hand_pos"}, {"scale", 0.01}, {"at", "step"}},
      {{"codec", "residual"}, {"frame", "C"}, {"base", "4 * P_xy(e)"}, {"gain", 1}},
      {{"codec", "residual"}, {"base", "handle_pos - hand_pos"}, {"gain", 2.5}, {"at", "step"}}};
  const Traj tr = RandomTraj(12, 5);
  Rng rng(9);
  for (const json& move : moves) {
    j["action"] = {{"move", move}, {"grip", {{"codec", "residual"}, {"base", "[gripper_aperture]"}, {"gain", -1}}}};
    const Program p = Compile(j);
    for (int trial = 0; trial < 50; ++trial) {
      const int chunk = static_cast<int>(rng.Uniform(0, 12)), step = static_cast<int>(rng.Uniform(0, 12));
      double a[4], z[4], back[4];
      for (double& v : a) v = rng.Uniform(-1, 1);
      p.Encode(tr.tl(), chunk, step, a, z);
      p.Decode(tr.tl(), chunk, step, z, back);
      for (int i = 0; i < 4; ++i) EXPECT_NEAR(back[i], a[i], 1e-12) << move.dump();
      if (move["codec"] != "native") {
        double diff = 0;
        for (int i = 0; i < 3; ++i) diff += std::abs(z[i] - a[i]);
        EXPECT_GT(diff, 1e-6) << "the codec changes the coordinates: " << move.dump();
      }
    }
  }
}

TEST(ProgramTest, ResidualMatchesTheDrawerEquation) {
  // z = L a + 4 P_xy(e), e = L (h - handle), L rotating world vectors into the cabinet frame.
  json j = Base({{{"name", "e"}, {"expr", "e"}}});
  j["frames"] = {{"C", {{"type", "yaw"}, {"origin", "cabinet_pos"}, {"yaw", "cabinet_yaw"}}}};
  j["let"] = {{"e", "C.vec(hand_pos - handle_pos)"}};
  j["action"] = {{"move", {{"codec", "residual"}, {"frame", "C"}, {"base", "4 * P_xy(e)"}, {"gain", 1}}}};
  const Program p = Compile(j);
  Traj tr(1);
  const double yaw = -0.4, c = std::cos(yaw), s = std::sin(yaw);
  tr.Set(0, "cabinet_yaw", {c, s});
  tr.Set(0, "hand_pos", {0.2, 0.5, 0.1});
  tr.Set(0, "handle_pos", {0.1, 0.7, 0.1});
  const double a[4] = {0.3, -0.2, 0.5, 1};
  double z[4];
  p.Encode(tr.tl(), 0, 0, a, z);
  const double ex = c * 0.1 + s * -0.2, ey = -s * 0.1 + c * -0.2;
  EXPECT_NEAR(z[0], c * 0.3 + s * -0.2 + 4 * ex, 1e-12);
  EXPECT_NEAR(z[1], -s * 0.3 + c * -0.2 + 4 * ey, 1e-12);
  EXPECT_NEAR(z[2], 0.5, 1e-12);
  EXPECT_EQ(z[3], 1);
}

TEST(ProgramTest, FittedGainRecoversTheExpertsGain) {
  json j = Base({{{"name", "e"}, {"expr", "hand_pos - handle_pos"}}});
  j["action"] = {{"move", {{"codec", "residual"}, {"base", "P_xy(hand_pos - handle_pos)"}, {"gain", "fit"}}}};
  Program p = Compile(j);
  EXPECT_TRUE(p.needs_fit());
  std::vector<Trajectory> data;
  Rng rng(3);
  for (int k = 0; k < 3; ++k) {
    const Traj tr = RandomTraj(40, 10 + k);
    Trajectory d;
    d.length = tr.length;
    d.obs = tr.obs;
    for (int t = 0; t < tr.length; ++t) {
      const double* o = tr.obs.data() + static_cast<size_t>(t) * Drawer().dim();
      const int h = Drawer().OffsetOf("hand_pos"), q = Drawer().OffsetOf("handle_pos");
      // An expert moving against 3.5 times the horizontal error, plus noise.
      d.actions.push_back(-3.5 * (o[h] - o[q]) + 0.01 * rng.Normal());
      d.actions.push_back(-3.5 * (o[h + 1] - o[q + 1]) + 0.01 * rng.Normal());
      d.actions.push_back(rng.Uniform(-1, 1));
      d.actions.push_back(1);
    }
    data.push_back(d);
  }
  p.FitGains(data);
  EXPECT_FALSE(p.needs_fit());
  EXPECT_NEAR(p.codecs()[0].gain, 3.5, 0.01);
  const double fitted = p.json()["action"]["move"]["fitted_gain"];
  EXPECT_EQ(fitted, p.codecs()[0].gain);
  // The fitted program recompiles to the same gain.
  const Program again = Compile(p.json());
  EXPECT_FALSE(again.needs_fit());
  EXPECT_EQ(again.codecs()[0].gain, fitted);
}

TEST(ProgramTest, CodecsRefuseWhatTheyCannotInvert) {
  json j = Base({{{"name", "x"}, {"expr", "hand_pos"}}});
  j["action"] = {{"grip", {{"codec", "frame"}, {"frame", "world"}}}};
  auto d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "not-invertible");
  j["action"] = {{"move", {{"codec", "target"}, {"frame", "world"}, {"origin", "hand_pos"}, {"scale", 0}}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "not-invertible");
  j["action"] = {{"move", {{"codec", "residual"}, {"base", "gripper_aperture"}, {"gain", 1}}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "dimension-mismatch");
  j["action"] = {{"mvoe", {{"codec", "native"}}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "unknown-field");
}

TEST(ProgramTest, TranslationAugmentationMustPreserveLabels) {
  json j = Base({{{"name", "hand"}, {"expr", "hand_pos"}}, {{"name", "rel"}, {"expr", "handle_pos - hand_pos"}}});
  j["augment"] = {{{"type", "translate"}, {"range", {0.03, 0.03, 0}}}};
  Program p = Compile(j);  // native world deltas do not change when everything moves
  ASSERT_EQ(p.augment().size(), 1u);
  EXPECT_EQ(p.augment()[0].fields, WorldPointFields(Drawer()));

  // Absolute targets in world coordinates change when the scene moves: refused.
  j["action"] = {{"move", {{"codec", "target"}, {"frame", "world"}, {"origin", "hand_pos"}, {"scale", 0.01}}}};
  auto d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "not-invariant");
  EXPECT_EQ(d[0].path, "/augment/0");
  // Targets in a frame that moves with the scene are fine.
  j["frames"] = {{"O", {{"type", "point"}, {"origin", "handle_pos"}}}};
  j["action"]["move"]["frame"] = "O";
  EXPECT_NO_THROW(Compile(j));
  // ...but not when only part of the scene moves.
  j["augment"][0]["fields"] = {"hand_pos", "prev_hand_pos"};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "not-invariant");
  // A residual whose base depends on absolute positions is refused.
  j["augment"][0].erase("fields");
  j["action"] = {{"move", {{"codec", "residual"}, {"base", "hand_pos"}, {"gain", 1}}}};
  d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "not-invariant");

  // Numerically: shifting every world point leaves z unchanged for the accepted program.
  j["action"] = {{"move", {{"codec", "residual"}, {"base", "handle_pos - hand_pos"}, {"gain", 2}}}};
  p = Compile(j);
  const Traj tr = RandomTraj(3, 4);
  std::vector<double> shift(Drawer().dim(), 0.0);
  for (const auto& f : p.augment()[0].fields)
    for (int i = 0; i < 3; ++i) shift[Drawer().OffsetOf(f) + i] = 0.02 * (i + 1);
  Timeline moved = tr.tl();
  moved.shift = shift.data();
  const double a[4] = {0.1, 0.2, 0.3, -1};
  double z0[4], z1[4];
  p.Encode(tr.tl(), 1, 1, a, z0);
  p.Encode(moved, 1, 1, a, z1);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(z0[i], z1[i], 1e-12);
  const auto phi0 = Inputs(p, tr.tl(), 1), phi1 = Inputs(p, moved, 1);
  EXPECT_NEAR(phi1[0] - phi0[0], 0.02, 1e-12) << "the absolute input moves";
  EXPECT_NEAR(phi1[3], phi0[3], 1e-12) << "the relative input does not";
}

TEST(ProgramTest, LoadReportsJsonSyntaxErrors) {
  const auto path = std::filesystem::temp_directory_path() / "appl_prior_bad.json";
  {
    std::ofstream out(path);
    out << "{\"id\": \"x\", \"inputs\": [";
  }
  try {
    Program::Load(path, Drawer(), Actions());
    ADD_FAILURE() << "loaded a truncated file";
  } catch (const ProgramError& e) {
    ASSERT_EQ(e.diagnostics().size(), 1u);
    EXPECT_EQ(e.diagnostics()[0].rule, "syntax");
    EXPECT_EQ(e.diagnostics()[0].program, path.string());
  }
  std::filesystem::remove(path);
  APPL_EXPECT_THROWS_MESSAGE(Program::Load("/nonexistent/p.json", Drawer(), Actions()), Error, "cannot read");
}

// Found by the fuzzer: a program built in memory (not parsed from text) may hold bytes
// that are not UTF-8; they are refused by path instead of escaping as a JSON exception
// when a diagnostic shows them.
TEST(ProgramTest, StringsThatAreNotUtf8AreRefusedByPath) {
  const std::vector<Diagnostic> d = Diags(Base({{{"name", "x"}, {"expr", "hand_pos \xAF"}}}));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "encoding");
  EXPECT_EQ(d[0].path, "/inputs/0/expr");
  json key = Base({{{"name", "x"}, {"expr", "hand_pos"}}});
  key["\xC3("] = 1;  // an object key with a broken two-byte sequence
  EXPECT_EQ(Diags(key).at(0).rule, "encoding");
  // Valid multi-byte text is fine, and a stray non-ASCII character in an expression is
  // named by its byte code.
  const std::vector<Diagnostic> e = Diags(Base({{{"name", "x"}, {"expr", "hand_pos \u00b7 2"}}}));
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].message.find("unexpected byte 0xC2"), std::string::npos) << e[0].message;
  EXPECT_NO_THROW(json(e[0].message).dump());
}

TEST(ProgramTest, DeeplyNestedJsonIsRefusedBeforeAnythingWalksIt) {
  json deep = 1;
  for (int i = 0; i < 100000; ++i) deep = json::array({std::move(deep)});
  json j = Base({{{"name", "x"}, {"expr", "hand_pos"}}});
  j["summary"] = std::move(deep);
  const std::vector<Diagnostic> d = Diags(j);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].rule, "range");
  EXPECT_EQ(d[0].path.rfind("/summary/0/0/0", 0), 0u) << d[0].path.substr(0, 40);
}

TEST(ProgramTest, SwitchFrameChangesCoordinatesWhenItsConditionHolds) {
  json j = Base({{{"name", "p"}, {"expr", "T.point(hand_pos)"}}});
  j["frames"] = {{"A", {{"type", "point"}, {"origin", "handle_pos"}}},
                 {"B", {{"type", "point"}, {"origin", "goal_pos"}}},
                 {"T", {{"type", "switch"}, {"when", "gripper_aperture < 0.6"}, {"then", "B"}, {"else", "A"}}}};
  const Program p = Compile(j);
  Traj tr(2);
  for (int t = 0; t < 2; ++t) {
    tr.Set(t, "hand_pos", {0.5, 0.5, 0.5});
    tr.Set(t, "handle_pos", {0.1, 0.1, 0.1});
    tr.Set(t, "goal_pos", {0.2, 0.2, 0.2});
  }
  tr.Set(0, "gripper_aperture", {1.0});
  tr.Set(1, "gripper_aperture", {0.4});
  EXPECT_NEAR(Inputs(p, tr.tl(), 0)[0], 0.4, 1e-12);
  EXPECT_NEAR(Inputs(p, tr.tl(), 1)[0], 0.3, 1e-12);
  j["frames"]["A"] = {{"type", "switch"}, {"when", "gripper_aperture < 0.6"}, {"then", "T"}, {"else", "B"}};
  const auto d = Diags(j);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].rule, "cycle");
}

}  // namespace
}  // namespace appl::prior
