// Trainer feeds (see feeds.h).
#include "train/feeds.h"

#include <opencv2/imgproc.hpp>

#include <fmt/format.h>

#include "pvm/dataset.h"
#include "pvm/errors.h"
#include "pvm/teaching.h"

namespace pvm {

namespace {

class VideoFeed : public Feed {
 public:
  VideoFeed(const std::vector<std::string>& paths, const ModelSpec& spec)
      : stream_(paths, spec.input_size(), spec.input_channels, Resize::kCubic) {}
  const uint8_t* next() override {
    const cv::Mat& m = stream_.next();
    return m.data;
  }
  void skip_to(int64_t delivered) override { stream_.skip_to(delivered); }
  std::string describe() const override { return stream_.describe(); }
  int64_t frames_per_cycle() const override { return stream_.frames_per_cycle(); }

 private:
  FrameStream stream_;
};

class LabeledFeed : public Feed {
 public:
  LabeledFeed(const std::vector<std::string>& paths, const ModelSpec& spec, const Topology& topo) {
    const int n = spec.input_size();
    int sequences = 0, absent = 0;
    for (const std::string& p : paths) {
      for (const Sequence& seq : load_sequences(p)) {
        if (!seq.labeled)
          throw DataError(seq.path + ": has no labels (boxes) — supervised training needs labeled sequences "
                                     "(OTB, VOT, TLD, zip export, CSV or pvm format; see docs/datasets.md)");
        ++sequences;
        SequenceFrames frames(seq);
        cv::Mat raw, conv, small;
        int w0 = 0, h0 = 0;
        for (int i = 0; frames.next(raw); ++i) {
          // As `pvm bench` and `pvm data check`: one frame size per sequence, and no box that lies
          // entirely outside its frame (its teaching map would silently be empty).
          if (i == 0) {
            w0 = raw.cols;
            h0 = raw.rows;
          } else if (raw.cols != w0 || raw.rows != h0) {
            throw DataError(fmt::format("{}: frame {} is {}x{} but earlier frames are {}x{}; all frames of a "
                                        "sequence must have one size",
                                        seq.path, i, raw.cols, raw.rows, w0, h0));
          }
          if (i < static_cast<int>(seq.boxes.size()) && seq.boxes[i]) {
            const Box& b = *seq.boxes[i];
            if (b.w > 0 && b.h > 0 && (b.x >= raw.cols || b.y >= raw.rows || b.x + b.w <= 0 || b.y + b.h <= 0))
              throw DataError(fmt::format("{}: the box of frame {} (x,y,w,h = {},{},{},{}) lies entirely outside the "
                                          "{}x{} image — fix the label, or mark the target absent (`pvm data check` "
                                          "lists every problem)",
                                          seq.path, i, b.x, b.y, b.w, b.h, raw.cols, raw.rows));
          }
          if (spec.input_channels == 1 && raw.channels() == 3) {
            cv::cvtColor(raw, conv, cv::COLOR_BGR2GRAY);
          } else if (spec.input_channels == 3 && raw.channels() == 1) {
            cv::cvtColor(raw, conv, cv::COLOR_GRAY2BGR);
          } else {
            conv = raw;
          }
          cv::resize(conv, small, cv::Size(n, n), 0, 0, cv::INTER_CUBIC);
          frames_.push_back(small.clone());
          const MaybeBox& box = seq.boxes.at(i);
          if (!box) ++absent;
          maps_.push_back(teaching_maps(spec, topo, raw.cols, raw.rows, box));
        }
      }
    }
    if (frames_.empty()) throw DataError("the --data paths hold no labeled frames — give labeled sequences");
    ptrs_.resize(topo.layers.size());
    desc_ = fmt::format("{} labeled sequence(s), {} frames a cycle ({} without target), {}x{} {}, with teaching maps",
                        sequences, frames_.size(), absent, n, n, spec.input_channels == 1 ? "grey" : "BGR");
  }
  const uint8_t* next() override {
    const size_t i = static_cast<size_t>(delivered_++ % static_cast<int64_t>(frames_.size()));
    for (size_t l = 0; l < ptrs_.size(); ++l) ptrs_[l] = maps_[i][l].empty() ? nullptr : maps_[i][l].data();
    return frames_[i].data;
  }
  const std::vector<const float*>* teach() const override { return &ptrs_; }
  void skip_to(int64_t delivered) override { delivered_ = delivered; }
  std::string describe() const override { return desc_; }
  int64_t frames_per_cycle() const override { return static_cast<int64_t>(frames_.size()); }

 private:
  std::vector<cv::Mat> frames_;
  std::vector<std::vector<std::vector<float>>> maps_;
  std::vector<const float*> ptrs_;
  int64_t delivered_ = 0;
  std::string desc_;
};

}  // namespace

std::unique_ptr<Feed> make_video_feed(const std::vector<std::string>& paths, const ModelSpec& spec) {
  return std::make_unique<VideoFeed>(paths, spec);
}

std::unique_ptr<Feed> make_labeled_feed(const std::vector<std::string>& paths, const ModelSpec& spec,
                                        const Topology& topo) {
  return std::make_unique<LabeledFeed>(paths, spec, topo);
}

}  // namespace pvm
