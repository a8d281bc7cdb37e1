// From per-layer readout heatmaps to a target box: the layer average of PVM_SPEC.md §5.2 and the
// thresholding / contour algorithm of §5.3. Used by the PVM tracker; pure functions of their inputs.
#pragma once
#include <opencv2/core.hpp>
#include <vector>

#include "pvm/box.h"
#include "pvm/spec.h"

namespace pvm {

// §5.2 up to the ·255: the mean over the layers that have a readout of resize_linear(map,
// input_size²), then resize_cubic to out_w×out_h. Returns CV_32F out_h×out_w (values may over- or
// undershoot [0,1] by the cubic kernel).
// Requires: each non-empty map is single-channel CV_32F (CV_64F accepted) and square, of any side;
// an empty Mat marks a layer without readout (skipped, not counted in the mean); input_size > 0,
// out_w, out_h > 0. With no non-empty map the result is all zeros. Throws pvm::Error otherwise.
cv::Mat combine_heatmaps_float(const std::vector<cv::Mat>& layer_maps, int input_size, int out_w, int out_h);

// heat·255 to CV_8U, truncating toward zero like numpy's astype(uint8). uint8_wrap = false clamps
// to [0,255] first (pvm's default); true wraps out-of-range values modulo 256 as numpy does
// (compat_uint8_wrap, §5.2 QUIRK): 1.02·255 = 260.1 → 4, −3.2 → −3 → 253. NaN gives 0.
cv::Mat heat_to_u8(const cv::Mat& heat_float, bool uint8_wrap);

// combine_heatmaps_float followed by heat_to_u8: the uint8 heatmap the box algorithm reads.
cv::Mat combine_heatmaps(const std::vector<cv::Mat>& layer_maps, int input_size, int out_w, int out_h, bool uint8_wrap);

// §5.3 exactly: threshold 32 above the (float, even-count-averaged) median, cut halfway to the max,
// contours (RETR_TREE, CHAIN_APPROX_SIMPLE), the contour containing the first row-major argmax
// (pointPolygonTest ≥ 0) — the first in OpenCV's order (kFirst, reference) or the largest by
// contourArea, first on ties (kLargest, paper) — its boundingRect, kept if its area > 25 and
// enlarged by scale_box(1.1) with the heatmap's size. Returns nullopt for "no target".
// Requires: heat_u8 single-channel CV_8U, non-empty. Throws pvm::Error otherwise.
MaybeBox heatmap_to_box(const cv::Mat& heat_u8, BoxContour mode);

}  // namespace pvm
