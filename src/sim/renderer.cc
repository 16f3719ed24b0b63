#include "appl/sim/renderer.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cstdlib>
#include <cstring>
#include <mutex>

#include "appl/core/error.h"

namespace appl::sim {
namespace {

// Mesa's surfaceless platform needs no display server.  Respect a user's choice.
void PreferSurfaceless() { setenv("EGL_PLATFORM", "surfaceless", /*overwrite=*/0); }

EGLDisplay OpenDisplay() {
  PreferSurfaceless();
  auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  EGLDisplay display = EGL_NO_DISPLAY;
  if (get_platform_display != nullptr) {
    display = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  }
  if (display == EGL_NO_DISPLAY) display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  return display;
}

const char* kHint =
    " (headless rendering needs Mesa's EGL: apt-get install libegl1 libegl-mesa0 "
    "libgl1-mesa-dri; scripts/setup.sh installs them)";

}  // namespace

struct Renderer::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  mjvScene scene;
  mjvCamera camera;
  mjvOption option;
  mjrContext con;
  bool have_scene = false;
  bool have_con = false;
  mjData* scratch = nullptr;  // mjv_updateScene needs a mutable mjData
};

Renderer::Renderer(const mjModel* m, int width, int height)
    : impl_(std::make_unique<Impl>()), m_(m), width_(width), height_(height) {
  APPL_CHECK(width > 0 && height > 0, "render size ", width, "x", height,
             " is invalid; expected positive width and height");
  APPL_CHECK(width <= m->vis.global.offwidth && height <= m->vis.global.offheight,
             "render size ", width, "x", height, " exceeds the model's offscreen buffer ",
             m->vis.global.offwidth, "x", m->vis.global.offheight);
  Impl& s = *impl_;
  s.display = OpenDisplay();
  APPL_CHECK(s.display != EGL_NO_DISPLAY, "EGL: no display available", kHint);
  EGLint major = 0, minor = 0;
  APPL_CHECK(eglInitialize(s.display, &major, &minor) == EGL_TRUE,
             "EGL: eglInitialize failed (error 0x", std::hex, eglGetError(), ")", kHint);
  // Surfaceless displays offer pbuffer-capable configs only; MuJoCo renders into its
  // own offscreen framebuffer object anyway.
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RED_SIZE, 8,
                                   EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8,
                                   EGL_DEPTH_SIZE, 24, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                                   EGL_NONE};
  EGLConfig config;
  EGLint num_configs = 0;
  APPL_CHECK(eglChooseConfig(s.display, config_attribs, &config, 1, &num_configs) == EGL_TRUE &&
                 num_configs > 0,
             "EGL: no RGBA8/depth24 OpenGL config", kHint);
  APPL_CHECK(eglBindAPI(EGL_OPENGL_API) == EGL_TRUE, "EGL: cannot bind the OpenGL API", kHint);
  s.context = eglCreateContext(s.display, config, EGL_NO_CONTEXT, nullptr);
  APPL_CHECK(s.context != EGL_NO_CONTEXT, "EGL: cannot create an OpenGL context (error 0x",
             std::hex, eglGetError(), ")", kHint);
  APPL_CHECK(eglMakeCurrent(s.display, EGL_NO_SURFACE, EGL_NO_SURFACE, s.context) == EGL_TRUE,
             "EGL: cannot make the surfaceless context current", kHint);

  mjv_defaultCamera(&s.camera);
  mjv_defaultOption(&s.option);
  mjv_defaultScene(&s.scene);
  mjr_defaultContext(&s.con);
  mjv_makeScene(m, &s.scene, 2000);
  s.have_scene = true;
  mjr_makeContext(m, &s.con, mjFONTSCALE_100);
  s.have_con = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &s.con);
  APPL_CHECK(s.con.currentBuffer == mjFB_OFFSCREEN, "MuJoCo: offscreen framebuffer unavailable");
  s.scratch = mj_makeData(m);
}

Renderer::~Renderer() {
  Impl& s = *impl_;
  if (s.scratch) mj_deleteData(s.scratch);
  if (s.have_con) mjr_freeContext(&s.con);
  if (s.have_scene) mjv_freeScene(&s.scene);
  if (s.display != EGL_NO_DISPLAY) {
    eglMakeCurrent(s.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (s.context != EGL_NO_CONTEXT) eglDestroyContext(s.display, s.context);
    eglTerminate(s.display);
  }
}

Image Renderer::Render(const mjData* d, const std::string& camera, const std::string& label) {
  Impl& s = *impl_;
  eglMakeCurrent(s.display, EGL_NO_SURFACE, EGL_NO_SURFACE, s.context);
  const int cam = mj_name2id(m_, mjOBJ_CAMERA, camera.c_str());
  if (cam < 0) {
    std::string known;
    for (int i = 0; i < m_->ncam; ++i) {
      if (i) known += ", ";
      known += mj_id2name(m_, mjOBJ_CAMERA, i);
    }
    throw Error("unknown camera '" + camera + "' (known: " + known + ")");
  }
  // Copy the state into a scratch mjData so rendering never touches the caller's data.
  mj_copyData(s.scratch, m_, d);
  mj_forward(m_, s.scratch);
  s.camera.type = mjCAMERA_FIXED;
  s.camera.fixedcamid = cam;
  mjv_updateScene(m_, s.scratch, &s.option, nullptr, &s.camera, mjCAT_ALL, &s.scene);
  mjrRect viewport = {0, 0, width_, height_};
  mjr_render(viewport, &s.scene, &s.con);
  if (!label.empty()) {
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, label.c_str(), nullptr, &s.con);
  }
  Image img;
  img.width = width_;
  img.height = height_;
  img.rgb.resize(static_cast<size_t>(width_) * height_ * 3);
  std::vector<uint8_t> flipped(img.rgb.size());
  mjr_readPixels(flipped.data(), nullptr, viewport, &s.con);
  // OpenGL rows are bottom to top.
  const size_t row = static_cast<size_t>(width_) * 3;
  for (int y = 0; y < height_; ++y) {
    std::memcpy(&img.rgb[y * row], &flipped[(height_ - 1 - y) * row], row);
  }
  return img;
}

}  // namespace appl::sim
