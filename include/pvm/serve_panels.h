// The panels of the paper's "PVM running in our software framework" figure (PVM_SPEC.md §8.2):
// input, per-layer hidden mosaics, predictions, |error|, per-layer and combined readout heatmaps
// and the tracking box, drawn into one BGR mosaic — for the dashboard and for `pvm render`.
#pragma once
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pvm/box.h"
#include "pvm/network.h"

namespace pvm {

// A copy of what the panels show, taken at a step boundary (so it can be drawn in another thread).
struct Capture {
  int64_t step = 0;
  cv::Mat frame;                               // the input the last step saw (side × side, BGR or grey)
  std::vector<std::vector<float>> hidden;      // per unit: published hidden vector
  std::vector<std::vector<float>> prediction;  // per unit: prediction of its next signal
  std::vector<std::vector<float>> signal;      // per unit: the signal the last step saw
  // Per unit: the prediction of that signal (made before the last step); empty when unknown.
  std::vector<std::vector<float>> prev_prediction;
  std::vector<cv::Mat> heatmaps;  // per layer readout heatmap (CV_32F), empty without readout
  cv::Mat combined;               // combined heatmap (CV_32F, frame size), §5.2
  MaybeBox box;                   // tracking box on `combined` (§5.3), if any
  std::vector<std::string> info;  // text lines for the info cell
};

// Copies the network's view. `frame` is the input of the last step (input_size² × channels);
// `prev_prediction` (per unit, may be null) the predictions made before that step.
Capture capture_network(const Network& net, const uint8_t* frame,
                        const std::vector<std::vector<float>>* prev_prediction);

// Per unit predictions, for keeping the ones made before a step.
void copy_predictions(const Network& net, std::vector<std::vector<float>>& out);

// The mosaic: 4 rows of 128-px cells with a title strip, columns input, L0..L(n-1), combined:
//   row 0: input | L hidden mosaics | input × heatmap ("superimposed")
//   row 1: predicted input | layer l as predicted by layer l+1 | combined readout
//   row 2: |input − prediction| | |layer l − prediction| | heatmap with the tracking box
//   row 3: info text | per-layer readouts
// Requires a capture of this topology (capture_network). BGR CV_8UC3.
cv::Mat render_panels(const Topology& topo, const ModelSpec& spec, const Capture& cap, int cell = 128);

}  // namespace pvm
