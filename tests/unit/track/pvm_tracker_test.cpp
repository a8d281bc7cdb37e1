// The PVM tracker: learning frozen while tracking, S settle steps per frame, heatmap at frame size.
#include <gtest/gtest.h>

#include "pvm/errors.h"
#include "pvm/network_snapshot.h"
#include "pvm/pvm_tracker.h"
#include "test_support.h"

namespace pvm {
namespace {

std::string tiny_snapshot(const std::string& tag) {
  ModelSpec s = load_spec(test::source_path("model_zoo/tiny.json"));
  Network net(s, 3, 1);
  for (auto& lr : net.learning().layer_lr) lr = 0.01;
  std::vector<uint8_t> f(static_cast<size_t>(s.input_size()) * s.input_size() * 3, 100);
  for (int t = 0; t < 20; ++t) net.step(f.data());
  std::string path = test::temp_dir(tag) + "/tiny.pvm";
  save_network(path, net);
  return path;
}

TEST(PvmTracker, FrozenSettleStepsAndHeatmapSize) {
  std::string snap = tiny_snapshot("pvmtracker");
  PvmTracker tr(snap);  // paper preset: 4 settle steps
  EXPECT_EQ(tr.settle_steps(), 4);
  EXPECT_EQ(tr.training_steps(), 20);
  const uint64_t before = tr.network().params_hash();
  cv::Mat frame(96, 96, CV_8UC3, cv::Scalar(30, 200, 60));
  tr.prime(frame, Box{10, 10, 20, 20});
  for (int i = 0; i < 3; ++i) {
    TrackResult r = tr.track(frame);
    if (r.box) {
      EXPECT_GE(r.box->x, 0);
      EXPECT_LE(r.box->x + r.box->w, 96 + r.box->w / 10 + 2);
    }
    EXPECT_GE(r.score, 0.0);
  }
  EXPECT_EQ(tr.network().steps_done(), 20 + 3 * 4);
  EXPECT_EQ(tr.network().params_hash(), before) << "tracking must not learn";
  EXPECT_EQ(tr.last_heatmap().cols, 96);
  EXPECT_EQ(tr.last_heatmap().rows, 96);
  EXPECT_EQ(tr.last_heatmap().type(), CV_8UC1);
  PvmTracker one(snap, 1);
  one.track(frame);
  EXPECT_EQ(one.network().steps_done(), 21);
  EXPECT_THROW(PvmTracker(snap + ".missing"), SnapshotError);
}

}  // namespace
}  // namespace pvm
