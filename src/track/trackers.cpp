// The tracker factory and the trackers that need no image analysis: null, center, the ground truth
// and the perturbed ground truth (PVM_SPEC.md §6.3, §11, §12).
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>

#include "pvm/errors.h"
#include "pvm/rng.h"
#include "pvm/tracker.h"
#include "track/baselines.h"

namespace pvm {
namespace {

constexpr const char* kRecordedPrefix = "recorded:";

// Null tracker: the priming box on every frame, present or not [R:other_trackers/null_vision_tracker.py].
class NullTracker : public Tracker {
 public:
  std::string name() const override { return "null"; }
  void begin_sequence(const Sequence&) override { box_.reset(); }
  void prime(const cv::Mat&, const Box& box) override { box_ = box; }
  TrackResult track(const cv::Mat&) override { return {box_, box_ ? 1.0 : 0.0}; }

 private:
  MaybeBox box_;
};

// Center tracker: a centred box of size_factor × the frame, after priming.
class CenterTracker : public Tracker {
 public:
  explicit CenterTracker(double size) : size_(size) {}
  std::string name() const override { return "center"; }
  void begin_sequence(const Sequence&) override { primed_ = false; }
  void prime(const cv::Mat&, const Box&) override { primed_ = true; }
  TrackResult track(const cv::Mat& frame) override {
    if (!primed_) return {};
    const double W = frame.cols, H = frame.rows;
    // The reference's int cast of [(W - sW)/2, (H - sH)/2, sW, sH].
    Box b{static_cast<int>((W - size_ * W) / 2.0), static_cast<int>((H - size_ * H) / 2.0), static_cast<int>(size_ * W),
          static_cast<int>(size_ * H)};
    return {b, 1.0};
  }

 private:
  double size_;
  bool primed_ = false;
};

// The ground truth itself: a perfect tracker, for checking the benchmark.
class GroundTruthTracker : public Tracker {
 public:
  std::string name() const override { return "gt"; }
  void begin_sequence(const Sequence&) override { gt_.reset(); }
  void set_ground_truth(const MaybeBox& gt, int) override { gt_ = gt; }
  void prime(const cv::Mat&, const Box&) override {}
  TrackResult track(const cv::Mat&) override { return {gt_, gt_ ? 1.0 : 0.0}; }

 private:
  MaybeBox gt_;
};

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

// Perturbed ground truth. The random stream restarts at each sequence from (seed, sequence name),
// so a sequence's boxes do not depend on which sequences ran before it.
class PerturbedGtTracker : public Tracker {
 public:
  PerturbedGtTracker(double p, bool reference, uint64_t seed) : p_(p), reference_(reference), seed_(seed) {}
  std::string name() const override { return "gt_perturbed"; }
  void begin_sequence(const Sequence& seq) override {
    gt_.reset();
    rng_ = UnitRng(seed_, fnv1a(seq.name));
  }
  void set_ground_truth(const MaybeBox& gt, int) override { gt_ = gt; }
  void prime(const cv::Mat&, const Box&) override {}
  TrackResult track(const cv::Mat& frame) override {
    if (!gt_) return {};
    return {reference_ ? reference_form(*gt_, frame.cols, frame.rows) : paper_form(*gt_, frame.cols, frame.rows), 1.0};
  }

 private:
  // Paper: uniform ±p of the size in position (of the centre) and in size, clipped to the image.
  Box paper_form(const Box& g, int W, int H) {
    const double ux = 2.0 * rng_.uniform() - 1.0, uy = 2.0 * rng_.uniform() - 1.0;
    const double uw = 2.0 * rng_.uniform() - 1.0, uh = 2.0 * rng_.uniform() - 1.0;
    const double cx = g.x + g.w / 2.0 + p_ * g.w * ux;
    const double cy = g.y + g.h / 2.0 + p_ * g.h * uy;
    const double w = g.w * (1.0 + p_ * uw), h = g.h * (1.0 + p_ * uh);
    // Clip to the image, keeping at least one pixel inside it.
    auto side = [](double lo, double len, int size, int& out_lo, int& out_len) {
      int a = static_cast<int>(std::lround(lo)), b = static_cast<int>(std::lround(lo + len));
      a = std::clamp(a, 0, std::max(0, size - 1));
      b = std::clamp(b, a + 1, std::max(a + 1, size));
      out_lo = a;
      out_len = b - a;
    };
    Box r;
    side(cx - w / 2.0, w, W, r.x, r.w);
    side(cy - h / 2.0, h, H, r.y, r.h);
    return r;
  }
  // Reference (§6.3): grow by a factor in (1, 1 + p/2], shift right/down by up to p/2 of the size and
  // add the shift to the size too; each coordinate clipped to [0, W] or [0, H].
  Box reference_form(const Box& g, int W, int H) {
    const double u1 = rng_.uniform(), u2 = rng_.uniform(), u3 = rng_.uniform();
    const Box b = scale_box(g, 1.0 + p_ * 0.5 * (1.0 - u1), W, H);
    const int xs = static_cast<int>(b.w * p_ * 0.5 * (1.0 - u2));
    const int ys = static_cast<int>(b.h * p_ * 0.5 * (1.0 - u3));
    return Box{std::clamp(b.x + xs, 0, W), std::clamp(b.y + ys, 0, H), std::clamp(b.w + xs, 0, W),
               std::clamp(b.h + ys, 0, H)};
  }

  double p_;
  bool reference_;
  uint64_t seed_;
  UnitRng rng_{1, 0};
  MaybeBox gt_;
};

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string known_list() {
  std::string out;
  for (const auto& n : known_tracker_names()) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

std::vector<std::string> known_tracker_names() {
  return {"null", "center", "gt",  "gt_perturbed", "hs",    "uv",       "csrt",
          "kcf",  "mil",    "tld", "medianflow",   "mosse", "boosting", "recorded:NAME"};
}

std::unique_ptr<Tracker> make_tracker(const std::string& name, const TrackerOptions& opt) {
  const std::string n = lower(name);
  if (n.rfind(kRecordedPrefix, 0) == 0) {
    const std::string rec = name.substr(std::string(kRecordedPrefix).size());
    if (rec.empty() || rec.find('/') != std::string::npos || rec.find('\\') != std::string::npos) {
      throw UsageError(
          fmt::format("tracker '{}': the recorded tracker needs a plain file stem after 'recorded:' — "
                      "e.g. recorded:csrt reads csrt.txt beside each sequence",
                      name));
    }
    return make_recorded_tracker(rec);
  }
  if (n == "null") return std::make_unique<NullTracker>();
  if (n == "center") {
    if (!(opt.center_size > 0.0 && opt.center_size <= 1.0)) {
      throw UsageError(fmt::format("center tracker size {} is outside (0, 1] — use 0.1 (paper) or 0.2 (reference)",
                                   opt.center_size));
    }
    return std::make_unique<CenterTracker>(opt.center_size);
  }
  if (n == "gt") return std::make_unique<GroundTruthTracker>();
  if (n == "gt_perturbed") {
    if (!(opt.perturb >= 0.0 && opt.perturb < 1.0)) {
      throw UsageError(fmt::format("perturbed-GT amount {} is outside [0, 1) — use 0.4 as in the paper", opt.perturb));
    }
    return std::make_unique<PerturbedGtTracker>(opt.perturb, opt.perturb_reference, opt.seed);
  }
  if (n == "hs") return make_color_tracker(ColorSpace::kHS);
  if (n == "uv") return make_color_tracker(ColorSpace::kUV);
  if (auto t = make_opencv_tracker(n, opt.seed)) return t;
  if (n.rfind("pvm:", 0) == 0) {
    throw UsageError(
        fmt::format("tracker '{}' is a PVM snapshot tracker, made by make_pvm_tracker "
                    "(track/pvm_tracker.h), not by make_tracker",
                    name));
  }
  throw UsageError(
      fmt::format("unknown tracker '{}' — known trackers: {} (names are case-insensitive; "
                  "pvm:SNAPSHOT runs a trained model)",
                  name, known_list()));
}

}  // namespace pvm
