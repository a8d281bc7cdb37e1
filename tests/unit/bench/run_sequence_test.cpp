// The benchmark protocol (run_sequence) with a scripted fake tracker on synthetic PNG sequences:
// TN frames before the first GT, prime retry, the priming frame tracked, track exceptions, GT scaling,
// and OTB's one-pass evaluation.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "pvm/errors.h"
#include "pvm/network_snapshot.h"
#include "pvm/pvm_tracker.h"
#include "pvm/scoring.h"
#include "test_support.h"

namespace pvm {
namespace {

// Frame i is a uniform image of value 20·(i+1), so a tracker can tell which frame it was given.
int frame_value(const cv::Mat& m) { return static_cast<int>(std::lround(cv::mean(m)[0])); }

Sequence synthetic(const std::string& tag, int w, int h, const std::vector<MaybeBox>& boxes) {
  const std::string dir = test::temp_dir(tag);
  Sequence s;
  s.name = tag;
  s.path = dir;
  s.format = "images";
  for (size_t i = 0; i < boxes.size(); ++i) {
    const std::string f = dir + "/" + std::to_string(1000 + i) + ".png";
    const int v = 20 * static_cast<int>(i + 1);
    cv::imwrite(f, cv::Mat(h, w, CV_8UC3, cv::Scalar(v, v, v)));
    s.frame_files.push_back(f);
  }
  s.frame_count = static_cast<int>(boxes.size());
  s.width = w;
  s.height = h;
  s.labeled = true;
  s.boxes = boxes;
  s.label_file = dir + "/boxes.csv";
  return s;
}

struct Step {
  MaybeBox box;
  bool throws = false;
};

class ScriptedTracker : public Tracker {
 public:
  std::string name() const override { return "scripted"; }
  void begin_sequence(const Sequence& seq) override { begun = seq.name; }
  void set_ground_truth(const MaybeBox& gt, int frame_index) override {
    gt_indices.push_back(frame_index);
    gts.push_back(gt);
  }
  void prime(const cv::Mat& frame, const Box& box) override {
    prime_values.push_back(frame_value(frame));
    prime_sizes.push_back(frame.size());
    prime_boxes.push_back(box);
    if (prime_failures > 0) {
      --prime_failures;
      throw std::runtime_error("cannot prime");
    }
  }
  TrackResult track(const cv::Mat& frame) override {
    const size_t k = track_values.size();
    track_values.push_back(frame_value(frame));
    track_sizes.push_back(frame.size());
    if (k >= script.size()) return {};
    if (script[k].throws) throw std::runtime_error("lost");
    return {script[k].box, 1.0};
  }

  int prime_failures = 0;
  std::vector<Step> script;
  std::string begun;
  std::vector<int> gt_indices, prime_values, track_values;
  std::vector<MaybeBox> gts;
  std::vector<cv::Size> prime_sizes, track_sizes;
  std::vector<Box> prime_boxes;
};

TEST(RunSequence, PvmProtocol) {
  // Native 48x32 -> 96x96: fx = 2, fy = 3.
  //   f0, f1 absent -> TN before priming (not shown to the tracker)
  //   f2 (8,4,16,8) -> (16,12,32,24): prime throws, the GT is recorded as the output
  //   f3 (10,6,12,10) -> (20,18,24,30): prime succeeds and the frame is tracked -> (20,18,24,30)
  //   f4 (12,6,12,10) -> (24,18,24,30): track throws -> absent (FN)
  //   f5 absent: track returns (1,2,3,4) (FP)
  const Sequence seq =
      synthetic("pvm_protocol", 48, 32,
                {std::nullopt, std::nullopt, Box{8, 4, 16, 8}, Box{10, 6, 12, 10}, Box{12, 6, 12, 10}, std::nullopt});
  ScriptedTracker t;
  t.prime_failures = 1;
  t.script = {{Box{20, 18, 24, 30}}, {std::nullopt, true}, {Box{1, 2, 3, 4}}};
  const SequenceRun run = run_sequence(t, seq, Protocol::kPvm, 96);

  EXPECT_EQ(run.tracker, "scripted");
  EXPECT_EQ(run.sequence, "pvm_protocol");
  EXPECT_EQ(t.begun, "pvm_protocol");
  EXPECT_EQ(run.width, 96);
  EXPECT_EQ(run.height, 96);
  EXPECT_EQ(run.first_frame, 0);
  ASSERT_EQ(run.frames.size(), 6u);
  for (int i : {0, 1}) {
    EXPECT_FALSE(run.frames[i].gt);
    EXPECT_FALSE(run.frames[i].out);
    EXPECT_EQ(run.frames[i].seconds, 0.0);
  }
  EXPECT_EQ(run.frames[2].gt, MaybeBox(Box{16, 12, 32, 24}));
  EXPECT_EQ(run.frames[2].out, MaybeBox(Box{16, 12, 32, 24}));
  EXPECT_EQ(run.frames[2].seconds, 0.0);
  EXPECT_EQ(run.frames[3].gt, MaybeBox(Box{20, 18, 24, 30}));
  EXPECT_EQ(run.frames[3].out, MaybeBox(Box{20, 18, 24, 30}));
  EXPECT_GE(run.frames[3].seconds, 0.0);
  EXPECT_EQ(run.frames[4].gt, MaybeBox(Box{24, 18, 24, 30}));
  EXPECT_FALSE(run.frames[4].out);
  EXPECT_FALSE(run.frames[5].gt);
  EXPECT_EQ(run.frames[5].out, MaybeBox(Box{1, 2, 3, 4}));

  // Priming: tried on f2 (threw), done on f3, once; both with the scaled GT on the 96x96 frame.
  ASSERT_EQ(t.prime_values.size(), 2u);
  EXPECT_EQ(t.prime_values[0], 60);
  EXPECT_EQ(t.prime_values[1], 80);
  EXPECT_EQ(t.prime_boxes[0], (Box{16, 12, 32, 24}));
  EXPECT_EQ(t.prime_boxes[1], (Box{20, 18, 24, 30}));
  EXPECT_EQ(t.prime_sizes[1], cv::Size(96, 96));
  // Tracking: the priming frame f3 and every later frame, each after its GT was announced.
  EXPECT_EQ(t.track_values, (std::vector<int>{80, 100, 120}));
  for (const cv::Size& s : t.track_sizes) EXPECT_EQ(s, cv::Size(96, 96));
  EXPECT_EQ(t.gt_indices, (std::vector<int>{3, 4, 5}));
  EXPECT_EQ(t.gts[0], MaybeBox(Box{20, 18, 24, 30}));
  EXPECT_FALSE(t.gts[2]);

  const Metrics m = score_runs({run}, Protocol::kPvm);
  EXPECT_EQ(m.tn, 2);
  EXPECT_EQ(m.tp, 2);
  EXPECT_EQ(m.fn, 1);
  EXPECT_EQ(m.fp, 1);

  // attach_ground_truth rebuilds the same GT for a run read back without it.
  SequenceRun bare = run;
  for (FrameResult& f : bare.frames) f.gt.reset();
  bare.width = bare.height = 0;
  attach_ground_truth(bare, seq, Protocol::kPvm, 96);
  EXPECT_EQ(bare.width, 96);
  for (size_t i = 0; i < run.frames.size(); ++i) EXPECT_EQ(bare.frames[i].gt, run.frames[i].gt) << i;
}

TEST(RunSequence, OtherResolution) {
  // 48x32 -> 24x24: fx = 0.5, fy = 0.75; (10,6,12,10) -> (5, 4.5, 6, 7.5) truncated -> (5,4,6,7).
  const Sequence seq = synthetic("pvm_res24", 48, 32, {Box{10, 6, 12, 10}});
  ScriptedTracker t;
  const SequenceRun run = run_sequence(t, seq, Protocol::kPvm, 24);
  ASSERT_EQ(run.frames.size(), 1u);
  EXPECT_EQ(run.frames[0].gt, MaybeBox(Box{5, 4, 6, 7}));
  EXPECT_EQ(t.prime_sizes[0], cv::Size(24, 24));
  EXPECT_FALSE(run.frames[0].out);  // the tracker returned absent on its priming frame
}

TEST(RunSequence, OtbProtocol) {
  // Native 40x30, nothing resized. f0 has no GT (not scored, not recorded); f1 primes and its result is
  // the GT; f2..f4 are tracked. The scored frames are those of metrics_test's OtbMetricsByHand.
  const Sequence seq =
      synthetic("otb_protocol", 40, 30,
                {std::nullopt, Box{10, 10, 10, 10}, Box{10, 10, 10, 10}, Box{10, 10, 10, 10}, std::nullopt});
  ScriptedTracker t;
  t.script = {{Box{15, 10, 11, 10}}, {std::nullopt}, {Box{0, 0, 4, 4}}};
  const SequenceRun run = run_sequence(t, seq, Protocol::kOtb);
  EXPECT_EQ(run.width, 40);
  EXPECT_EQ(run.height, 30);
  EXPECT_EQ(run.first_frame, 1);
  ASSERT_EQ(run.frames.size(), 4u);
  EXPECT_EQ(run.frames[0].out, MaybeBox(Box{10, 10, 10, 10}));
  EXPECT_EQ(run.frames[0].seconds, 0.0);
  EXPECT_EQ(t.prime_values, (std::vector<int>{40}));
  EXPECT_EQ(t.prime_sizes[0], cv::Size(40, 30));
  EXPECT_EQ(t.track_values, (std::vector<int>{60, 80, 100}));
  EXPECT_EQ(t.gt_indices, (std::vector<int>{2, 3, 4}));

  const Metrics m = score_runs({run}, Protocol::kOtb);
  EXPECT_EQ(m.frames, 4);
  EXPECT_EQ(m.present, 3);
  EXPECT_EQ(m.success[0], 2.0 / 3);
  EXPECT_EQ(m.success[6], 2.0 / 3);
  EXPECT_EQ(m.success[7], 1.0 / 3);
  EXPECT_EQ(m.success[20], 0.0);
  EXPECT_NEAR(m.auc, 3.0 / 7.0, 1e-12);
  EXPECT_EQ(m.precision[5], 1.0 / 3);
  EXPECT_EQ(m.precision_at_20, 2.0 / 3);

  SequenceRun bare = run;
  for (FrameResult& f : bare.frames) f.gt.reset();
  attach_ground_truth(bare, seq, Protocol::kOtb);
  for (size_t i = 0; i < run.frames.size(); ++i) EXPECT_EQ(bare.frames[i].gt, run.frames[i].gt) << i;
}

TEST(RunSequence, Errors) {
  Sequence seq = synthetic("pvm_errors", 16, 16, {Box{1, 1, 4, 4}, Box{1, 1, 4, 4}});
  ScriptedTracker t;
  Sequence unlabeled = seq;
  unlabeled.labeled = false;
  unlabeled.boxes.clear();
  EXPECT_THROW(run_sequence(t, unlabeled, Protocol::kPvm), DataError);
  EXPECT_THROW(run_sequence(t, unlabeled, Protocol::kOtb), DataError);
  Sequence short_labels = seq;
  short_labels.boxes.pop_back();
  EXPECT_THROW(run_sequence(t, short_labels, Protocol::kPvm), DataError);
  short_labels.frame_count = 0;  // count unknown up front: found while playing
  EXPECT_THROW(run_sequence(t, short_labels, Protocol::kPvm), DataError);
  SequenceRun too_long;
  too_long.frames.resize(3);
  EXPECT_THROW(attach_ground_truth(too_long, seq, Protocol::kPvm), DataError);
}

}  // namespace
}  // namespace pvm

namespace pvm {
namespace {

// With keep_heatmaps a PVM tracker's combined heatmap is kept for every tracked frame (the annotated
// videos of `pvm bench --videos` draw it), equal to what the tracker showed after that frame.
TEST(RunSequence, KeepsThePvmHeatmapOfEveryTrackedFrame) {
  const std::string dir = test::temp_dir("runseq_heat");
  Network net(load_spec(test::source_path("model_zoo/tiny.json")), 2, 1);
  save_network(dir + "/t.pvm", net);
  const Sequence seq = synthetic("runseq_heat_seq", 40, 30, {std::nullopt, Box{5, 5, 10, 10}, Box{6, 5, 10, 10},
                                                            std::nullopt, Box{7, 6, 10, 10}});
  PvmTracker a(dir + "/t.pvm", 1, 1), b(dir + "/t.pvm", 1, 1);
  const SequenceRun with = run_sequence(a, seq, Protocol::kPvm, 24, true);
  const SequenceRun without = run_sequence(b, seq, Protocol::kPvm, 24, false);
  EXPECT_TRUE(without.heatmaps.empty());
  ASSERT_EQ(with.frames.size(), 5u);
  ASSERT_EQ(with.heatmaps.size(), with.frames.size());
  EXPECT_TRUE(with.heatmaps[0].empty());  // the TN frame before priming is not given to the tracker
  for (size_t k = 1; k < with.heatmaps.size(); ++k) {
    ASSERT_FALSE(with.heatmaps[k].empty()) << k;
    EXPECT_EQ(with.heatmaps[k].type(), CV_8U);
    EXPECT_EQ(with.heatmaps[k].cols, 24);
  }
  EXPECT_EQ(cv::norm(with.heatmaps.back(), b.last_heatmap(), cv::NORM_INF), 0.0);
  // Keeping them changes no result.
  for (size_t k = 0; k < with.frames.size(); ++k) EXPECT_EQ(with.frames[k].out, without.frames[k].out);
}

}  // namespace
}  // namespace pvm
