// Headless rendering: an EGL context on Mesa's surfaceless platform (no X server, no GPU
// needed) drives MuJoCo's own renderer into an offscreen buffer, read back as RGB.
#pragma once

#include <memory>
#include <string>

#include <mujoco/mujoco.h>

#include "appl/sim/image.h"

namespace appl::sim {

/// Renders frames of one model from its named cameras.  Owns an EGL context and a
/// MuJoCo rendering context; not thread-safe (one Renderer per thread).
class Renderer {
 public:
  /// Creates the EGL context and uploads `m` (meshes, textures).  The requested size must
  /// fit the model's offscreen buffer (<visual><global offwidth offheight>).  Throws
  /// appl::Error with a hint when EGL cannot be initialized.
  Renderer(const mjModel* m, int width, int height);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders the current state of `d` from camera `camera` (a name in the model).  A
  /// non-empty `label` is drawn in the top-left corner.
  Image Render(const mjData* d, const std::string& camera, const std::string& label = "");

  int width() const { return width_; }
  int height() const { return height_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  const mjModel* m_;
  int width_;
  int height_;
};

}  // namespace appl::sim
