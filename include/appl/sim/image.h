// RGB images and PNG output.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace appl::sim {

/// An 8-bit RGB image, rows top to bottom.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  ///< width * height * 3 bytes

  uint8_t* Pixel(int x, int y) { return &rgb[3 * (static_cast<size_t>(y) * width + x)]; }
  const uint8_t* Pixel(int x, int y) const {
    return &rgb[3 * (static_cast<size_t>(y) * width + x)];
  }
};

/// Writes a PNG atomically.  Throws appl::Error on I/O failure.
void WritePng(const Image& image, const std::filesystem::path& path);
/// Reads an 8-bit RGB or RGBA PNG (alpha dropped).  Throws appl::Error naming the file.
Image ReadPng(const std::filesystem::path& path);

/// Lays images out in a grid of `columns` columns with a `gap`-pixel border of `gap_rgb`.
/// All images must have the same size.
Image Tile(const std::vector<Image>& images, int columns, int gap = 4,
           uint8_t gap_value = 255);

/// Halves the resolution by 2x2 box filtering `times` times.
Image Downsample(const Image& image, int times);

/// Mean absolute per-channel difference between equal-sized images (0..255).
double MeanAbsDiff(const Image& a, const Image& b);
/// Standard deviation of all pixel values (0 for a blank image).
double PixelStdDev(const Image& image);

}  // namespace appl::sim
