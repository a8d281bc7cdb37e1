// What the trainer steps on: a frame (model input size) and, for supervised training, the teaching
// heatmaps of that frame. Both feeds cycle forever and are positioned by a frame count, so a resumed
// run sees exactly the frames it would have seen.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pvm/frames.h"
#include "pvm/network.h"

namespace pvm {

class Feed {
 public:
  virtual ~Feed() = default;
  // The next frame (input_size² × channels, HWC) — valid until the next call.
  virtual const uint8_t* next() = 0;
  // Teaching maps of the frame last returned, or nullptr (unsupervised).
  virtual const std::vector<const float*>* teach() const { return nullptr; }
  virtual void skip_to(int64_t delivered) = 0;
  virtual std::string describe() const = 0;
  // Frames in one cycle (0: a live camera).
  virtual int64_t frames_per_cycle() const = 0;
};

// Unlabeled video: a FrameStream resized with cubic interpolation (§3.4).
std::unique_ptr<Feed> make_video_feed(const std::vector<std::string>& paths, const ModelSpec& spec);

// Labeled sequences (any dataset format) played in order and cycled: frames cubic-resized from native
// to the input size, teaching maps from the native boxes (§3.4, §5.1), precomputed once. Throws
// DataError for a path without labels.
std::unique_ptr<Feed> make_labeled_feed(const std::vector<std::string>& paths, const ModelSpec& spec,
                                        const Topology& topo);

}  // namespace pvm
