// "recorded:NAME": replays boxes that another tool saved per sequence in TLD format (one line per
// frame, "x1,y1,x2,y2" at the native resolution, NaN for an absent target), scaled to the frames the
// benchmark passes in. The parser is local on purpose: the format is four numbers a line.
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>

#include "pvm/errors.h"
#include "track/baselines.h"

namespace fs = std::filesystem;

namespace pvm {
namespace {

struct BoxD {
  double x, y, w, h;
};

std::string trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

bool is_nan_word(const std::string& f) {
  std::string l = f;
  std::transform(l.begin(), l.end(), l.begin(), [](unsigned char c) { return std::tolower(c); });
  return l == "nan" || l == "-nan" || l == "+nan";
}

// Splits on commas, or on blanks when the line has no comma.
std::vector<std::string> fields_of(const std::string& line) {
  std::vector<std::string> out;
  const bool commas = line.find(',') != std::string::npos;
  std::string cur;
  for (char c : line) {
    const bool sep = commas ? c == ',' : std::isspace(static_cast<unsigned char>(c)) != 0;
    if (sep) {
      if (commas || !cur.empty()) out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (commas || !cur.empty()) out.push_back(trim(cur));
  return out;
}

std::vector<std::optional<BoxD>> parse_recorded_boxes(const std::string& file) {
  std::ifstream in(file);
  if (!in) {
    throw DataError(fmt::format("cannot read recorded boxes {} — check its permissions", file));
  }
  std::vector<std::optional<BoxD>> boxes;
  std::string line;
  int lineno = 0, blank_at = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const std::string t = trim(line);
    if (t.empty()) {
      if (blank_at == 0) blank_at = lineno;
      continue;
    }
    if (blank_at > 0) {
      throw DataError(
          fmt::format("{}:{}: blank line inside the boxes — write NaN,NaN,NaN,NaN for a frame "
                      "without target",
                      file, blank_at));
    }
    const auto f = fields_of(t);
    if (f.size() != 4) {
      throw DataError(
          fmt::format("{}:{}: '{}' has {} fields — expected x1,y1,x2,y2 (TLD format), or "
                      "NaN,NaN,NaN,NaN when the target is absent",
                      file, lineno, t, f.size()));
    }
    bool absent = false;
    double v[4];
    for (int i = 0; i < 4; ++i) {
      if (is_nan_word(f[i])) {
        absent = true;
        continue;
      }
      const char* b = f[i].data();
      const char* e = b + f[i].size();
      if (b != e && *b == '+') ++b;
      auto [p, ec] = std::from_chars(b, e, v[i]);
      if (ec != std::errc() || p != e || !std::isfinite(v[i])) {
        throw DataError(fmt::format("{}:{}: field {} '{}' is not a number — expected x1,y1,x2,y2 (TLD format)", file,
                                    lineno, i + 1, f[i]));
      }
    }
    if (absent) {
      boxes.emplace_back(std::nullopt);
      continue;
    }
    if (v[2] < v[0] || v[3] < v[1]) {
      throw DataError(
          fmt::format("{}:{}: box '{}' has x2 < x1 or y2 < y1 — TLD lines are x1,y1,x2,y2 (corners, "
                      "not width/height); write NaN,NaN,NaN,NaN for an absent target",
                      file, lineno, t));
    }
    boxes.emplace_back(BoxD{v[0], v[1], v[2] - v[0], v[3] - v[1]});
  }
  return boxes;
}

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
    boxes_ = parse_recorded_boxes(file);
    // Line i is frame i; frames past the last line are absent (a tracker may stop early), but more
    // lines than frames mean the file belongs to another video.
    if (seq.frame_count > 0 && static_cast<int>(boxes_.size()) > seq.frame_count) {
      throw DataError(
          fmt::format("{} has {} box lines but sequence '{}' has {} frames — line i is frame i; is "
                      "this the output for another video?",
                      file, boxes_.size(), seq.name, seq.frame_count));
    }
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
    const BoxD& b = *boxes_[static_cast<size_t>(idx)];
    const double fx = native_w_ > 0 ? static_cast<double>(frame.cols) / native_w_ : 1.0;
    const double fy = native_h_ > 0 ? static_cast<double>(frame.rows) / native_h_ : 1.0;
    // As scale_box_to_image, from the unrounded recorded values.
    auto ct = [](double v, int hi) { return static_cast<int>(std::trunc(std::clamp(v, 0.0, double(hi)))); };
    Box r{ct(b.x * fx, frame.cols), ct(b.y * fy, frame.rows), ct(b.w * fx, frame.cols), ct(b.h * fy, frame.rows)};
    return {r, 1.0};
  }

 private:
  std::string record_;
  std::vector<std::optional<BoxD>> boxes_;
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
