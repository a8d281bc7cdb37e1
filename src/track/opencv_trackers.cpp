// OpenCV's single-object trackers behind pvm's Tracker interface: CSRT, KCF, MIL through cv::Tracker
// and TLD, MedianFlow, MOSSE, Boosting through cv::legacy::Tracker. Every prime makes a fresh OpenCV
// tracker (legacy ones refuse a second init); a degenerate priming box, a failed init, an exception
// or a failed update give "absent" instead of an error, as the benchmark expects of a tracker.
#include <algorithm>
#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <opencv2/tracking.hpp>
#include <opencv2/tracking/tracking_legacy.hpp>
#include <opencv2/video/tracking.hpp>

#include "track/baselines.h"

namespace pvm {
namespace {

// One interface over the two OpenCV APIs.
class Backend {
 public:
  virtual ~Backend() = default;
  virtual bool init(const cv::Mat& frame, const cv::Rect& box) = 0;
  virtual bool update(const cv::Mat& frame, cv::Rect2d& box) = 0;
};

class ModernBackend : public Backend {
 public:
  explicit ModernBackend(cv::Ptr<cv::Tracker> t) : t_(std::move(t)) {}
  bool init(const cv::Mat& frame, const cv::Rect& box) override {
    t_->init(frame, box);
    return true;
  }
  bool update(const cv::Mat& frame, cv::Rect2d& box) override {
    cv::Rect r;
    if (!t_->update(frame, r)) return false;
    box = r;
    return true;
  }

 private:
  cv::Ptr<cv::Tracker> t_;
};

class LegacyBackend : public Backend {
 public:
  explicit LegacyBackend(cv::Ptr<cv::legacy::Tracker> t) : t_(std::move(t)) {}
  bool init(const cv::Mat& frame, const cv::Rect& box) override { return t_->init(frame, cv::Rect2d(box)); }
  bool update(const cv::Mat& frame, cv::Rect2d& box) override { return t_->update(frame, box); }

 private:
  cv::Ptr<cv::legacy::Tracker> t_;
};

using BackendFactory = std::function<std::unique_ptr<Backend>()>;

struct Entry {
  const char* name;
  BackendFactory make;
  // MIL and Boosting (OpenCV 4.6) never return from init on a box with a side under 3 pixels or under
  // 18 pixels in all (2x10, 4x4, 3x5 hang; 3x6, 4x5 do not: their Haar features have no room), and TLD
  // ran for minutes on a 1x1 box of a real sequence: such a box is treated as a failed init, with a
  // margin (area 24).
  bool needs_room = false;
};

template <class T>
std::unique_ptr<Backend> modern() {
  return std::make_unique<ModernBackend>(T::create());
}
template <class T>
std::unique_ptr<Backend> legacy() {
  return std::make_unique<LegacyBackend>(T::create());
}

const std::vector<Entry>& entries() {
  static const std::vector<Entry> kEntries = {
      {"csrt", modern<cv::TrackerCSRT>},
      {"kcf", modern<cv::TrackerKCF>},
      {"mil", modern<cv::TrackerMIL>, true},
      {"tld", legacy<cv::legacy::TrackerTLD>, true},
      {"medianflow", legacy<cv::legacy::TrackerMedianFlow>},
      {"mosse", legacy<cv::legacy::TrackerMOSSE>},
      {"boosting", legacy<cv::legacy::TrackerBoosting>, true},
  };
  return kEntries;
}

cv::Mat as_bgr(const cv::Mat& frame) {
  if (frame.channels() == 3) return frame;
  cv::Mat out;
  cv::cvtColor(frame, out, frame.channels() == 1 ? cv::COLOR_GRAY2BGR : cv::COLOR_BGRA2BGR);
  return out;
}

class OpenCvTracker : public Tracker {
 public:
  OpenCvTracker(std::string name, BackendFactory make, bool needs_room, uint64_t seed)
      : name_(std::move(name)), make_(std::move(make)), needs_room_(needs_room), seed_(seed) {}
  std::string name() const override { return name_; }
  void begin_sequence(const Sequence&) override { backend_.reset(); }

  void prime(const cv::Mat& frame, const Box& box) override {
    backend_.reset();
    const cv::Mat img = as_bgr(frame);
    const cv::Rect r = cv::Rect(box.x, box.y, box.w, box.h) & cv::Rect(0, 0, img.cols, img.rows);
    if (r.width < 1 || r.height < 1) return;  // nothing to learn from: absent until primed again
    if (needs_room_ && (std::min(r.width, r.height) < 3 || r.area() < 24)) return;  // see Entry::needs_room
    cv::theRNG() = cv::RNG(seed_);
    try {
      auto b = make_();
      if (b->init(img, r)) backend_ = std::move(b);
    } catch (const cv::Exception&) {
      // Some trackers reject boxes too small for their features; treat like a failed init.
    }
  }

  TrackResult track(const cv::Mat& frame) override {
    if (!backend_) return {};
    const cv::Mat img = as_bgr(frame);
    cv::Rect2d r;
    try {
      if (!backend_->update(img, r)) return {};
    } catch (const cv::Exception&) {
      return {};
    }
    if (!std::isfinite(r.x) || !std::isfinite(r.y) || !std::isfinite(r.width) || !std::isfinite(r.height)) return {};
    const int x0 = static_cast<int>(std::lround(r.x)), y0 = static_cast<int>(std::lround(r.y));
    const int x1 = static_cast<int>(std::lround(r.x + r.width)), y1 = static_cast<int>(std::lround(r.y + r.height));
    const cv::Rect box = cv::Rect(x0, y0, x1 - x0, y1 - y0) & cv::Rect(0, 0, img.cols, img.rows);
    if (box.width < 1 || box.height < 1) return {};
    return {Box{box.x, box.y, box.width, box.height}, 1.0};
  }

 private:
  std::string name_;
  BackendFactory make_;
  bool needs_room_;
  uint64_t seed_;
  std::unique_ptr<Backend> backend_;
};

}  // namespace

std::unique_ptr<Tracker> make_opencv_tracker(const std::string& lower_name, uint64_t seed) {
  for (const auto& e : entries()) {
    if (lower_name == e.name) return std::make_unique<OpenCvTracker>(e.name, e.make, e.needs_room, seed);
  }
  return nullptr;
}

}  // namespace pvm
