// Axis-aligned pixel boxes and the box arithmetic of the reference's benchmark (PVM_SPEC.md §5.3,
// §6.2, §10 "Box utilities"). An absent target is std::nullopt (an "empty" box in the reference).
#pragma once
#include <optional>
#include <string>

namespace pvm {

struct Box {
  int x = 0;  // left column
  int y = 0;  // top row
  int w = 0;
  int h = 0;
  bool operator==(const Box&) const = default;
  long area() const { return static_cast<long>(w) * h; }
};
using MaybeBox = std::optional<Box>;

// §5.3 BoundingRegion.scale(f) about the centre, clipped at 0 and to the image size W×H as the
// reference does (far edge not clipped), truncating toward zero: scale(0.5) of (40,40,20,20) =
// (45,45,10,10).
Box scale_box(const Box& b, double f, int image_w, int image_h);
// §6.2 centre with integer floor division: (x + w/2, y + h/2).
void box_center(const Box& b, int& cx, int& cy);
// §6.2 intersection (w∩ = max(-1, min(x1+w1, x2+w2) - max(x1, x2)), same for h); empty -> area 0.
Box box_intersection(const Box& a, const Box& b);
long intersection_area(const Box& a, const Box& b);
// §6.2 IoU = A∩ / (A_G + A_T - A∩ + 1e-5).
double box_iou(const Box& a, const Box& b);
// §6.1 scale_to_new_image_shape: x·fx, y·fy, w·fx, h·fy, clamped to [0, size] and truncated.
Box scale_box_to_image(const Box& b, double fx, double fy, int new_w, int new_h);
std::string to_string(const MaybeBox& b);  // "x,y,w,h" or "absent"

}  // namespace pvm
