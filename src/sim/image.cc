#include "appl/sim/image.h"

#include <png.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"

namespace appl::sim {

void WritePng(const Image& image, const std::filesystem::path& path) {
  APPL_DEMAND(image.width > 0 && image.height > 0 &&
              image.rgb.size() == static_cast<size_t>(image.width) * image.height * 3);
  AtomicOutput out(path);
  FILE* fp = std::fopen(out.temp_path().c_str(), "wb");
  APPL_CHECK(fp != nullptr, "cannot write PNG '", out.temp_path().string(), "'");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(fp);
    throw Error("libpng failed while writing '" + path.string() + "'");
  }
  png_init_io(png, fp);
  png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y) {
    png_write_row(png, const_cast<png_bytep>(image.Pixel(0, y)));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  APPL_CHECK(std::fclose(fp) == 0, "writing PNG '", path.string(), "' failed");
  out.Commit();
}

Image ReadPng(const std::filesystem::path& path) {
  png_image img;
  std::memset(&img, 0, sizeof(img));
  img.version = PNG_IMAGE_VERSION;
  APPL_CHECK(png_image_begin_read_from_file(&img, path.c_str()) != 0, "cannot read PNG '",
             path.string(), "': ", img.message);
  img.format = PNG_FORMAT_RGB;
  Image out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.rgb.resize(PNG_IMAGE_SIZE(img));
  const int ok = png_image_finish_read(&img, nullptr, out.rgb.data(), 0, nullptr);
  APPL_CHECK(ok != 0, "cannot decode PNG '", path.string(), "': ", img.message);
  return out;
}

Image Tile(const std::vector<Image>& images, int columns, int gap, uint8_t gap_value) {
  APPL_DEMAND(!images.empty() && columns > 0);
  const int w = images[0].width, h = images[0].height;
  for (const auto& im : images) APPL_DEMAND(im.width == w && im.height == h);
  const int n = static_cast<int>(images.size());
  const int cols = std::min(columns, n);
  const int rows = (n + cols - 1) / cols;
  Image out;
  out.width = cols * w + (cols + 1) * gap;
  out.height = rows * h + (rows + 1) * gap;
  out.rgb.assign(static_cast<size_t>(out.width) * out.height * 3, gap_value);
  for (int i = 0; i < n; ++i) {
    const int ox = gap + (i % cols) * (w + gap);
    const int oy = gap + (i / cols) * (h + gap);
    for (int y = 0; y < h; ++y) {
      std::memcpy(out.Pixel(ox, oy + y), images[i].Pixel(0, y), static_cast<size_t>(w) * 3);
    }
  }
  return out;
}

Image Downsample(const Image& image, int times) {
  Image cur = image;
  for (int t = 0; t < times; ++t) {
    Image next;
    next.width = cur.width / 2;
    next.height = cur.height / 2;
    next.rgb.resize(static_cast<size_t>(next.width) * next.height * 3);
    for (int y = 0; y < next.height; ++y)
      for (int x = 0; x < next.width; ++x)
        for (int c = 0; c < 3; ++c) {
          const int s = cur.Pixel(2 * x, 2 * y)[c] + cur.Pixel(2 * x + 1, 2 * y)[c] +
                        cur.Pixel(2 * x, 2 * y + 1)[c] + cur.Pixel(2 * x + 1, 2 * y + 1)[c];
          next.Pixel(x, y)[c] = static_cast<uint8_t>((s + 2) / 4);
        }
    cur = std::move(next);
  }
  return cur;
}

double MeanAbsDiff(const Image& a, const Image& b) {
  APPL_DEMAND(a.width == b.width && a.height == b.height);
  double sum = 0;
  for (size_t i = 0; i < a.rgb.size(); ++i) sum += std::abs(int(a.rgb[i]) - int(b.rgb[i]));
  return a.rgb.empty() ? 0.0 : sum / a.rgb.size();
}

double PixelStdDev(const Image& image) {
  if (image.rgb.empty()) return 0;
  double mean = 0;
  for (uint8_t v : image.rgb) mean += v;
  mean /= image.rgb.size();
  double var = 0;
  for (uint8_t v : image.rgb) var += (v - mean) * (v - mean);
  return std::sqrt(var / image.rgb.size());
}

}  // namespace appl::sim
