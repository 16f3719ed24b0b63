#include "appl/sim/image.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "appl/testing/expect_throws.h"

namespace appl::sim {
namespace {

Image Gradient(int w, int h) {
  Image im;
  im.width = w;
  im.height = h;
  im.rgb.resize(w * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      im.Pixel(x, y)[0] = static_cast<uint8_t>(x * 255 / (w - 1));
      im.Pixel(x, y)[1] = static_cast<uint8_t>(y * 255 / (h - 1));
      im.Pixel(x, y)[2] = 17;
    }
  return im;
}

TEST(ImageTest, PngRoundTripIsLossless) {
  const auto path = std::filesystem::temp_directory_path() / "appl_image_test.png";
  const Image im = Gradient(31, 17);
  WritePng(im, path);
  const Image back = ReadPng(path);
  EXPECT_EQ(back.width, 31);
  EXPECT_EQ(back.height, 17);
  EXPECT_EQ(back.rgb, im.rgb);
}

TEST(ImageTest, TileAndDownsample) {
  const Image im = Gradient(8, 6);
  const Image tiled = Tile({im, im, im}, 2, 1);
  EXPECT_EQ(tiled.width, 2 * 8 + 3);
  EXPECT_EQ(tiled.height, 2 * 6 + 3);
  EXPECT_EQ(tiled.Pixel(1, 1)[2], 17);
  EXPECT_EQ(tiled.Pixel(0, 0)[0], 255);  // gap colour
  const Image half = Downsample(im, 1);
  EXPECT_EQ(half.width, 4);
  EXPECT_EQ(half.height, 3);
}

TEST(ImageTest, StatisticsSeeBlankAndDifferentImages) {
  Image blank;
  blank.width = 4;
  blank.height = 4;
  blank.rgb.assign(48, 9);
  EXPECT_EQ(PixelStdDev(blank), 0.0);
  const Image g = Gradient(4, 4);
  EXPECT_GT(PixelStdDev(g), 10.0);
  EXPECT_GT(MeanAbsDiff(blank, g), 10.0);
  EXPECT_EQ(MeanAbsDiff(g, g), 0.0);
}

TEST(ImageTest, ReadingGarbageNamesTheFile) {
  const auto path = std::filesystem::temp_directory_path() / "appl_not_a.png";
  FILE* f = std::fopen(path.c_str(), "wb");
  std::fputs("definitely not a png", f);
  std::fclose(f);
  APPL_EXPECT_THROWS_MESSAGE(ReadPng(path), Error, "appl_not_a.png");
}

}  // namespace
}  // namespace appl::sim
