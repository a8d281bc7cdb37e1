// The heatmap -> box algorithm and the layer combination against PVM_SPEC.md §10 "Bounding box".
#include "track/heatmap.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "pvm/errors.h"

using pvm::Box;
using pvm::BoxContour;
using pvm::MaybeBox;

namespace {

cv::Mat background(uint8_t v) { return cv::Mat(96, 96, CV_8U, cv::Scalar(v)); }

void fill(cv::Mat& m, int r0, int r1, int c0, int c1, uint8_t v) {
  m(cv::Range(r0, r1), cv::Range(c0, c1)).setTo(cv::Scalar(v));
}

void expect_both(const cv::Mat& heat, const MaybeBox& want) {
  EXPECT_EQ(pvm::heatmap_to_box(heat, BoxContour::kFirst), want) << pvm::to_string(want);
  EXPECT_EQ(pvm::heatmap_to_box(heat, BoxContour::kLargest), want) << pvm::to_string(want);
}

// §10: layers at 0.4 with block [s/4 : s/2]^2 at 1.0, sizes 16,16,16,18,16,16.
std::vector<cv::Mat> six_layers() {
  std::vector<cv::Mat> maps;
  for (int s : {16, 16, 16, 18, 16, 16}) {
    cv::Mat m(s, s, CV_32F, cv::Scalar(0.4f));
    m(cv::Range(s / 4, s / 2), cv::Range(s / 4, s / 2)).setTo(cv::Scalar(1.0f));
    maps.push_back(m);
  }
  return maps;
}

}  // namespace

TEST(HeatmapBox, SingleBlock) {
  cv::Mat h = background(100);
  fill(h, 30, 50, 40, 60, 200);
  expect_both(h, Box{39, 29, 22, 22});
}

TEST(HeatmapBox, ThresholdIsStrict) {
  cv::Mat h = background(100);
  fill(h, 30, 50, 40, 60, 132);
  expect_both(h, std::nullopt);  // 132 is not > 100 + 32
  fill(h, 30, 50, 40, 60, 133);
  expect_both(h, Box{39, 29, 22, 22});  // cut 116.5
}

TEST(HeatmapBox, PeakChoosesTheBlob) {
  cv::Mat h = background(100);
  fill(h, 10, 20, 10, 30, 180);
  fill(h, 60, 80, 50, 70, 190);
  h.at<uint8_t>(70, 60) = 200;
  expect_both(h, Box{49, 59, 22, 22});
}

TEST(HeatmapBox, SmallBlobsAreRejected) {
  cv::Mat h = background(100);
  fill(h, 30, 34, 40, 46, 200);  // 6x4 = 24 px
  expect_both(h, std::nullopt);
  h = background(100);
  fill(h, 30, 35, 40, 46, 200);  // 6x5 = 30 px
  expect_both(h, Box{39, 29, 6, 5});
}

TEST(HeatmapBox, FlatOrBlankHeatmapIsEmpty) {
  expect_both(background(0), std::nullopt);
  expect_both(background(255), std::nullopt);
}

TEST(HeatmapBox, MedianOfEvenCountAveragesTheMiddlePair) {
  // 4608 pixels at 100, the rest at 102 but a 10x10 block at the peak: the middle pair is (100, 102),
  // so the median is 101 and the peak must exceed 133.
  for (int peak : {133, 134}) {
    cv::Mat h = background(102);
    fill(h, 0, 48, 0, 96, 100);
    fill(h, 60, 70, 40, 50, static_cast<uint8_t>(peak));
    const MaybeBox want = peak == 133 ? MaybeBox() : MaybeBox(Box{39, 59, 11, 11});
    expect_both(h, want);
  }
}

TEST(HeatmapBox, FractionalCutKeepsPixelsAboveItsFloor) {
  // med 100, mx 201 -> cut 150.5: pixels of 151 pass, 150 do not.
  cv::Mat h = background(100);
  fill(h, 10, 20, 10, 20, 201);
  fill(h, 10, 20, 20, 30, 151);
  fill(h, 10, 20, 30, 40, 150);
  const Box got = *pvm::heatmap_to_box(h, BoxContour::kFirst);
  EXPECT_EQ(got, pvm::scale_box(Box{10, 10, 20, 10}, 1.1, 96, 96));
}

TEST(HeatmapBox, NestedBlobSelectsTheOuterContour) {
  // A ring whose hole holds the peak blob: with RETR_TREE the peak lies inside the ring's outer contour,
  // its hole contour and the blob's own contour. OpenCV lists parents before children, so the first
  // containing contour (reference) is also the largest (paper): both take the ring (§5.3 "rare" case).
  cv::Mat h = background(0);
  fill(h, 10, 70, 10, 70, 200);
  fill(h, 20, 60, 20, 60, 0);
  fill(h, 35, 45, 35, 45, 250);
  expect_both(h, pvm::scale_box(Box{10, 10, 60, 60}, 1.1, 96, 96));
}

TEST(HeatmapBox, RejectsWrongType) {
  cv::Mat f(96, 96, CV_32F, cv::Scalar(0.5));
  EXPECT_THROW(pvm::heatmap_to_box(f, BoxContour::kFirst), pvm::Error);
}

TEST(HeatmapCombine, SixLayerExample) {
  const auto maps = six_layers();
  const cv::Mat heat = pvm::combine_heatmaps_float(maps, 80, 96, 96);
  ASSERT_EQ(heat.type(), CV_32F);
  ASSERT_EQ(heat.size(), cv::Size(96, 96));
  double mn = 0, mx = 0;
  cv::minMaxLoc(heat, &mn, &mx);
  EXPECT_NEAR(mx, 1.025, 5e-4);
  const cv::Mat wrapped = pvm::combine_heatmaps(maps, 80, 96, 96, true);
  const cv::Mat saturated = pvm::combine_heatmaps(maps, 80, 96, 96, false);
  EXPECT_EQ(cv::countNonZero(wrapped != saturated), 68);
  for (BoxContour mode : {BoxContour::kFirst, BoxContour::kLargest}) {
    EXPECT_EQ(pvm::heatmap_to_box(wrapped, mode), (Box{21, 21, 27, 27}));
    EXPECT_EQ(pvm::heatmap_to_box(saturated, mode), (Box{21, 21, 27, 27}));
  }
}

TEST(HeatmapCombine, EmptyLayersAreSkippedNotCounted) {
  auto maps = six_layers();
  std::vector<cv::Mat> with_gaps = maps;
  with_gaps.insert(with_gaps.begin() + 2, cv::Mat());
  with_gaps.push_back(cv::Mat());
  const cv::Mat a = pvm::combine_heatmaps_float(maps, 80, 96, 96);
  const cv::Mat b = pvm::combine_heatmaps_float(with_gaps, 80, 96, 96);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  const cv::Mat none = pvm::combine_heatmaps({cv::Mat(), cv::Mat()}, 80, 96, 96, false);
  EXPECT_EQ(cv::countNonZero(none), 0);
  EXPECT_EQ(pvm::heatmap_to_box(none, BoxContour::kFirst), std::nullopt);
}

TEST(HeatmapCombine, ConstantLayersGiveTheirMean) {
  std::vector<cv::Mat> maps = {cv::Mat(16, 16, CV_32F, cv::Scalar(0.2f)), cv::Mat(18, 18, CV_32F, cv::Scalar(0.6f))};
  const cv::Mat heat = pvm::combine_heatmaps_float(maps, 96, 120, 90);
  EXPECT_EQ(heat.size(), cv::Size(120, 90));
  EXPECT_NEAR(cv::mean(heat)[0], 0.4, 1e-6);
  const cv::Mat u8 = pvm::heat_to_u8(heat, false);
  const int v = u8.at<uint8_t>(45, 60);  // 0.4 * 255 = 102, truncated: float rounding may give 101
  EXPECT_TRUE(v == 101 || v == 102) << v;
}

TEST(HeatmapCombine, WrapMatchesNumpyAstype) {
  cv::Mat f = (cv::Mat_<float>(1, 6) << 1.02f, -3.2f / 255.0f, 0.5f, 1.0f, 2.0f, -0.001f);
  const cv::Mat w = pvm::heat_to_u8(f, true);
  const cv::Mat s = pvm::heat_to_u8(f, false);
  EXPECT_EQ(w.at<uint8_t>(0, 0), 4);    // 260.1 -> 260 -> 4
  EXPECT_EQ(w.at<uint8_t>(0, 1), 253);  // -3.2 -> -3 -> 253
  EXPECT_EQ(w.at<uint8_t>(0, 2), 127);
  EXPECT_EQ(w.at<uint8_t>(0, 3), 255);
  EXPECT_EQ(w.at<uint8_t>(0, 4), 254);  // 510
  EXPECT_EQ(w.at<uint8_t>(0, 5), 0);    // -0.255 truncates to 0
  EXPECT_EQ(s.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(s.at<uint8_t>(0, 1), 0);
  EXPECT_EQ(s.at<uint8_t>(0, 2), 127);
  EXPECT_EQ(s.at<uint8_t>(0, 4), 255);
}

TEST(HeatmapCombine, RejectsNonSquareMaps) {
  std::vector<cv::Mat> maps = {cv::Mat(16, 12, CV_32F, cv::Scalar(0.5f))};
  EXPECT_THROW(pvm::combine_heatmaps_float(maps, 80, 96, 96), pvm::Error);
}
