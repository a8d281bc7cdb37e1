// Internal constructors of the trackers make_tracker() offers (pvm/tracker.h). Split by family so
// each file stays about one thing: simple/GT baselines and recorded boxes (trackers.cpp,
// recorded_tracker.cpp), the colour-histogram CamShift trackers (color_tracker.cpp) and OpenCV's
// trackers (opencv_trackers.cpp).
#pragma once
#include <memory>
#include <string>

#include "pvm/tracker.h"

namespace pvm {

enum class ColorSpace { kHS, kUV };
// §6.3 HS / UV colour trackers: 8×8 bins of (H,S) of HSV or (U,V) of YUV, CamShift on the back-projection.
std::unique_ptr<Tracker> make_color_tracker(ColorSpace space);

// OpenCV's trackers by pvm name: csrt, kcf, mil (cv::Tracker*), tld, medianflow, mosse, boosting
// (cv::legacy::Tracker*). Returns nullptr for another name. Several of them draw from OpenCV's
// thread-local cv::theRNG(); prime() reseeds it from `seed` so a sequence's boxes do not depend on
// what ran before it in the same thread.
std::unique_ptr<Tracker> make_opencv_tracker(const std::string& lower_name, uint64_t seed);

// "recorded:NAME": the boxes of NAME.txt (TLD format) beside each sequence.
std::unique_ptr<Tracker> make_recorded_tracker(const std::string& record_name);
// Where the recorded tracker NAME looks for the boxes of `seq`: <seq.path>/NAME.txt when seq.path is
// a folder, else <folder of seq.path>/<stem of seq.path>.NAME.txt (e.g. clips/ball.mp4 ->
// clips/ball.NAME.txt).
std::string recorded_box_file(const Sequence& seq, const std::string& record_name);

}  // namespace pvm
