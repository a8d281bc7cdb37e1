// The PVM tracker (see pvm_tracker.h).
#include "pvm/pvm_tracker.h"

#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "track/heatmap.h"

namespace pvm {

PvmTracker::PvmTracker(const std::string& snapshot_path, int settle, int threads)
    : loaded_(load_network(snapshot_path, threads, NetworkOptions{.inference_only = true})), path_(snapshot_path) {
  Network& net = *loaded_.net;
  // §3.5: on load every learning rate is zero; forward passes and features go on.
  net.learning().frozen = true;
  settle_ = settle > 0 ? settle : net.spec().settle_steps;
  training_steps_ = net.steps_done();
  // Unique within an experiment: "final" snapshots are told apart by their folder.
  const std::filesystem::path p(snapshot_path);
  const std::string stem = p.stem().string();
  name_ = "pvm:" + (stem == "final" && p.has_parent_path() ? p.parent_path().filename().string() + "/" + stem : stem);
}

void PvmTracker::prime(const cv::Mat& frame, const Box& box) {
  // The PVM does not use the priming box: its readout was trained for the object class, and its
  // recurrent state carries over between frames and sequences (§3.5).
  (void)frame;
  (void)box;
}

TrackResult PvmTracker::track(const cv::Mat& frame) {
  Network& net = *loaded_.net;
  const ModelSpec& spec = net.spec();
  const int n = spec.input_size();
  cv::Mat src = frame;
  if (spec.input_channels == 1 && frame.channels() == 3) cv::cvtColor(frame, src, cv::COLOR_BGR2GRAY);
  if (spec.input_channels == 3 && frame.channels() == 1) cv::cvtColor(frame, src, cv::COLOR_GRAY2BGR);
  if (src.cols == n && src.rows == n) {
    src.copyTo(input_);
  } else {
    cv::resize(src, input_, cv::Size(n, n), 0, 0, cv::INTER_LINEAR);
  }
  if (!input_.isContinuous()) input_ = input_.clone();
  for (int s = 0; s < settle_; ++s) net.step(input_.data);
  // The readout published by the forward pass of the last step (the reference's
  // predicted_readout_arrays): trained against the mask of the frame that step was given.
  const auto& layers = net.topology().layers;
  layer_maps_.resize(layers.size());
  for (size_t l = 0; l < layers.size(); ++l) {
    if (layers[l].readout_side == 0) {
      layer_maps_[l] = cv::Mat();
      continue;
    }
    net.layer_heatmap(static_cast<int>(l), buf_, /*previous=*/true);
    const int side = layers[l].heatmap_side;
    layer_maps_[l] = cv::Mat(side, side, CV_32F, buf_.data()).clone();
  }
  heat_ = combine_heatmaps(layer_maps_, n, frame.cols, frame.rows, spec.compat_uint8_wrap);
  TrackResult r;
  r.box = heatmap_to_box(heat_, spec.bbox_contour);
  double mx = 0;
  cv::minMaxLoc(heat_, nullptr, &mx);
  r.score = mx / 255.0;
  return r;
}

}  // namespace pvm
