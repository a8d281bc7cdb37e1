// Per-frame classification and the aggregate metrics of PVM_SPEC.md §6.2, plus the OTB toolkit's
// one-pass-evaluation variant (native resolution, 21 overlap thresholds, centre error <= ρ).
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "pvm/box.h"
#include "pvm/errors.h"
#include "pvm/scoring.h"

namespace pvm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// numpy.linspace(0, 1, 100): i * step, the last point set to the end exactly.
std::vector<double> linspace01(int n) {
  std::vector<double> v(n);
  const double step = 1.0 / (n - 1);
  for (int i = 0; i < n; ++i) v[i] = i * step;
  v[n - 1] = 1.0;
  return v;
}

// i / den for i = 0..count-1 (correctly rounded, so 100/100.0 == 1.0 and 20/100.0 == 0.2).
std::vector<double> steps(int count, double den) {
  std::vector<double> v(count);
  for (int i = 0; i < count; ++i) v[i] = i / den;
  return v;
}

// OTB's calcRectInt overlap: pixel-inclusive rectangles, which is the plain intersection over union.
double otb_overlap(const Box& a, const Box& b) {
  const long iw = std::max(0, std::min(a.x + a.w, b.x + b.w) - std::max(a.x, b.x));
  const long ih = std::max(0, std::min(a.y + a.h, b.y + b.h) - std::max(a.y, b.y));
  const double inter = static_cast<double>(iw * ih);
  const double uni = static_cast<double>(a.area()) + static_cast<double>(b.area()) - inter;
  return uni > 0 ? inter / uni : 0.0;
}

}  // namespace

FrameScore score_frame(const FrameResult& f, int width, int height, Protocol protocol) {
  if (width <= 0 || height <= 0) {
    throw DataError("score_frame: the scoring resolution is " + std::to_string(width) + "x" + std::to_string(height) +
                    "; set SequenceRun::width/height (attach_ground_truth does) before scoring");
  }
  FrameScore s;
  if (!f.gt && !f.out) {
    s.cls = FrameClass::kTrueNegative;
    return s;
  }
  if (!f.gt || !f.out) {
    s.cls = f.gt ? FrameClass::kFalseNegative : FrameClass::kFalsePositive;
    s.rel_x = s.rel_y = kInf;
    return s;
  }
  s.cls = FrameClass::kTruePositive;
  const Box& g = *f.gt;
  const Box& t = *f.out;
  double dx = 0, dy = 0;
  if (protocol == Protocol::kPvm) {
    int cxg, cyg, cxt, cyt;
    box_center(g, cxg, cyg);
    box_center(t, cxt, cyt);
    dx = cxg - cxt;
    dy = cyg - cyt;
    s.iou = box_iou(g, t);
  } else {
    // OTB: centre = x + (w − 1)/2; the −1 cancels in the difference.
    dx = (g.x + g.w / 2.0) - (t.x + t.w / 2.0);
    dy = (g.y + g.h / 2.0) - (t.y + t.h / 2.0);
    s.iou = otb_overlap(g, t);
  }
  s.dist_px = std::sqrt(dx * dx + dy * dy);
  const double rx = dx / width, ry = dy / height;
  s.dist_rel = std::sqrt(rx * rx + ry * ry);
  s.rel_x = dx / (g.w + 1.0 / width);
  s.rel_y = dy / (g.h + 1.0 / height);
  return s;
}

Metrics score_runs(const std::vector<SequenceRun>& runs, Protocol protocol) {
  const bool otb = protocol == Protocol::kOtb;
  Metrics m;
  m.success_thresholds = otb ? steps(21, 20.0) : linspace01(100);
  m.precision_thresholds = steps(51, 1.0);
  m.rel_precision_thresholds = steps(51, 100.0);
  m.accuracy_thresholds = steps(1001, 100.0);
  std::vector<long> success_n(m.success_thresholds.size(), 0), precision_n(m.precision_thresholds.size(), 0),
      rel_precision_n(m.rel_precision_thresholds.size(), 0), accuracy_n(m.accuracy_thresholds.size(), 0);
  double dist_px_sum = 0, dist_rel_sum = 0, seconds_sum = 0, seconds_per_pixel_sum = 0;
  long timed = 0;

  for (const SequenceRun& run : runs) {
    for (const FrameResult& f : run.frames) {
      const FrameScore s = score_frame(f, run.width, run.height, protocol);
      ++m.frames;
      if (f.gt) ++m.present;
      if (f.seconds > 0) {
        ++timed;
        seconds_sum += f.seconds;
        seconds_per_pixel_sum += f.seconds / (static_cast<double>(run.width) * run.height);
      }
      switch (s.cls) {
        case FrameClass::kTruePositive:
          ++m.tp;
          break;
        case FrameClass::kTrueNegative:
          ++m.tn;
          break;
        case FrameClass::kFalsePositive:
          ++m.fp;
          break;
        case FrameClass::kFalseNegative:
          ++m.fn;
          break;
      }
      for (size_t i = 0; i < m.success_thresholds.size(); ++i) {
        if (s.iou > m.success_thresholds[i]) ++success_n[i];
      }
      for (size_t i = 0; i < m.accuracy_thresholds.size(); ++i) {
        const double phi = m.accuracy_thresholds[i];
        if (2 * std::abs(s.rel_x) <= phi && 2 * std::abs(s.rel_y) <= phi) ++accuracy_n[i];
      }
      if (s.cls != FrameClass::kTruePositive) continue;
      dist_px_sum += s.dist_px;
      dist_rel_sum += s.dist_rel;
      for (size_t i = 0; i < m.precision_thresholds.size(); ++i) {
        const double rho = m.precision_thresholds[i];
        if (otb ? s.dist_px <= rho : s.dist_px < rho) ++precision_n[i];
      }
      for (size_t i = 0; i < m.rel_precision_thresholds.size(); ++i) {
        const double rho = m.rel_precision_thresholds[i];
        if (otb ? s.dist_rel <= rho : s.dist_rel < rho) ++rel_precision_n[i];
      }
    }
  }

  // With no GT frame (or no frame) a ratio has no meaning; 0 keeps the report numeric.
  auto ratio = [](long n, long d) { return d > 0 ? static_cast<double>(n) / static_cast<double>(d) : 0.0; };
  auto curve = [&](const std::vector<long>& n, long d) {
    std::vector<double> c(n.size());
    for (size_t i = 0; i < n.size(); ++i) c[i] = ratio(n[i], d);
    return c;
  };
  m.success = curve(success_n, m.present);
  m.precision = curve(precision_n, m.present);
  m.rel_precision = curve(rel_precision_n, m.present);
  m.accuracy = curve(accuracy_n, m.frames);
  double auc = 0;
  for (double v : m.success) auc += v;
  m.auc = auc / static_cast<double>(m.success.size());
  m.precision_at_20 = m.precision[20];
  m.rel_precision_at_02 = m.rel_precision[20];
  m.accuracy_at_1 = m.accuracy[100];
  if (m.frames > 0) {
    const double n = m.frames;
    m.presence_score = (100.0 * m.tp / n + 100.0 * m.tn / n - 100.0 * m.fp / n - 100.0 * m.fn / n + 100.0) / 2.0;
  }
  if (m.tp > 0) {
    m.mean_distance_px = dist_px_sum / m.tp;
    m.mean_distance_rel = dist_rel_sum / m.tp;
  }
  if (timed > 0) {
    m.mean_seconds_per_frame = seconds_sum / static_cast<double>(timed);
    m.mean_seconds_per_pixel = seconds_per_pixel_sum / static_cast<double>(timed);
  }
  return m;
}

std::string metric_definitions(Protocol protocol, int resolution) {
  const std::string side = fmt::format("{}x{}", resolution, resolution);
  std::string s;
  if (protocol == Protocol::kPvm) {
    s += "Protocol (PVM, PVM_SPEC.md 6.1): every frame is resized to " + side +
         " (bilinear) and the ground truth (GT) box "
         "is scaled with it. Frames before the first GT box are recorded as absent for GT and tracker. The first "
         "frame with a GT box primes the tracker (if priming fails the GT is recorded as the output and priming is "
         "retried on the next frame); the priming frame and every later frame are tracked. All frames count.\n\n";
    s += "Frame classes: TP = GT box and tracker box; TN = neither; FP = tracker box without GT; FN = GT box "
         "without tracker box. N_present = number of frames with a GT box. For TP frames the centre of a box is "
         "(x + w//2, y + h//2) with integer floor division, dist_px is the Euclidean distance of the centres, "
         "dist_rel the distance of the centres with x divided by the image width W and y by the height H, and "
         "IoU = A_int / (A_G + A_T - A_int + 1e-5) where the intersection width is max(-1, min(x1+w1, x2+w2) - "
         "max(x1, x2)) (same for height) and a negative width or height makes the intersection empty. Non-TP "
         "frames have IoU 0 and no distance.\n\n";
    s += "Success(theta) = #{frames with IoU > theta} / N_present for theta = linspace(0, 1, 100). AUC = the sum of "
         "the 100 Success values / 100.\n\n";
    s += "Precision(rho) = #{TP frames with dist_px < rho} / N_present for rho = 0, 1, ..., 50 pixels at " + side +
         ", reported at rho = 20 (P@20). Frames with the target present but no tracker box count as misses. Relative "
         "precision is the same with dist_rel < rho for rho = 0, 0.01, ..., 0.5, reported at 0.2.\n\n";
    s += "Accuracy(phi) = fraction of ALL frames where 2|rel_x| <= phi and 2|rel_y| <= phi, with rel = ((cxG - "
         "cxT) / (wG + 1/W), (cyG - cyT) / (hG + 1/H)) for TP frames, rel = (0, 0) for TN frames (always right) "
         "and rel = (inf, inf) for FP and FN frames (always wrong); phi = 0, 0.01, ..., 10, reported at phi = 1 "
         "(A@1: the tracker centre lies in the GT box, or the target is correctly reported absent).\n\n";
    s += "Presence: TP%, TN%, FP% and FN% of all frames; presence score = (TP% + TN% - FP% - FN% + 100) / 2, "
         "from 0 (all wrong) to 100 (all right). Mean distance = mean dist_px (and dist_rel) over TP frames.\n\n";
  } else {
    s += "Protocol (OTB one-pass evaluation): frames at native resolution. The run starts at the first frame "
         "with a ground truth (GT) box, which primes the tracker and whose output is the priming box itself; "
         "every later frame is tracked. Frames before it are not scored. N_present = number of scored frames "
         "with a GT box; frames without a GT box are left out of Success and Precision.\n\n";
    s += "Overlap = A_int / (A_G + A_T - A_int) with the plain intersection of the two boxes (OTB calcRectInt); "
         "0 when the tracker gives no box. Centre = (x + w/2, y + h/2) in floating point (OTB's x + (w-1)/2 "
         "gives the same differences); centre error = Euclidean distance of the centres in native pixels.\n\n";
    s += "Success(theta) = #{frames with overlap > theta} / N_present for theta = 0, 0.05, ..., 1 (21 "
         "thresholds). AUC = the mean of the 21 Success values.\n\n";
    s += "Precision(rho) = #{frames with a tracker box and centre error <= rho} / N_present for rho = 0, 1, ..., "
         "50 native pixels, reported at rho = 20 (P@20). Frames with a GT box but no tracker box count as misses. "
         "Relative precision uses the centre error with x divided by the width and y by the height, for rho = 0, "
         "0.01, ..., 0.5, reported at 0.2.\n\n";
    s += "Accuracy and presence are not OTB metrics; they are computed over the scored frames with the PVM rules: "
         "Accuracy(phi) = fraction of scored frames where 2|rel_x| <= phi and 2|rel_y| <= phi, rel = ((cxG - cxT) "
         "/ (wG + 1/W), (cyG - cyT) / (hG + 1/H)), TN always right, FP and FN always wrong, reported at phi = 1; "
         "presence score = (TP% + TN% - FP% - FN% + 100) / 2.\n\n";
  }
  s += "Time: mean wall time of one track() call over the tracked frames (frames with a recorded time), in "
       "seconds per frame (reported as ms per frame) and seconds per pixel of the scoring resolution.\n";
  return s;
}

}  // namespace pvm
