// A synthetic sequence for tracker tests: a textured red square moving over a textured blue-green
// background at 96×96, optionally followed by frames where it is gone.
#pragma once
#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pvm/box.h"

namespace pvm::test {

struct SyntheticSequence {
  std::vector<cv::Mat> frames;
  std::vector<MaybeBox> boxes;
};

inline SyntheticSequence moving_square(int present_frames, int absent_frames, int side = 20) {
  const int W = 96, H = 96;
  cv::RNG rng(12345);
  cv::Mat noise(H / 4, W / 4, CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, cv::Scalar(0, 0, 0), cv::Scalar(60, 60, 40));
  cv::Mat bg_tex;
  cv::resize(noise, bg_tex, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
  cv::Mat background = bg_tex + cv::Scalar(90, 110, 20);  // B, G, R: blue-green
  cv::Mat obj(side, side, CV_8UC3);
  for (int r = 0; r < side; ++r) {
    for (int c = 0; c < side; ++c) {
      // A red pattern with coarse, asymmetric brightness structure: corners for the feature trackers
      // and one clear correlation peak for the correlation filters.
      const bool bright = (r < side / 2) == (c < side / 3);
      const int v = bright ? 255 : 140;
      obj.at<cv::Vec3b>(r, c) =
          cv::Vec3b(static_cast<uint8_t>(v / 6), static_cast<uint8_t>(v / 6), static_cast<uint8_t>(v));
    }
  }
  SyntheticSequence s;
  for (int t = 0; t < present_frames + absent_frames; ++t) {
    cv::Mat f = background.clone();
    if (t < present_frames) {
      // Left to right over the frame, slowly down: about 1.5 px a frame for side 20 over 40 frames.
      const int x = 10 + t * (76 - side) / std::max(1, present_frames - 1), y = 30 + t / 2;
      obj.copyTo(f(cv::Rect(x, y, side, side)));
      s.boxes.emplace_back(Box{x, y, side, side});
    } else {
      s.boxes.emplace_back(std::nullopt);
    }
    s.frames.push_back(f);
  }
  return s;
}

}  // namespace pvm::test
