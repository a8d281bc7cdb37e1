// Hand-computed checks of every metric of PVM_SPEC.md §6.2 and of the OTB variant (score_frame,
// score_runs), including TN, FP and FN frames and the concatenation of several sequences.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "pvm/scoring.h"

namespace pvm {
namespace {

FrameResult frame(MaybeBox gt, MaybeBox out, double seconds) { return {gt, out, seconds}; }

// Seven frames at 96x96 (W = H = 96):
//   f0 TN  G absent           T absent
//   f1 TP  G (10,10,20,20)    T (10,10,20,20)  centres (20,20)/(20,20): d = 0
//          A∩ = 400, IoU = 400 / (400 + 400 - 400 + 1e-5) = 0.999999975
//   f2 TP  G (10,10,20,20)    T (20,10,20,20)  centres (20,20)/(30,20): d = 10
//          w∩ = min(30,40) - max(10,20) = 10, h∩ = 20, A∩ = 200, IoU = 200 / 600.00001 = 0.33333332778
//          rel_x = -10 / (20 + 1/96), 2|rel_x| = 0.99948 (inside the box), rel_y = 0
//   f3 FN  G (50,50,10,10)    T absent
//   f4 FP  G absent           T (0,0,5,5)
//   f5 TP  G (60,60,11,11)    T (40,60,11,11)  centres (65,65)/(45,65): d = 20
//          w∩ = max(-1, min(71,51) - max(60,40)) = -1 -> empty, IoU = 0
//          2|rel_x| = 40 / (11 + 1/96) = 3.63292
//   f6 TP  G (0,0,5,5)        T (3,4,7,3)      centres (0+5//2, 0+5//2) = (2,2) / (3+7//2, 4+3//2) = (6,5):
//          d = sqrt(16 + 9) = 5; w∩ = min(5,10) - 3 = 2, h∩ = min(5,7) - 4 = 1, A∩ = 2,
//          IoU = 2 / (25 + 21 - 2 + 1e-5) = 0.0454545; 2|rel_x| = 8 / (5 + 1/96) = 1.59667,
//          2|rel_y| = 6 / (5 + 1/96) = 1.19750
// Counts: TP 4 (f1 f2 f5 f6), TN 1, FP 1, FN 1; frames 7, N_present 5 (f1 f2 f3 f5 f6).
// Success(θ_i), θ_i = i/99: f1 counts for i = 0..98 (99 values), f2 for i <= 32 (32/99 = 0.323 <
//   0.3333333278 < 33/99), f6 for i <= 4 (4/99 = 0.0404 < 0.04545 < 5/99 = 0.0505).
//   Success(0) = 3/5, Success(θ_5) = 2/5, Success(θ_33) = 1/5, Success(θ_98) = 1/5, Success(1) = 0.
//   AUC = (99 + 33 + 5) / 5 / 100 = 0.274.
// Precision(ρ) = #{TP, d < ρ} / 5 with d = 0, 10, 20, 5: P(0) = 0, P(1) = P(5) = 1/5, P(6) = P(10) = 2/5,
//   P(11) = P(20) = 3/5 (20 is not < 20), P(21) = P(50) = 4/5.
// Relative distance d/96: 0, 0.104, 0.208, 0.052: Prel(0.05) = 1/5, Prel(0.06) = 2/5, Prel(0.2) = 3/5,
//   Prel(0.21) = 4/5.
// Accuracy(φ) over 7 frames: f0 (TN) and f1 (rel 0) always; f2 from φ = 1.00; f6 from 1.60; f5 from 3.64.
//   A(0) = A(0.99) = 2/7, A(1) = A(1.59) = 3/7, A(1.60) = A(3.63) = 4/7, A(3.64) = A(10) = 5/7.
// Presence = (400/7 + 100/7 - 100/7 - 100/7 + 100) / 2 = 500/7 = 71.43.
// Mean distance over TP = (0 + 10 + 20 + 5) / 4 = 8.75 px, 8.75/96 relative.
// Time: 0 (f0 not tracked), then 0.002 ... 0.012: mean over the 6 timed frames = 0.042 / 6 = 0.007 s.
std::vector<FrameResult> seven_frames() {
  return {frame(std::nullopt, std::nullopt, 0.0),
          frame(Box{10, 10, 20, 20}, Box{10, 10, 20, 20}, 0.002),
          frame(Box{10, 10, 20, 20}, Box{20, 10, 20, 20}, 0.004),
          frame(Box{50, 50, 10, 10}, std::nullopt, 0.006),
          frame(std::nullopt, Box{0, 0, 5, 5}, 0.008),
          frame(Box{60, 60, 11, 11}, Box{40, 60, 11, 11}, 0.010),
          frame(Box{0, 0, 5, 5}, Box{3, 4, 7, 3}, 0.012)};
}

SequenceRun run_of(std::vector<FrameResult> frames, int w = 96, int h = 96) {
  // Aggregate initialisation: assigning short literals to the strings trips GCC 12's -Wrestrict false positive.
  return SequenceRun{std::string("t"), std::string("s"), w, h, 0, std::move(frames)};
}

TEST(ScoreFrame, ClassesDistancesAndIouByHand) {
  const auto f = seven_frames();
  const double inf = std::numeric_limits<double>::infinity();

  FrameScore s = score_frame(f[0], 96, 96, Protocol::kPvm);
  EXPECT_EQ(s.cls, FrameClass::kTrueNegative);
  EXPECT_EQ(s.iou, 0.0);
  EXPECT_EQ(s.rel_x, 0.0);
  EXPECT_EQ(s.rel_y, 0.0);
  EXPECT_LT(s.dist_px, 0.0);

  s = score_frame(f[1], 96, 96, Protocol::kPvm);
  EXPECT_EQ(s.cls, FrameClass::kTruePositive);
  EXPECT_DOUBLE_EQ(s.iou, 400.0 / (400.0 + 400.0 - 400.0 + 1e-5));
  EXPECT_EQ(s.dist_px, 0.0);

  s = score_frame(f[2], 96, 96, Protocol::kPvm);
  EXPECT_DOUBLE_EQ(s.iou, 200.0 / (400.0 + 400.0 - 200.0 + 1e-5));
  EXPECT_EQ(s.dist_px, 10.0);
  EXPECT_DOUBLE_EQ(s.dist_rel, 10.0 / 96.0);
  EXPECT_DOUBLE_EQ(s.rel_x, -10.0 / (20.0 + 1.0 / 96.0));
  EXPECT_EQ(s.rel_y, 0.0);

  s = score_frame(f[3], 96, 96, Protocol::kPvm);
  EXPECT_EQ(s.cls, FrameClass::kFalseNegative);
  EXPECT_EQ(s.iou, 0.0);
  EXPECT_EQ(s.rel_x, inf);
  s = score_frame(f[4], 96, 96, Protocol::kPvm);
  EXPECT_EQ(s.cls, FrameClass::kFalsePositive);
  EXPECT_EQ(s.rel_y, inf);

  s = score_frame(f[5], 96, 96, Protocol::kPvm);
  EXPECT_EQ(s.cls, FrameClass::kTruePositive);
  EXPECT_EQ(s.iou, 0.0);
  EXPECT_EQ(s.dist_px, 20.0);

  s = score_frame(f[6], 96, 96, Protocol::kPvm);
  EXPECT_EQ(s.dist_px, 5.0);
  EXPECT_DOUBLE_EQ(s.iou, 2.0 / (25.0 + 21.0 - 2.0 + 1e-5));
  EXPECT_DOUBLE_EQ(s.rel_x, -4.0 / (5.0 + 1.0 / 96.0));
  EXPECT_DOUBLE_EQ(s.rel_y, -3.0 / (5.0 + 1.0 / 96.0));
}

void expect_seven_frame_metrics(const Metrics& m) {
  EXPECT_EQ(m.frames, 7);
  EXPECT_EQ(m.present, 5);
  EXPECT_EQ(m.tp, 4);
  EXPECT_EQ(m.tn, 1);
  EXPECT_EQ(m.fp, 1);
  EXPECT_EQ(m.fn, 1);

  ASSERT_EQ(m.success_thresholds.size(), 100u);
  ASSERT_EQ(m.success.size(), 100u);
  EXPECT_EQ(m.success_thresholds[0], 0.0);
  EXPECT_EQ(m.success_thresholds[99], 1.0);
  EXPECT_DOUBLE_EQ(m.success_thresholds[33], 1.0 / 3.0);
  EXPECT_EQ(m.success[0], 3.0 / 5);
  EXPECT_EQ(m.success[4], 3.0 / 5);
  EXPECT_EQ(m.success[5], 2.0 / 5);
  EXPECT_EQ(m.success[32], 2.0 / 5);
  EXPECT_EQ(m.success[33], 1.0 / 5);
  EXPECT_EQ(m.success[98], 1.0 / 5);
  EXPECT_EQ(m.success[99], 0.0);
  EXPECT_NEAR(m.auc, 0.274, 1e-12);

  ASSERT_EQ(m.precision_thresholds.size(), 51u);
  EXPECT_EQ(m.precision[0], 0.0);
  EXPECT_EQ(m.precision[1], 1.0 / 5);
  EXPECT_EQ(m.precision[5], 1.0 / 5);
  EXPECT_EQ(m.precision[6], 2.0 / 5);
  EXPECT_EQ(m.precision[10], 2.0 / 5);
  EXPECT_EQ(m.precision[11], 3.0 / 5);
  EXPECT_EQ(m.precision[20], 3.0 / 5);
  EXPECT_EQ(m.precision[21], 4.0 / 5);
  EXPECT_EQ(m.precision[50], 4.0 / 5);
  EXPECT_EQ(m.precision_at_20, 3.0 / 5);

  ASSERT_EQ(m.rel_precision_thresholds.size(), 51u);
  EXPECT_EQ(m.rel_precision_thresholds[20], 0.2);
  EXPECT_EQ(m.rel_precision[5], 1.0 / 5);
  EXPECT_EQ(m.rel_precision[6], 2.0 / 5);
  EXPECT_EQ(m.rel_precision[20], 3.0 / 5);
  EXPECT_EQ(m.rel_precision[21], 4.0 / 5);
  EXPECT_EQ(m.rel_precision_at_02, 3.0 / 5);

  ASSERT_EQ(m.accuracy_thresholds.size(), 1001u);
  EXPECT_EQ(m.accuracy_thresholds[100], 1.0);
  EXPECT_EQ(m.accuracy_thresholds[1000], 10.0);
  EXPECT_EQ(m.accuracy[0], 2.0 / 7);
  EXPECT_EQ(m.accuracy[99], 2.0 / 7);
  EXPECT_EQ(m.accuracy[100], 3.0 / 7);
  EXPECT_EQ(m.accuracy[159], 3.0 / 7);
  EXPECT_EQ(m.accuracy[160], 4.0 / 7);
  EXPECT_EQ(m.accuracy[363], 4.0 / 7);
  EXPECT_EQ(m.accuracy[364], 5.0 / 7);
  EXPECT_EQ(m.accuracy[1000], 5.0 / 7);
  EXPECT_EQ(m.accuracy_at_1, 3.0 / 7);

  EXPECT_NEAR(m.presence_score, 500.0 / 7.0, 1e-12);
  EXPECT_EQ(m.mean_distance_px, 8.75);
  EXPECT_NEAR(m.mean_distance_rel, 8.75 / 96.0, 1e-15);
  EXPECT_NEAR(m.mean_seconds_per_frame, 0.007, 1e-15);
  EXPECT_NEAR(m.mean_seconds_per_pixel, 0.007 / (96.0 * 96.0), 1e-18);
}

TEST(ScoreRuns, PvmMetricsByHand) { expect_seven_frame_metrics(score_runs({run_of(seven_frames())}, Protocol::kPvm)); }

TEST(ScoreRuns, SequencesAreConcatenated) {
  const auto f = seven_frames();
  SequenceRun a = run_of({f[0], f[1], f[2]});
  SequenceRun b = run_of({f[3], f[4], f[5], f[6]});
  expect_seven_frame_metrics(score_runs({a, b}, Protocol::kPvm));
}

TEST(ScoreRuns, AllRightAndAllWrong) {
  // Two TN and two exact TP frames: everything right, presence 100.
  SequenceRun right = run_of({frame(std::nullopt, std::nullopt, 0), frame(std::nullopt, std::nullopt, 0),
                              frame(Box{1, 1, 9, 9}, Box{1, 1, 9, 9}, 0), frame(Box{1, 1, 9, 9}, Box{1, 1, 9, 9}, 0)});
  Metrics m = score_runs({right}, Protocol::kPvm);
  EXPECT_EQ(m.presence_score, 100.0);
  EXPECT_EQ(m.accuracy_at_1, 1.0);
  EXPECT_EQ(m.accuracy[0], 1.0);
  EXPECT_EQ(m.precision_at_20, 1.0);
  EXPECT_EQ(m.success[98], 1.0);
  EXPECT_EQ(m.mean_seconds_per_frame, 0.0);  // nothing timed
  // One FP and one FN: everything wrong, presence 0; no frame timed.
  SequenceRun wrong = run_of({frame(std::nullopt, Box{0, 0, 4, 4}, 0), frame(Box{0, 0, 4, 4}, std::nullopt, 0)});
  m = score_runs({wrong}, Protocol::kPvm);
  EXPECT_EQ(m.presence_score, 0.0);
  EXPECT_EQ(m.accuracy[1000], 0.0);
  EXPECT_EQ(m.precision[50], 0.0);
  EXPECT_EQ(m.auc, 0.0);
  // Only absent frames: N_present = 0 gives 0, not NaN.
  m = score_runs({run_of({frame(std::nullopt, std::nullopt, 0)})}, Protocol::kPvm);
  EXPECT_EQ(m.present, 0);
  EXPECT_EQ(m.auc, 0.0);
  EXPECT_EQ(m.precision_at_20, 0.0);
  EXPECT_EQ(m.accuracy_at_1, 1.0);
  // No runs at all.
  m = score_runs({}, Protocol::kPvm);
  EXPECT_EQ(m.frames, 0);
  EXPECT_EQ(m.success.size(), 100u);
}

// OTB, four scored frames at native 40x30:
//   f0 G (10,10,10,10) T = G (the initialisation frame)  overlap 1, centre error 0
//   f1 G (10,10,10,10) T (15,10,11,10): iw = min(20,26) - 15 = 5, ih = 10, A∩ = 50,
//      overlap = 50 / (100 + 110 - 50) = 0.3125; centres 15 / 15 + 5.5 = 20.5 -> error 5.5
//   f2 G (10,10,10,10) T absent: overlap 0, a precision miss
//   f3 G absent       T (0,0,4,4): left out of success and precision (an FP for presence)
// N_present = 3. Success(i/20): f0 for i = 0..19 (20), f1 for i <= 6 (0.30 < 0.3125 < 0.35): 7.
//   S(0) = S(0.3) = 2/3, S(0.35) = S(0.95) = 1/3, S(1) = 0; AUC = (20 + 7) / 3 / 21 = 3/7.
// Precision (error <= ρ): P(0) = P(5) = 1/3, P(6) = P(20) = P(50) = 2/3.
std::vector<FrameResult> otb_frames() {
  return {frame(Box{10, 10, 10, 10}, Box{10, 10, 10, 10}, 0.0), frame(Box{10, 10, 10, 10}, Box{15, 10, 11, 10}, 0.01),
          frame(Box{10, 10, 10, 10}, std::nullopt, 0.01), frame(std::nullopt, Box{0, 0, 4, 4}, 0.01)};
}

void expect_otb_metrics(const Metrics& m) {
  EXPECT_EQ(m.frames, 4);
  EXPECT_EQ(m.present, 3);
  EXPECT_EQ(m.tp, 2);
  EXPECT_EQ(m.fn, 1);
  EXPECT_EQ(m.fp, 1);
  EXPECT_EQ(m.tn, 0);
  ASSERT_EQ(m.success_thresholds.size(), 21u);
  EXPECT_EQ(m.success_thresholds[1], 0.05);
  EXPECT_EQ(m.success_thresholds[20], 1.0);
  EXPECT_EQ(m.success[0], 2.0 / 3);
  EXPECT_EQ(m.success[6], 2.0 / 3);
  EXPECT_EQ(m.success[7], 1.0 / 3);
  EXPECT_EQ(m.success[19], 1.0 / 3);
  EXPECT_EQ(m.success[20], 0.0);
  EXPECT_NEAR(m.auc, 3.0 / 7.0, 1e-12);
  EXPECT_EQ(m.precision[0], 1.0 / 3);
  EXPECT_EQ(m.precision[5], 1.0 / 3);
  EXPECT_EQ(m.precision[6], 2.0 / 3);
  EXPECT_EQ(m.precision_at_20, 2.0 / 3);
  EXPECT_EQ(m.precision[50], 2.0 / 3);
  EXPECT_EQ(m.mean_distance_px, (0.0 + 5.5) / 2);
}

TEST(ScoreRuns, OtbMetricsByHand) {
  const SequenceRun r = run_of(otb_frames(), 40, 30);
  const FrameScore s = score_frame(r.frames[1], 40, 30, Protocol::kOtb);
  EXPECT_EQ(s.iou, 0.3125);
  EXPECT_EQ(s.dist_px, 5.5);
  EXPECT_EQ(score_frame(r.frames[0], 40, 30, Protocol::kOtb).iou, 1.0);
  expect_otb_metrics(score_runs({r}, Protocol::kOtb));
}

TEST(MetricDefinitions, OneParagraphPerMetric) {
  for (Protocol p : {Protocol::kPvm, Protocol::kOtb}) {
    const std::string d = metric_definitions(p);
    for (const char* word : {"Success(theta)", "AUC", "Precision(rho)", "Accuracy(phi)", "presence score", "Time"}) {
      EXPECT_NE(d.find(word), std::string::npos) << word;
    }
  }
  EXPECT_NE(metric_definitions(Protocol::kPvm).find("linspace(0, 1, 100)"), std::string::npos);
  EXPECT_NE(metric_definitions(Protocol::kOtb).find("21"), std::string::npos);
}

}  // namespace
}  // namespace pvm
