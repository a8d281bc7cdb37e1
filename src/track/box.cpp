// Box arithmetic of the reference's benchmark (PVM_SPEC.md §5.3 scale, §6.1 rescaling, §6.2 centre,
// intersection and IoU). Each formula keeps the reference's order of operations so that the int
// truncations land on the same pixels.
#include "pvm/box.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace pvm {
namespace {

// Python's // for ints: rounds toward minus infinity.
int floor_div(int a, int b) {
  int q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

// numpy's astype(int32) of a finite double: truncation toward zero.
int trunc_int(double v) { return static_cast<int>(std::trunc(v)); }

}  // namespace

Box scale_box(const Box& b, double f, int image_w, int image_h) {
  const double sx = b.w * (1.0 - f) / 2.0;
  const double sy = b.h * (1.0 - f) / 2.0;
  Box r;
  r.x = trunc_int(std::max(b.x + sx, 0.0));
  r.y = trunc_int(std::max(b.y + sy, 0.0));
  r.w = trunc_int(std::min(b.w * f, static_cast<double>(image_w)));
  r.h = trunc_int(std::min(b.h * f, static_cast<double>(image_h)));
  return r;
}

void box_center(const Box& b, int& cx, int& cy) {
  cx = b.x + floor_div(b.w, 2);
  cy = b.y + floor_div(b.h, 2);
}

Box box_intersection(const Box& a, const Box& b) {
  Box r;
  r.x = std::max(a.x, b.x);
  r.y = std::max(a.y, b.y);
  r.w = std::max(-1, std::min(a.x + a.w, b.x + b.w) - r.x);
  r.h = std::max(-1, std::min(a.y + a.h, b.y + b.h) - r.y);
  return r;
}

long intersection_area(const Box& a, const Box& b) {
  const Box i = box_intersection(a, b);
  if (i.w <= 0 || i.h <= 0) return 0;
  return i.area();
}

double box_iou(const Box& a, const Box& b) {
  const double inter = static_cast<double>(intersection_area(a, b));
  return inter / (static_cast<double>(a.area()) + static_cast<double>(b.area()) - inter + 1e-5);
}

Box scale_box_to_image(const Box& b, double fx, double fy, int new_w, int new_h) {
  auto clamp_trunc = [](double v, int hi) { return trunc_int(std::clamp(v, 0.0, static_cast<double>(hi))); };
  Box r;
  r.x = clamp_trunc(b.x * fx, new_w);
  r.y = clamp_trunc(b.y * fy, new_h);
  r.w = clamp_trunc(b.w * fx, new_w);
  r.h = clamp_trunc(b.h * fy, new_h);
  return r;
}

std::string to_string(const MaybeBox& b) {
  if (!b) return "absent";
  return fmt::format("{},{},{},{}", b->x, b->y, b->w, b->h);
}

}  // namespace pvm
