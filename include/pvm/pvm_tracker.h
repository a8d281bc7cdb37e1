// The PVM tracker (PVM_SPEC.md §3.5, §5.2, §5.3): a trained snapshot with learning frozen; each frame is
// resized to the model input, run for S settle steps, and the per-layer readout heatmaps are averaged
// and turned into a box.
#pragma once
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "pvm/network_snapshot.h"
#include "pvm/tracker.h"

namespace pvm {

class PvmTracker : public Tracker {
 public:
  // settle <= 0: the spec's settle_steps (paper 4, reference 1). Throws SnapshotError.
  PvmTracker(const std::string& snapshot_path, int settle = 0, int threads = 1);
  std::string name() const override { return name_; }
  void prime(const cv::Mat& frame, const Box& box) override;
  TrackResult track(const cv::Mat& frame) override;

  int64_t training_steps() const { return training_steps_; }
  // True when the snapshot says its readouts were never taught (run.readout_trained false; snapshots
  // written before December 2026 do not say, and count as taught).
  bool readout_untrained() const {
    return loaded_.run.is_object() && loaded_.run.contains("readout_trained") && !loaded_.run["readout_trained"].get<bool>();
  }
  // True when the model has no readout at all (enable_readout 0 on every layer): it tracks nothing, and
  // no training can change that.
  bool has_no_readout() const {
    for (const auto& l : loaded_.net->topology().layers)
      if (l.readout_side > 0) return false;
    return true;
  }
  int settle_steps() const { return settle_; }
  // What was loaded: the snapshot's path as given and its state hash (metadata), for provenance.
  const std::string& snapshot_path() const { return path_; }
  std::string snapshot_state_hash() const { return loaded_.meta.value("state_hash", ""); }
  // The combined heatmap of the last tracked frame (CV_8U, the frame's size) and the per-layer maps.
  const cv::Mat& last_heatmap() const { return heat_; }
  const std::vector<cv::Mat>& last_layer_maps() const { return layer_maps_; }
  const Network& network() const { return *loaded_.net; }

 private:
  LoadedNetwork loaded_;
  std::string name_;
  std::string path_;
  int settle_ = 1;
  int64_t training_steps_ = 0;
  cv::Mat input_;
  cv::Mat heat_;
  std::vector<cv::Mat> layer_maps_;
  std::vector<float> buf_;
};

}  // namespace pvm
