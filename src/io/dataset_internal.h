// Private pieces shared by the dataset readers (dataset*.cpp): label parsers that report every problem
// with its line, the folder scan that finds sequences, and a frame player that reports (rather than
// throws on) an unreadable frame, so that `pvm data check` can go on after the first problem.
#pragma once
#include <zip.h>

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "pvm/dataset.h"

namespace pvm::dataset_detail {

// How a label file is written (docs/datasets.md).
enum class LabelFormat {
  kOtb,  // x,y,w,h 1-based; comma, tab or whitespace separated
  kVot,  // 8 numbers (polygon) or 4 (x,y,w,h); NaN = absent
  kTld,  // x1,y1,x2,y2[,confidence]; NaN = absent
  kZip,  // "x, y, w, h" 0-based; negative w/h (-1,-1,-1,-1) = absent
  kCsv,  // frame,x,y,w,h or x,y,w,h, optional header; empty fields / "absent" / NaN = absent
};

// One label row that parsed.
struct LabelRow {
  int line = 0;      // 1-based line in the label file
  int frame = 0;     // 0-based frame it labels
  std::string text;  // the line as written, for messages
  MaybeBox box;      // pvm convention (0-based); w or h may be <= 0 (checked later); nullopt = absent
};

// A line that could not be used.
struct LabelProblem {
  int line = 0;
  std::string message;  // cause and fix, without the "file:line: " prefix
};

struct ParsedLabels {
  std::string file;  // for messages ("a.zip:seq/groundtruth_rect.0.txt" inside a zip)
  std::vector<LabelRow> rows;
  std::vector<LabelProblem> problems;  // unparsable lines, blank lines between labels, bad frame numbers
  int label_lines = 0;                 // lines up to the last non-blank one (trailing blank lines are not labels)
  bool frame_indexed = false;          // CSV with a frame column: rows say which frame they label
};

ParsedLabels parse_labels(LabelFormat format, const std::string& file, const std::string& text);

// Reads a whole file into `out`; false when it cannot be opened.
bool read_text_file(const std::string& path, std::string& out);

// A libzip archive opened read-only; closes on destruction.
class ZipReader {
 public:
  explicit ZipReader(const std::string& path);  // throws DataError naming the archive
  ~ZipReader();
  ZipReader(const ZipReader&) = delete;
  ZipReader& operator=(const ZipReader&) = delete;
  std::vector<std::string> entry_names() const;
  // Contents of `entry` into `out`; false (and `why`) when it is missing or cannot be inflated.
  bool read(const std::string& entry, std::string& out, std::string& why) const;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  zip_t* zip_ = nullptr;
};

// A sequence found by the scan, before its frames are counted and its labels are matched to frames.
struct Draft {
  Sequence seq;  // name, path, format, frame_files / video / zip, label_file set
  bool has_labels = false;
  LabelFormat label_format = LabelFormat::kCsv;
  std::string label_text;    // contents of the label file
  int declared_frames = -1;  // pvm format: "frames" of sequence.json (-1: none)
  int declared_width = 0, declared_height = 0;
};

// Finds the sequences at `path` (a sequence or a dataset folder, recursively). With `issues` null a
// problem throws DataError; otherwise it is recorded and the scan goes on with the next sequence.
std::vector<Draft> scan_sequences(const std::string& path, std::vector<DataIssue>* issues);

// The message of a path that holds no sequence (lists the formats).
std::string no_sequence_message(const std::string& path);

// Plays a sequence's frames in order, reporting an unreadable frame instead of throwing.
class FramePlayer {
 public:
  enum class Result { kFrame, kEnd, kUnreadable };
  explicit FramePlayer(const Sequence& seq);  // throws DataError when a video or archive cannot be opened
  ~FramePlayer();
  // kUnreadable: `what` names the frame (file, or archive:entry, or video and frame index) and the
  // player moves on to the next frame (images and archives; a video ends there).
  Result next(cv::Mat& out, std::string& what);
  int index() const { return index_; }  // 0-based index of the frame last returned, -1 before the first

 private:
  const Sequence& seq_;
  std::unique_ptr<ZipReader> zip_;
  std::unique_ptr<cv::VideoCapture> video_;
  int index_ = -1;
  bool video_done_ = false;
};

// Counts a video's frames by grabbing them (container frame counts are often wrong) and reads the
// size of the first one. Throws DataError when the video cannot be opened or has no frame.
void count_video_frames(const std::string& video, int& frames, int& width, int& height);

// "x,y,w,h" of a box for messages.
std::string box_text(const Box& b);

}  // namespace pvm::dataset_detail
