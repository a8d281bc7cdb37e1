// "recorded:NAME": replays boxes that another tool saved per sequence in TLD format (one line per
// frame, "x1,y1,x2,y2" at the native resolution, NaN for an absent target), scaled to the frames the
// benchmark passes in. Parsed by the dataset reader (read_tld_boxes), which rounds to whole pixels.
#include <fmt/format.h>

#include <filesystem>
#include <optional>

#include "pvm/errors.h"
#include "track/baselines.h"

namespace fs = std::filesystem;

namespace pvm {
namespace {

class RecordedTracker : public Tracker {
 public:
  explicit RecordedTracker(std::string record) : record_(std::move(record)) {}
  std::string name() const override { return "recorded:" + record_; }

  void begin_sequence(const Sequence& seq) override {
    const std::string file = recorded_box_file(seq, record_);
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) {
      throw DataError(
          fmt::format("recorded tracker '{}': no box file {} for sequence '{}' — run {} on that "
                      "sequence and save its boxes there (TLD format: x1,y1,x2,y2 a line, NaN when "
                      "absent), or leave recorded:{} out",
                      record_, file, seq.name, record_, record_));
    }
    // The dataset reader's TLD parser: line i is frame i; frames past the last line are absent (a
    // tracker may stop early); more lines than frames mean the file belongs to another video.
    boxes_ = read_tld_boxes(file, seq.frame_count > 0 ? seq.frame_count : -1);
    native_w_ = seq.width;
    native_h_ = seq.height;
    next_ = 0;
    told_index_.reset();
  }

  void set_ground_truth(const MaybeBox&, int frame_index) override { told_index_ = frame_index; }
  void prime(const cv::Mat&, const Box&) override {}

  TrackResult track(const cv::Mat& frame) override {
    // The frame index the benchmark announced through set_ground_truth, else one past the last.
    const int idx = told_index_ ? *told_index_ : next_;
    told_index_.reset();
    next_ = idx + 1;
    if (idx < 0 || idx >= static_cast<int>(boxes_.size()) || !boxes_[static_cast<size_t>(idx)]) return {};
    const double fx = native_w_ > 0 ? static_cast<double>(frame.cols) / native_w_ : 1.0;
    const double fy = native_h_ > 0 ? static_cast<double>(frame.rows) / native_h_ : 1.0;
    return {scale_box_to_image(*boxes_[static_cast<size_t>(idx)], fx, fy, frame.cols, frame.rows), 1.0};
  }

 private:
  std::string record_;
  std::vector<MaybeBox> boxes_;
  int native_w_ = 0, native_h_ = 0;
  int next_ = 0;
  std::optional<int> told_index_;
};

}  // namespace

std::string recorded_box_file(const Sequence& seq, const std::string& record_name) {
  const fs::path p(seq.path);
  std::error_code ec;
  if (fs::is_directory(p, ec)) return (p / (record_name + ".txt")).string();
  return (p.parent_path() / (p.stem().string() + "." + record_name + ".txt")).string();
}

std::unique_ptr<Tracker> make_recorded_tracker(const std::string& record_name) {
  return std::make_unique<RecordedTracker>(record_name);
}

}  // namespace pvm
