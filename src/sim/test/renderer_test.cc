#include "appl/sim/renderer.h"

#include <gtest/gtest.h>

#include "appl/sim/model.h"
#include "appl/testing/expect_throws.h"
#include "scenes.h"

namespace appl::sim {
namespace {

TEST(RendererTest, RendersNonBlankImageThatChangesWhenObjectMoves) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  Data d(m);
  mj_forward(m.get(), d.get());
  Renderer r(m.get(), 160, 120);
  const Image a = r.Render(d.get(), "front");
  EXPECT_EQ(a.width, 160);
  EXPECT_EQ(a.height, 120);
  EXPECT_GT(PixelStdDev(a), 5.0);
  d->qpos[0] += 0.25;  // move the red box sideways
  mj_forward(m.get(), d.get());
  const Image b = r.Render(d.get(), "front");
  EXPECT_GT(MeanAbsDiff(a, b), 0.5);
  // rendering is deterministic for the same state
  d->qpos[0] -= 0.25;
  mj_forward(m.get(), d.get());
  EXPECT_EQ(MeanAbsDiff(a, r.Render(d.get(), "front")), 0.0);
}

TEST(RendererTest, UnknownCameraAndOversizeAreErrors) {
  Model m = Model::FromXmlString(testing::kFallingBox);
  Data d(m);
  APPL_EXPECT_THROWS_MESSAGE(Renderer(m.get(), 1000, 1000), Error,
                             "exceeds the model's offscreen buffer 320x240");
  Renderer r(m.get(), 64, 48);
  APPL_EXPECT_THROWS_MESSAGE(r.Render(d.get(), "top"), Error,
                             "unknown camera 'top' (known: front)");
}

}  // namespace
}  // namespace appl::sim
