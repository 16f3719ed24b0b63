#include "appl/sim/model.h"

#include <gtest/gtest.h>

#include "appl/testing/expect_throws.h"
#include "scenes.h"

namespace appl::sim {
namespace {

TEST(ModelTest, CompilesInlineSceneAndLooksUpNames) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  EXPECT_EQ(m->nbody, 4);
  EXPECT_GE(m.BodyId("box"), 0);
  EXPECT_EQ(m.JointQposAdr("box_free"), 0);
  EXPECT_EQ(m.JointQposAdr("slide"), 7);
  EXPECT_EQ(m.MocapId("target"), 0);
  EXPECT_EQ(m.CameraNames(), std::vector<std::string>{"front"});
}

TEST(ModelTest, MissingNamesAreClearErrors) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  APPL_EXPECT_THROWS_MESSAGE(m.BodyId("drawer"), Error, "model has no body named 'drawer'");
  APPL_EXPECT_THROWS_MESSAGE(m.MocapId("box"), Error, "body 'box' is not a mocap body");
}

TEST(ModelTest, BadXmlReportsMujocoMessage) {
  APPL_EXPECT_THROWS_MESSAGE(
      Model::FromXmlString("<mujoco><worldbody><geom type=\"box\"/></worldbody>", "bad.xml"),
      Error, "MJCF 'bad.xml' does not compile");
}

TEST(ModelTest, SteppingRestingBoxRaisesNoWarnings) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  Data d(m);
  for (int i = 0; i < 400; ++i) mj_step(m.get(), d.get());
  EXPECT_EQ(TotalWarnings(d.get()), 0) << FormatWarnings(DataWarnings(d.get()));
  // the box came to rest on the floor
  EXPECT_NEAR(d->qpos[2], 0.05, 2e-3);
}

TEST(ModelTest, BadQposIsCountedAsWarning) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  Data d(m);
  d->qvel[0] = NAN;
  mj_step(m.get(), d.get());
  EXPECT_GE(TotalWarnings(d.get()), 1);
  EXPECT_NE(FormatWarnings(DataWarnings(d.get())).find("bad qvel"), std::string::npos);
}

}  // namespace
}  // namespace appl::sim
