// Heatmap combination and the heatmap → box algorithm (PVM_SPEC.md §5.2, §5.3).
#include "track/heatmap.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pvm/errors.h"

namespace pvm {
namespace {

constexpr double kThreshold = 32.0;  // on the 0..255 scale
constexpr long kMinArea = 25;        // boxes of area <= 25 px are rejected
constexpr double kEnlarge = 1.1;

// numpy's median of uint8 pixels: the middle value, or the mean of the middle pair for an even count.
double median_u8(const cv::Mat& m) {
  std::array<long, 256> hist{};
  for (int r = 0; r < m.rows; ++r) {
    const uint8_t* p = m.ptr<uint8_t>(r);
    for (int c = 0; c < m.cols; ++c) ++hist[p[c]];
  }
  const long n = static_cast<long>(m.total());
  // Value at 0-based sorted position k.
  auto at = [&](long k) {
    long seen = 0;
    for (int v = 0; v < 256; ++v) {
      seen += hist[v];
      if (seen > k) return v;
    }
    return 255;
  };
  if (n % 2 == 1) return at(n / 2);
  return (static_cast<double>(at(n / 2 - 1)) + static_cast<double>(at(n / 2))) / 2.0;
}

}  // namespace

cv::Mat combine_heatmaps_float(const std::vector<cv::Mat>& layer_maps, int input_size, int out_w, int out_h) {
  if (input_size <= 0 || out_w <= 0 || out_h <= 0) {
    throw Error(
        fmt::format("combine_heatmaps: input_size {} and output size {}x{} must be positive — pass the "
                    "model's input side (80 or 96) and the benchmark frame size",
                    input_size, out_w, out_h));
  }
  cv::Mat sum = cv::Mat::zeros(input_size, input_size, CV_32F);
  int layers = 0;
  for (size_t l = 0; l < layer_maps.size(); ++l) {
    const cv::Mat& m = layer_maps[l];
    if (m.empty()) continue;
    if (m.channels() != 1 || (m.depth() != CV_32F && m.depth() != CV_64F) || m.rows != m.cols) {
      throw Error(
          fmt::format("combine_heatmaps: layer {} map is {}x{} with {} channel(s) and depth {} — each "
                      "readout map must be a square single-channel float matrix",
                      l, m.cols, m.rows, m.channels(), m.depth()));
    }
    cv::Mat f, r;
    m.convertTo(f, CV_32F);
    cv::resize(f, r, cv::Size(input_size, input_size), 0, 0, cv::INTER_LINEAR);
    sum += r;
    ++layers;
  }
  cv::Mat out;
  if (layers == 0) return cv::Mat::zeros(out_h, out_w, CV_32F);
  cv::Mat mean = sum * (1.0 / layers);
  cv::resize(mean, out, cv::Size(out_w, out_h), 0, 0, cv::INTER_CUBIC);
  return out;
}

cv::Mat heat_to_u8(const cv::Mat& heat_float, bool uint8_wrap) {
  if (heat_float.channels() != 1 || (heat_float.depth() != CV_32F && heat_float.depth() != CV_64F)) {
    throw Error("heat_to_u8: the heatmap must be single-channel float (CV_32F or CV_64F)");
  }
  cv::Mat f;
  heat_float.convertTo(f, CV_64F);
  cv::Mat out(f.rows, f.cols, CV_8U);
  for (int r = 0; r < f.rows; ++r) {
    const double* src = f.ptr<double>(r);
    uint8_t* dst = out.ptr<uint8_t>(r);
    for (int c = 0; c < f.cols; ++c) {
      const double v = src[c] * 255.0;
      if (std::isnan(v)) {
        dst[c] = 0;
      } else if (!uint8_wrap) {
        dst[c] = static_cast<uint8_t>(std::trunc(std::clamp(v, 0.0, 255.0)));
      } else {
        const double t = std::trunc(std::clamp(v, -9.0e15, 9.0e15));
        const long long i = static_cast<long long>(t);
        dst[c] = static_cast<uint8_t>(((i % 256) + 256) % 256);
      }
    }
  }
  return out;
}

cv::Mat combine_heatmaps(const std::vector<cv::Mat>& layer_maps, int input_size, int out_w, int out_h,
                         bool uint8_wrap) {
  return heat_to_u8(combine_heatmaps_float(layer_maps, input_size, out_w, out_h), uint8_wrap);
}

MaybeBox heatmap_to_box(const cv::Mat& heat_u8, BoxContour mode) {
  if (heat_u8.empty() || heat_u8.type() != CV_8UC1) {
    throw Error(
        "heatmap_to_box: the heatmap must be a non-empty single-channel uint8 image — convert it with "
        "heat_to_u8 first");
  }
  const double med = median_u8(heat_u8);
  // First argmax in row-major order (the reference's np.argmax).
  int peak_row = 0, peak_col = 0, mx = -1;
  for (int r = 0; r < heat_u8.rows; ++r) {
    const uint8_t* p = heat_u8.ptr<uint8_t>(r);
    for (int c = 0; c < heat_u8.cols; ++c) {
      if (p[c] > mx) {
        mx = p[c];
        peak_row = r;
        peak_col = c;
      }
    }
  }
  if (!(mx > med + kThreshold)) return std::nullopt;
  const double cut = (mx - med) * 0.5 + med;
  cv::Mat bin;
  cv::threshold(heat_u8, bin, cut, 255, cv::THRESH_BINARY);
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  cv::findContours(bin, contours, hierarchy, cv::RETR_TREE, cv::CHAIN_APPROX_SIMPLE);
  if (contours.empty()) return std::nullopt;
  const cv::Point2f peak(static_cast<float>(peak_col), static_cast<float>(peak_row));
  int chosen = -1;
  double chosen_area = -1.0;
  for (size_t i = 0; i < contours.size(); ++i) {
    if (cv::pointPolygonTest(contours[i], peak, false) < 0) continue;
    if (mode == BoxContour::kFirst) {
      chosen = static_cast<int>(i);
      break;
    }
    const double a = cv::contourArea(contours[i]);
    if (a > chosen_area) {
      chosen_area = a;
      chosen = static_cast<int>(i);
    }
  }
  if (chosen < 0) return std::nullopt;
  const cv::Rect r = cv::boundingRect(contours[static_cast<size_t>(chosen)]);
  if (static_cast<long>(r.width) * r.height <= kMinArea) return std::nullopt;
  return scale_box(Box{r.x, r.y, r.width, r.height}, kEnlarge, heat_u8.cols, heat_u8.rows);
}

}  // namespace pvm
