// Labeled and unlabeled sequences: frames plus an optional box per frame, read from the formats the
// datasets ship in (OTB, VOT, TLD, the reference's zip export, plain video / image folder + CSV, and
// pvm's own format). See docs/datasets.md.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pvm/box.h"

namespace pvm {

struct Sequence {
  std::string name;    // e.g. "Crossing"
  std::string path;    // the folder or file it was read from
  std::string format;  // "otb", "vot", "tld", "zip", "csv", "pvm", "video", "images"
  std::vector<std::string> frame_files;  // image frames in order (empty for a video)
  std::string video;                     // video file (empty for image frames)
  std::string zip;                       // zip archive holding the frames (format "zip")
  int frame_count = 0;
  int width = 0, height = 0;             // native frame size
  bool labeled = false;
  std::vector<MaybeBox> boxes;           // one per frame when labeled (nullopt = target absent)
  std::string label_file;                // where the boxes came from (for messages)
};

// Reads the sequence(s) at `path`: a sequence folder/file of any supported format, or a folder whose
// sub-folders are sequences (a dataset). Throws DataError naming the file and line on malformed
// labels, a frame/label count mismatch, or a path that holds no sequence. Never pads or truncates.
std::vector<Sequence> load_sequences(const std::string& path);
// The files load_sequences would read as the labels of a video or an image folder given directly
// (docs/datasets.md): VIDEO_STEM.csv beside a video, and boxes.csv beside it when no other video or
// image shares its folder; FOLDER/boxes.csv and FOLDER.csv beside an image folder. Whether they exist
// or not; empty for anything else.
std::vector<std::string> label_files_for(const std::string& data);

// Plays one sequence's frames in order at native size (BGR uint8).
class SequenceFrames {
 public:
  explicit SequenceFrames(const Sequence& seq);
  ~SequenceFrames();
  // Next frame into `out`; false after the last. Throws DataError naming an unreadable frame.
  bool next(cv::Mat& out);
  int index() const;  // index of the frame last returned (0-based)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Reads one file in the TLD dataset's `x1,y1,x2,y2` format (one line a frame, `NaN,NaN,NaN,NaN` =
// absent, an optional 5th column (a confidence) ignored, coordinates rounded to the nearest pixel):
// the labels `gt.txt` or another tracker's recorded output (`TLD1.0.txt`, `MIL.txt`, ...).
// Returns one entry per frame. A recorded tracker may have stopped early: when the file has fewer
// lines than `expected_frames` the remaining frames are absent (nullopt); an empty or inverted box
// (x2 <= x1 or y2 <= y1) is absent too. expected_frames < 0: no count check, one entry per line.
// Throws DataError naming the file and line on an unparsable line, a blank line between labels, or
// more lines than `expected_frames`.
std::vector<MaybeBox> read_tld_boxes(const std::string& file, int expected_frames);

// One finding of `pvm data check`.
struct DataIssue {
  std::string file;
  int line = 0;          // 1-based line of the label file, 0 if not about a line
  std::string message;   // cause and fix
  bool error = true;     // false = warning
};

// Validates the sequence(s) at `path` without stopping at the first problem: frame count vs label
// lines, boxes outside the image, empty or inverted boxes, unreadable frames, unparsable lines.
std::vector<DataIssue> check_sequences(const std::string& path);

// Writes a sequence in pvm's own format (docs/datasets.md): `frames/%06d.png`, `boxes.csv`
// (frame,x,y,w,h; empty fields = absent) and `sequence.json`. Used by recorders and generators.
void write_pvm_sequence(const std::string& dir, const std::string& name, const std::vector<cv::Mat>& frames,
                        const std::vector<MaybeBox>& boxes);

}  // namespace pvm
