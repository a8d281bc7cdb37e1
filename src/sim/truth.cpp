// Ground truth of a frame: the target's box projected through the camera model (pinhole with MuJoCo's
// vertical field of view, the same mapping OpenGL rasterizes with) and its visible box from the
// segmentation mask.
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pvm/sim.h"

namespace pvm::sim {

namespace {

constexpr double kHalfPi = 1.5707963267948966;

struct CameraFrame {
  double pos[3];
  double ax[3], ay[3], az[3];  // camera axes in the world: right, up, backwards (it looks along -z)
  double f;                    // focal length in pixels
  int w, h;
  // Camera coordinates (x right, y up, depth forward).
  void to_camera(const double* p, double& x, double& y, double& depth) const {
    const double v[3] = {p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]};
    x = v[0] * ax[0] + v[1] * ax[1] + v[2] * ax[2];
    y = v[0] * ay[0] + v[1] * ay[1] + v[2] * ay[2];
    depth = -(v[0] * az[0] + v[1] * az[1] + v[2] * az[2]);
  }
};

CameraFrame camera_frame(const World& world, int cam, int w, int h) {
  const mjModel* m = world.model();
  const mjData* d = world.data();
  if (cam < 0 || cam >= m->ncam) {
    throw SimError("camera " + std::to_string(cam) +
                   " does not exist in the model — use World::robot_camera() or "
                   "World::handheld_camera()");
  }
  CameraFrame c;
  const double* R = d->cam_xmat + 9 * cam;  // row-major; its columns are the camera axes
  for (int k = 0; k < 3; ++k) {
    c.pos[k] = d->cam_xpos[3 * cam + k];
    c.ax[k] = R[3 * k + 0];
    c.ay[k] = R[3 * k + 1];
    c.az[k] = R[3 * k + 2];
  }
  c.f = 0.5 * h / std::tan(m->cam_fovy[cam] * 3.14159265358979323846 / 360.0);
  c.w = w;
  c.h = h;
  return c;
}

// Pixel range [lo, hi) of the columns (or rows) whose centres lie in the open interval (a, b), the
// interval clipped at the image edge first.
bool pixel_range(double a, double b, int size, int& lo, int& hi) {
  a = std::max(a, 0.0);
  b = std::min(b, static_cast<double>(size));
  if (!(b > a)) return false;
  lo = static_cast<int>(std::ceil(a - 0.5));
  hi = static_cast<int>(std::ceil(b - 0.5));
  lo = std::clamp(lo, 0, size);
  hi = std::clamp(hi, 0, size);
  return hi > lo;
}

MaybeBox to_box(double u0, double u1, double v0, double v1, int w, int h) {
  int x0, x1, y0, y1;
  if (!pixel_range(u0, u1, w, x0, x1) || !pixel_range(v0, v1, h, y0, y1)) return std::nullopt;
  return Box{x0, y0, x1 - x0, y1 - y0};
}

// The tangent angles from the camera to a circle of radius r at (lateral, depth): the exact extent of
// a sphere's silhouette along one image axis.
bool tangent_range(double lateral, double depth, double r, double& t0, double& t1) {
  const double L = std::hypot(lateral, depth);
  if (L <= r) return false;
  const double phi = std::atan2(lateral, depth), alpha = std::asin(r / L);
  const double a = phi - alpha, b = phi + alpha;
  if (b <= -kHalfPi + 1e-6 || a >= kHalfPi - 1e-6) return false;
  t0 = std::tan(std::max(a, -kHalfPi + 1e-6));
  t1 = std::tan(std::min(b, kHalfPi - 1e-6));
  return true;
}

}  // namespace

MaybeBox projected_target_box(const World& world, int camera, int w, int h) {
  const CameraFrame c = camera_frame(world, camera, w, h);
  const mjModel* m = world.model();
  const mjData* d = world.data();
  const int g = world.target_geom();
  const double* gp = d->geom_xpos + 3 * g;
  const double* gR = d->geom_xmat + 9 * g;
  const double* size = m->geom_size + 3 * g;
  if (m->geom_type[g] == mjGEOM_SPHERE) {
    double x, y, depth;
    c.to_camera(gp, x, y, depth);
    const double r = size[0];
    if (std::hypot(std::hypot(x, y), depth) <= r) return Box{0, 0, w, h};  // the camera is inside the ball
    double tx0, tx1, ty0, ty1;
    if (!tangent_range(x, depth, r, tx0, tx1) || !tangent_range(y, depth, r, ty0, ty1)) return std::nullopt;
    return to_box(0.5 * w + c.f * tx0, 0.5 * w + c.f * tx1, 0.5 * h - c.f * ty1, 0.5 * h - c.f * ty0, w, h);
  }
  // Boxes by their corners, cylinders (and anything else, by its bounding box) by sampled points.
  std::vector<cv::Vec3d> pts;
  auto local = [&](double a, double b, double cz) {
    cv::Vec3d p;
    for (int k = 0; k < 3; ++k) p[k] = gp[k] + gR[3 * k] * a + gR[3 * k + 1] * b + gR[3 * k + 2] * cz;
    pts.push_back(p);
  };
  if (m->geom_type[g] == mjGEOM_CYLINDER) {
    for (int s = -1; s <= 1; s += 2)
      for (int k = 0; k < 64; ++k) {
        const double a = 2 * 3.14159265358979323846 * k / 64;
        local(size[0] * std::cos(a), size[0] * std::sin(a), s * size[1]);
      }
  } else {
    const double rb = m->geom_rbound[g];  // other shapes: the cube around their bounding sphere
    const double cube[3] = {rb, rb, rb};
    const double* hs = m->geom_type[g] == mjGEOM_BOX ? size : cube;
    for (int i = 0; i < 8; ++i) local((i & 1 ? 1 : -1) * hs[0], (i & 2 ? 1 : -1) * hs[1], (i & 4 ? 1 : -1) * hs[2]);
  }
  double u0 = 1e30, u1 = -1e30, v0 = 1e30, v1 = -1e30;
  int front = 0;
  for (const auto& p : pts) {
    double x, y, depth;
    c.to_camera(p.val, x, y, depth);
    if (depth < 1e-3) continue;
    ++front;
    const double u = 0.5 * w + c.f * x / depth, v = 0.5 * h - c.f * y / depth;
    u0 = std::min(u0, u);
    u1 = std::max(u1, u);
    v0 = std::min(v0, v);
    v1 = std::max(v1, v);
  }
  if (front == 0) return std::nullopt;
  if (front < static_cast<int>(pts.size())) {
    // Partly behind the camera: the object reaches past the image on the sides it extends to.
    u0 = std::min(u0, 0.0);
    u1 = std::max(u1, static_cast<double>(w));
    v0 = std::min(v0, 0.0);
    v1 = std::max(v1, static_cast<double>(h));
  }
  return to_box(u0, u1, v0, v1, w, h);
}

MaybeBox mask_box(const cv::Mat& mask, int min_pixels) {
  if (mask.empty()) return std::nullopt;
  std::vector<cv::Point> nz;
  cv::findNonZero(mask, nz);
  if (static_cast<int>(nz.size()) < std::max(1, min_pixels)) return std::nullopt;
  const cv::Rect r = cv::boundingRect(nz);
  return Box{r.x, r.y, r.width, r.height};
}

FrameTruth render_frame(Renderer& r, const World& world, int camera, cv::Mat& bgr, cv::Mat* mask) {
  FrameTruth t;
  r.render(world, camera, bgr);
  cv::Mat local;
  cv::Mat& m = mask ? *mask : local;
  t.visible_pixels = r.render_target_mask(world, camera, m);
  t.visible = mask_box(m, 1);
  t.full = projected_target_box(world, camera, r.width(), r.height());
  const cv::Vec3d p = world.target_position();
  const double* c = world.data()->cam_xpos + 3 * camera;
  t.distance = std::sqrt((p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) + (p[2] - c[2]) * (p[2] - c[2]));
  return t;
}

}  // namespace pvm::sim
