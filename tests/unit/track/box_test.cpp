// The box utilities against PVM_SPEC.md §10 "Box utilities" (and the §5.3 scale examples).
#include "pvm/box.h"

#include <gtest/gtest.h>

using pvm::Box;

TEST(Box, ScaleHalfThenDoubleTwice) {
  const Box b{40, 40, 20, 20};
  const Box half = pvm::scale_box(b, 0.5, 96, 96);
  EXPECT_EQ(half, (Box{45, 45, 10, 10}));
  const Box back = pvm::scale_box(half, 2.0, 96, 96);
  EXPECT_EQ(back, (Box{40, 40, 20, 20}));
  EXPECT_EQ(pvm::scale_box(back, 2.0, 96, 96), (Box{30, 30, 40, 40}));
}

TEST(Box, ScaleClipsAtZeroAndSizeButNotTheFarEdge) {
  // Near edge clipped at 0, size clipped at the image size, far edge left alone.
  EXPECT_EQ(pvm::scale_box(Box{2, 3, 40, 30}, 2.0, 60, 50), (Box{0, 0, 60, 50}));
  EXPECT_EQ(pvm::scale_box(Box{50, 40, 20, 20}, 1.5, 60, 50), (Box{45, 35, 30, 30}));
  // §10 bounding box: the 1.1 enlargement truncates 39.7, 29.75, 6.6, 5.5.
  EXPECT_EQ(pvm::scale_box(Box{40, 30, 6, 5}, 1.1, 96, 96), (Box{39, 29, 6, 5}));
  EXPECT_EQ(pvm::scale_box(Box{40, 30, 20, 20}, 1.1, 96, 96), (Box{39, 29, 22, 22}));
}

TEST(Box, CentreUsesFloorDivision) {
  int cx = 0, cy = 0;
  pvm::box_center(Box{10, 20, 15, 45}, cx, cy);
  EXPECT_EQ(cx, 17);
  EXPECT_EQ(cy, 42);
  pvm::box_center(Box{10, 10, -3, -1}, cx, cy);  // Python's // rounds toward minus infinity
  EXPECT_EQ(cx, 8);
  EXPECT_EQ(cy, 9);
}

TEST(Box, IntersectionAndIou) {
  const Box a{10, 20, 15, 45}, b{20, 60, 15, 25};
  EXPECT_EQ(pvm::box_intersection(a, b), (Box{20, 60, 5, 5}));
  EXPECT_EQ(pvm::intersection_area(a, b), 25);
  EXPECT_DOUBLE_EQ(pvm::box_iou(a, b), 25.0 / (675.0 + 375.0 - 25.0 + 1e-5));
  EXPECT_NEAR(pvm::box_iou(a, a), 1.0, 1e-7);
  EXPECT_LT(pvm::box_iou(a, a), 1.0);
}

TEST(Box, DisjointBoxesHaveEmptyIntersection) {
  const Box a{0, 0, 10, 10}, far{50, 50, 10, 10}, touching{10, 0, 10, 10};
  const Box i = pvm::box_intersection(a, far);
  EXPECT_EQ(i.w, -1);  // max(-1, ...) as in the reference
  EXPECT_EQ(i.h, -1);
  EXPECT_EQ(pvm::intersection_area(a, far), 0);
  EXPECT_EQ(pvm::box_iou(a, far), 0.0);
  EXPECT_EQ(pvm::box_intersection(a, touching).w, 0);
  EXPECT_EQ(pvm::intersection_area(a, touching), 0);
  // One axis overlapping, the other not: still empty (a negative side is not multiplied in).
  EXPECT_EQ(pvm::intersection_area(Box{0, 0, 10, 10}, Box{5, 30, 10, 10}), 0);
}

TEST(Box, ScaleToNewImageClampsAndTruncates) {
  // 320x240 -> 96x96.
  const double fx = 96.0 / 320.0, fy = 96.0 / 240.0;
  EXPECT_EQ(pvm::scale_box_to_image(Box{100, 50, 33, 21}, fx, fy, 96, 96), (Box{30, 20, 9, 8}));
  EXPECT_EQ(pvm::scale_box_to_image(Box{-10, 230, 400, 10}, fx, fy, 96, 96), (Box{0, 92, 96, 4}));
}

TEST(Box, ToString) {
  EXPECT_EQ(pvm::to_string(pvm::MaybeBox(Box{1, 2, 3, 4})), "1,2,3,4");
  EXPECT_EQ(pvm::to_string(pvm::MaybeBox()), "absent");
}
