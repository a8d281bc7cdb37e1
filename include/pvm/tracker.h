// The tracker interface and the factory of every tracker pvm benchmarks (PVM_SPEC.md §6.3; DESIGN.md
// "small stable interfaces at the edges").
#pragma once
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pvm/box.h"
#include "pvm/dataset.h"

namespace pvm {

struct TrackResult {
  MaybeBox box;        // nullopt = the tracker says the target is absent
  double score = 0.0;  // confidence, tracker-specific scale
};

// A single-object tracker. Frames are BGR uint8 at the benchmark resolution.
class Tracker {
 public:
  virtual ~Tracker() = default;
  virtual std::string name() const = 0;
  // Called before each sequence (recorded trackers load that sequence's file; GT-based baselines
  // get the ground truth through set_ground_truth). Clears the box, not learned state.
  virtual void begin_sequence(const Sequence& seq) { (void)seq; }
  // The ground truth of the frame about to be tracked (only baselines that cheat use it).
  virtual void set_ground_truth(const MaybeBox& gt, int frame_index) {
    (void)gt;
    (void)frame_index;
  }
  virtual void prime(const cv::Mat& frame, const Box& box) = 0;
  virtual TrackResult track(const cv::Mat& frame) = 0;
};

// Options the factory needs beyond the name.
struct TrackerOptions {
  double center_size = 0.1;   // center baseline box fraction (paper 0.1, reference 0.2)
  bool perturb_reference = false;  // perturbed-GT baseline in the reference's form
  double perturb = 0.4;
  uint64_t seed = 1;          // for randomized baselines
};

// Makes a tracker from its name: null, center, gt_perturbed, hs, uv, csrt, kcf, mil, tld, medianflow,
// mosse, boosting, recorded:NAME (per-frame boxes from NAME.txt beside each sequence, TLD format).
// "pvm:SNAP" is made by make_pvm_tracker (track/pvm_tracker.h). Throws UsageError for an unknown name
// (listing the known ones).
std::unique_ptr<Tracker> make_tracker(const std::string& name, const TrackerOptions& opt = {});
std::vector<std::string> known_tracker_names();

}  // namespace pvm
