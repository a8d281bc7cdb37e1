// HS / UV colour-histogram trackers (PVM_SPEC.md §6.3 [R:other_trackers/color_vision_tracker.py,
// backprojection.py, bounding_boxer.py]): a ratio histogram p(target | colour bin) learnt at
// priming, back-projected on each frame, followed by meanShift / CamShift, or a blob search when the
// target was lost.
#include <array>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "track/baselines.h"

namespace pvm {
namespace {

constexpr int kBins = 8;
constexpr double kPrimeScale = 0.9;
constexpr int kSearchFilter = 20;
constexpr double kSearchPeakFraction = 0.9;
constexpr double kFloodLoDiff = 10.0;
constexpr double kMinMeanProb = 0.2;
constexpr long kMinArea = 100;
constexpr double kMaxImageFraction = 2.0 / 3.0;
constexpr double kMinConfidence = 0.4;

class ColorTracker : public Tracker {
 public:
  explicit ColorTracker(ColorSpace space) : space_(space) {}
  std::string name() const override { return space_ == ColorSpace::kHS ? "hs" : "uv"; }

  // The reference resets this tracker per file (§6.1), clearing the histograms too.
  void begin_sequence(const Sequence&) override {
    hist_target_.fill(0.0);
    hist_image_.fill(0.0);
    last_.reset();
    primed_ = false;
  }

  void prime(const cv::Mat& frame, const Box& box) override {
    const cv::Mat bins = bin_image(frame);
    const cv::Rect img(0, 0, bins.cols, bins.rows);
    const Box s = scale_box(box, kPrimeScale, bins.cols, bins.rows);
    const cv::Rect roi = cv::Rect(s.x, s.y, s.w, s.h) & img;
    accumulate(bins(roi), hist_target_);
    accumulate(bins, hist_image_);
    for (int i = 0; i < kBins * kBins; ++i) ratio_[static_cast<size_t>(i)] = hist_target_[i] / (hist_image_[i] + 1.0);
    last_ = roi.area() > 0 ? MaybeBox(s) : std::nullopt;
    primed_ = true;
  }

  TrackResult track(const cv::Mat& frame) override {
    if (!primed_) return {};
    const cv::Mat bins = bin_image(frame);
    cv::Mat prob(bins.rows, bins.cols, CV_32F);
    for (int r = 0; r < bins.rows; ++r) {
      const uint8_t* b = bins.ptr<uint8_t>(r);
      float* p = prob.ptr<float>(r);
      for (int c = 0; c < bins.cols; ++c) p[c] = static_cast<float>(ratio_[b[c]]);
    }
    const cv::Rect img(0, 0, prob.cols, prob.rows);
    const double max_area = kMaxImageFraction * static_cast<double>(img.area());
    double confidence = 0.0;
    const cv::Rect window = last_ ? cv::Rect(last_->x, last_->y, last_->w, last_->h) & img : cv::Rect();
    if (window.area() <= 0) {
      // Search: the densest 20×20 region, grown by flood fill over its 90% plateau.
      cv::Mat smooth, binary;
      cv::blur(prob, smooth, cv::Size(kSearchFilter, kSearchFilter));
      double mx = 0.0;
      cv::Point peak;
      cv::minMaxLoc(smooth, nullptr, &mx, nullptr, &peak);
      cv::threshold(smooth, binary, kSearchPeakFraction * mx, 255, cv::THRESH_BINARY);
      binary.convertTo(binary, CV_8U);
      cv::Mat mask = cv::Mat::zeros(binary.rows + 2, binary.cols + 2, CV_8U);
      cv::Rect rect;
      cv::floodFill(binary, mask, peak, cv::Scalar(255), &rect, cv::Scalar(kFloodLoDiff), cv::Scalar(kFloodLoDiff),
                    4 | cv::FLOODFILL_FIXED_RANGE | cv::FLOODFILL_MASK_ONLY | (255 << 8));
      if (rect.width > 0 && rect.height > 0 && rect.area() < max_area) {
        last_ = Box{rect.x, rect.y, rect.width, rect.height};
        confidence = cv::mean(binary(rect))[0];
      } else {
        last_.reset();
      }
    } else {
      const cv::TermCriteria crit(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 10, 1.0);
      cv::Rect bb0 = window, bb = window;
      cv::meanShift(prob, bb0, crit);
      cv::CamShift(prob, bb, crit);
      bb0 &= img;
      bb &= img;
      const double mean0 = bb0.area() > 0 ? cv::mean(prob(bb0))[0] : 0.0;
      const double mean1 = bb.area() > 0 ? cv::mean(prob(bb))[0] : 0.0;
      if (mean1 > kMinMeanProb && bb.area() > kMinArea && bb.area() < max_area) {
        last_ = Box{bb.x, bb.y, bb.width, bb.height};
        confidence = mean1;
      } else if (mean0 > kMinMeanProb && bb0.area() > kMinArea) {
        confidence = mean0;  // keep the previous box
      } else {
        last_.reset();
      }
    }
    if (last_ && confidence > kMinConfidence) return {last_, confidence};
    return {std::nullopt, confidence};
  }

 private:
  // Per pixel, the joint bin index (8·bin1 + bin2) of the two colour channels used.
  cv::Mat bin_image(const cv::Mat& frame) const {
    cv::Mat bgr = frame, conv;
    if (frame.channels() == 1) cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
    if (frame.channels() == 4) cv::cvtColor(frame, bgr, cv::COLOR_BGRA2BGR);
    if (bgr.depth() != CV_8U) bgr.convertTo(bgr, CV_8U);
    cv::cvtColor(bgr, conv, space_ == ColorSpace::kHS ? cv::COLOR_BGR2HSV : cv::COLOR_BGR2YUV);
    // HSV: H in 0..179 (range 180), S in 0..255; YUV: U, V in 0..255.
    const int c1 = space_ == ColorSpace::kHS ? 0 : 1, c2 = c1 + 1;
    const int range1 = space_ == ColorSpace::kHS ? 180 : 256, range2 = 256;
    cv::Mat out(conv.rows, conv.cols, CV_8U);
    for (int r = 0; r < conv.rows; ++r) {
      const cv::Vec3b* s = conv.ptr<cv::Vec3b>(r);
      uint8_t* d = out.ptr<uint8_t>(r);
      for (int c = 0; c < conv.cols; ++c) {
        d[c] = static_cast<uint8_t>((s[c][c1] * kBins / range1) * kBins + s[c][c2] * kBins / range2);
      }
    }
    return out;
  }

  static void accumulate(const cv::Mat& bins, std::array<double, kBins * kBins>& hist) {
    for (int r = 0; r < bins.rows; ++r) {
      const uint8_t* b = bins.ptr<uint8_t>(r);
      for (int c = 0; c < bins.cols; ++c) hist[b[c]] += 1.0;
    }
  }

  ColorSpace space_;
  std::array<double, kBins * kBins> hist_target_{}, hist_image_{}, ratio_{};
  MaybeBox last_;
  bool primed_ = false;
};

}  // namespace

std::unique_ptr<Tracker> make_color_tracker(ColorSpace space) { return std::make_unique<ColorTracker>(space); }

}  // namespace pvm
