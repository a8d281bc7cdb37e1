// Headless rendering: an OSMesa OpenGL context (the one GL platform library pvm_sim uses) and a
// MuJoCo offscreen renderer for colour frames and target segmentation masks.
//
// libOSMesa is opened with dlopen when the first context is made, not linked: it pulls in llvmpipe's
// LLVM, whose load alone adds ~45 MB of resident library pages to every pvm process, including the
// ones (train, track, bench) that never render (docs/performance.md). It is opened RTLD_GLOBAL so that
// MuJoCo's GL loader finds OSMesaGetProcAddress in the process.
#include <GL/osmesa.h>
#include <dlfcn.h>
#include <fmt/format.h>
#include <mujoco/mujoco.h>

#include <cstdlib>
#include <mutex>
#include <string>
#include <vector>
#include <opencv2/imgproc.hpp>

#include "pvm/sim.h"
#include "sim/mujoco_errors.h"

namespace pvm::sim {

namespace {

struct OsMesa {
  decltype(&OSMesaCreateContextExt) create = nullptr;
  decltype(&OSMesaDestroyContext) destroy = nullptr;
  decltype(&OSMesaMakeCurrent) make_current = nullptr;
  decltype(&OSMesaGetCurrentContext) current = nullptr;
  std::string error;  // why it could not be loaded; empty when loaded
};

// The OSMesa entry points, loaded once per process. Never unloaded (GL drivers do not like it).
const OsMesa& osmesa() {
  static OsMesa api;
  static std::once_flag once;
  std::call_once(once, [] {
    // PVM_OSMESA_LIBRARY names another build of the library (a newer Mesa, a debug build).
    const char* chosen = std::getenv("PVM_OSMESA_LIBRARY");
    std::vector<std::string> names;
    if (chosen && *chosen) {
      names = {chosen};
    } else {
      names = {"libOSMesa.so.8", "libOSMesa.so"};
    }
    void* lib = nullptr;
    for (const std::string& n : names) {
      if ((lib = dlopen(n.c_str(), RTLD_NOW | RTLD_GLOBAL))) break;
    }
    if (!lib) {
      const char* e = dlerror();
      api.error = chosen && *chosen
                      ? fmt::format("cannot load the OSMesa library named by PVM_OSMESA_LIBRARY ({}) — fix or "
                                    "unset the variable",
                                    e ? e : chosen)
                      : fmt::format("cannot load libOSMesa.so.8 ({}) — install libosmesa6 (scripts/install-deps.sh)",
                                    e ? e : "not found");
      return;
    }
    api.create = reinterpret_cast<decltype(api.create)>(dlsym(lib, "OSMesaCreateContextExt"));
    api.destroy = reinterpret_cast<decltype(api.destroy)>(dlsym(lib, "OSMesaDestroyContext"));
    api.make_current = reinterpret_cast<decltype(api.make_current)>(dlsym(lib, "OSMesaMakeCurrent"));
    api.current = reinterpret_cast<decltype(api.current)>(dlsym(lib, "OSMesaGetCurrentContext"));
    if (!api.create || !api.destroy || !api.make_current || !api.current) {
      api.error = "libOSMesa.so.8 lacks the OSMesa entry points — reinstall libosmesa6 (scripts/install-deps.sh)";
    }
  });
  return api;
}

}  // namespace

GlContext::GlContext() {
  const OsMesa& gl = osmesa();
  if (!gl.error.empty()) throw SimError(gl.error);
  ctx_ = gl.create(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!ctx_) {
    throw SimError(
        "OSMesa could not create an OpenGL context — install libosmesa6 (scripts/install-deps.sh) and "
        "check that MESA_GL_VERSION_OVERRIDE, if set, names a version llvmpipe supports");
  }
  buf_.assign(16 * 16 * 4, 0);  // the window buffer; MuJoCo renders into its own offscreen framebuffer
  make_current();
}

GlContext::~GlContext() {
  if (ctx_) {
    const OsMesa& gl = osmesa();
    if (gl.current() == static_cast<OSMesaContext>(ctx_)) gl.make_current(nullptr, nullptr, 0, 0, 0);
    gl.destroy(static_cast<OSMesaContext>(ctx_));
  }
}

void GlContext::make_current() {
  if (!osmesa().make_current(static_cast<OSMesaContext>(ctx_), buf_.data(), GL_UNSIGNED_BYTE, 16, 16)) {
    throw SimError(
        "OSMesa could not make its OpenGL context current — the GL library may be broken; "
        "reinstall libosmesa6");
  }
}

bool gl_context_current() {
  const OsMesa& gl = osmesa();
  return gl.error.empty() && gl.current() != nullptr;
}

struct Renderer::Impl {
  mjvScene scn;
  mjvCamera cam;
  mjvOption opt;
  mjrContext con;
  std::vector<unsigned char> rgb;
  bool made_scene = false, made_context = false;
  Impl() {
    mjv_defaultScene(&scn);
    mjv_defaultCamera(&cam);
    mjv_defaultOption(&opt);
    mjr_defaultContext(&con);
  }
  ~Impl() {
    if (made_context) mjr_freeContext(&con);
    if (made_scene) mjv_freeScene(&scn);
  }
  void update(const World& w, int camera) {
    const mjModel* m = w.model();
    if (camera < 0 || camera >= m->ncam) {
      throw SimError(
          fmt::format("camera {} does not exist: the model has {} camera(s) — use World::robot_camera() "
                      "or World::handheld_camera()",
                      camera, m->ncam));
    }
    cam.type = mjCAMERA_FIXED;
    cam.fixedcamid = camera;
    mjv_updateScene(m, w.data(), &opt, nullptr, &cam, mjCAT_ALL, &scn);
  }
};

Renderer::Renderer(const World& world) : impl_(std::make_unique<Impl>()) {
  install_mujoco_handlers();
  if (!gl_context_current()) {
    throw SimError(
        "no OpenGL context is current on this thread — create a pvm::sim::GlContext (OSMesa, headless) "
        "on this thread before the Renderer and keep it alive while rendering");
  }
  const mjModel* m = world.model();
  w_ = m->vis.global.offwidth;
  h_ = m->vis.global.offheight;
  mjv_makeScene(m, &impl_->scn, 2000);
  impl_->made_scene = true;
  mjr_makeContext(m, &impl_->con, mjFONTSCALE_100);
  impl_->made_context = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &impl_->con);
  if (impl_->con.currentBuffer != mjFB_OFFSCREEN || impl_->con.offWidth != w_ || impl_->con.offHeight != h_) {
    throw SimError(
        fmt::format("the OpenGL context gives no {}x{} offscreen framebuffer — lower the render size or "
                    "check the OSMesa installation",
                    w_, h_));
  }
  impl_->rgb.resize(static_cast<size_t>(w_) * h_ * 3);
}

Renderer::~Renderer() = default;

void Renderer::render(const World& world, int camera, cv::Mat& bgr) {
  Impl& I = *impl_;
  I.update(world, camera);
  I.scn.flags[mjRND_SEGMENT] = 0;
  I.scn.flags[mjRND_IDCOLOR] = 0;
  const mjrRect vp = {0, 0, w_, h_};
  mjr_render(vp, &I.scn, &I.con);
  mjr_readPixels(I.rgb.data(), nullptr, vp, &I.con);
  // OpenGL rows are bottom-up and RGB; frames are top-down BGR.
  cv::Mat rgb(h_, w_, CV_8UC3, I.rgb.data()), flipped;
  cv::flip(rgb, flipped, 0);
  cv::cvtColor(flipped, bgr, cv::COLOR_RGB2BGR);
}

int Renderer::render_target_mask(const World& world, int camera, cv::Mat& mask) {
  Impl& I = *impl_;
  I.update(world, camera);
  I.scn.flags[mjRND_SEGMENT] = 1;
  I.scn.flags[mjRND_IDCOLOR] = 1;
  const mjrRect vp = {0, 0, w_, h_};
  mjr_render(vp, &I.scn, &I.con);
  mjr_readPixels(I.rgb.data(), nullptr, vp, &I.con);
  I.scn.flags[mjRND_SEGMENT] = 0;
  I.scn.flags[mjRND_IDCOLOR] = 0;
  // A pixel's colour is 1 + the index of the scene geom drawn there (0 = nothing).
  std::vector<unsigned char> is_target(static_cast<size_t>(I.scn.ngeom) + 1, 0);
  for (int g = 0; g < I.scn.ngeom; ++g)
    is_target[g + 1] = I.scn.geoms[g].objtype == mjOBJ_GEOM && I.scn.geoms[g].objid == world.target_geom();
  mask.create(h_, w_, CV_8U);
  int count = 0;
  for (int r = 0; r < h_; ++r) {
    const unsigned char* src = I.rgb.data() + static_cast<size_t>(h_ - 1 - r) * w_ * 3;
    unsigned char* dst = mask.ptr<unsigned char>(r);
    for (int c = 0; c < w_; ++c) {
      const unsigned id = src[3 * c] | (src[3 * c + 1] << 8) | (src[3 * c + 2] << 16);
      const bool t = id < is_target.size() && is_target[id];
      dst[c] = t ? 255 : 0;
      count += t;
    }
  }
  return count;
}

}  // namespace pvm::sim
