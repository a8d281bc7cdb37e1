// Benchmark protocol and metrics (PVM_SPEC.md §6.1, §6.2) plus OTB's one-pass evaluation, and the
// report writer of `pvm bench`. Pure functions of recorded boxes: any tool's per-frame results can be
// scored.
#pragma once
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pvm/box.h"
#include "pvm/dataset.h"
#include "pvm/tracker.h"

namespace pvm {

struct FrameResult {
  MaybeBox gt;         // ground truth at the scoring resolution
  MaybeBox out;        // tracker output at the scoring resolution
  double seconds = 0;  // wall time of track() (0 for frames not tracked)
};

struct SequenceRun {
  std::string tracker;
  std::string sequence;
  int width = 0, height = 0;  // scoring resolution
  int first_frame = 0;        // sequence index of frames[0] (kOtb runs start at the priming frame)
  std::vector<FrameResult> frames;
  // With keep_heatmaps and a PVM tracker: its combined heatmap (CV_8U, scoring resolution) for
  // frames[k] at heatmaps[k]; an empty Mat (or k past the end) where it did not track.
  std::vector<cv::Mat> heatmaps{};
};

enum class Protocol {
  kPvm,  // §6.1/§6.2: frames at 96×96, empty-GT frames before priming are TN for all, presence counts
  kOtb   // OTB one-pass evaluation: native resolution, prime on the first frame, 21 overlap thresholds
};

struct Metrics {
  int frames = 0;                                   // all frames
  int present = 0;                                  // frames with a non-empty GT (N_present)
  std::vector<double> success_thresholds, success;  // Success(θ)
  double auc = 0;
  std::vector<double> precision_thresholds, precision;  // Precision(ρ px)
  double precision_at_20 = 0;
  std::vector<double> rel_precision_thresholds, rel_precision;
  double rel_precision_at_02 = 0;
  std::vector<double> accuracy_thresholds, accuracy;  // Accuracy(φ)
  double accuracy_at_1 = 0;
  int tp = 0, tn = 0, fp = 0, fn = 0;
  double presence_score = 0;                           // (TP% + TN% − FP% − FN% + 100) / 2
  double mean_distance_px = 0, mean_distance_rel = 0;  // over TP frames
  double mean_seconds_per_frame = 0, mean_seconds_per_pixel = 0;
};

// One frame classified and measured by §6.2 (kPvm: integer floor centres, IoU with the +1e-5 term) or
// by the OTB toolkit (kOtb: centres x + w/2 in floating point, IoU = A∩ / (A_G + A_T − A∩)).
enum class FrameClass { kTruePositive, kTrueNegative, kFalsePositive, kFalseNegative };
struct FrameScore {
  FrameClass cls = FrameClass::kTrueNegative;
  double iou = 0;               // 0 unless TP
  double dist_px = -1;          // centre distance in pixels; negative unless TP
  double dist_rel = -1;         // centre distance with x/W, y/H; negative unless TP
  double rel_x = 0, rel_y = 0;  // (cxG − cxT)/(wG + 1/W), same for y; TN 0, FP/FN +inf
};
// Requires width, height > 0.
FrameScore score_frame(const FrameResult& f, int width, int height, Protocol protocol);

// Runs `tracker` over `seq` with the protocol: resizes frames (kPvm: to resolution×resolution,
// INTER_LINEAR; kOtb: native), scales the GT, records TN frames before priming, primes on the first
// non-empty GT (retrying on the next frame if prime throws), tracks every later frame and the priming
// frame, records per-frame time. kOtb: the run starts at the first frame with a GT box (first_frame),
// whose output is the priming box itself (OTB convention), and every later frame is tracked.
// Throws DataError for an unlabeled sequence, a label/frame count mismatch or an unreadable frame.
SequenceRun run_sequence(Tracker& tracker, const Sequence& seq, Protocol protocol, int resolution = 96,
                         bool keep_heatmaps = false);

// Fills run.frames[i].gt from seq.boxes[run.first_frame + i], scaled as run_sequence does (kPvm: to
// resolution², kOtb: native), and sets the run's width/height. For runs read back from result files.
// Requires seq.width, seq.height > 0; throws DataError if the sequence is unlabeled or shorter than
// the run.
void attach_ground_truth(SequenceRun& run, const Sequence& seq, Protocol protocol, int resolution = 96);

// Scores runs (one tracker; several sequences are concatenated, §6.2 "all_files").
Metrics score_runs(const std::vector<SequenceRun>& runs, Protocol protocol);

// The metric definitions printed into every report (plain text, one paragraph per metric).
// `resolution`: the side frames are resized to under the pvm protocol (--resolution).
std::string metric_definitions(Protocol protocol, int resolution = 96);

// Per-sequence result file: one line per frame, "x,y,w,h,seconds" or "absent,seconds", after '#'
// comment lines naming tracker, sequence, size (WxH) and first_frame. Only the outputs are stored:
// the reader leaves gt absent (use attach_ground_truth) and takes width/height/first_frame from the
// comments when present. Throws UsageError if the file cannot be written, DataError naming file:line
// on a malformed line.
void write_sequence_result(const std::string& path, const SequenceRun& run);
SequenceRun read_sequence_result(const std::string& path, const std::string& tracker, const std::string& sequence);

// `name` made safe as a file name: ASCII characters outside [A-Za-z0-9._-] become '_' ("pvm:a/b" ->
// "pvm_a_b"); other bytes (UTF-8: "日本", "café") are kept, so that such names stay apart. A name longer
// than 120 bytes is cut (at a character boundary) and followed by '-' and 8 hex digits of its hash, so
// that file names stay under the file system's 255-byte limit and long names that share a start differ.
std::string sanitize_file_name(const std::string& name);

// One tracker's results, for the report.
struct TrackerReport {
  std::string tracker;
  std::vector<SequenceRun> runs;
  Metrics total;                      // over all sequences
  std::vector<Metrics> per_sequence;  // same order as runs
  long training_steps = -1;           // for PVM snapshots: the snapshot's step (performance vs training)
};

// Writes summary.csv, summary.json, report.html (inline SVG plots: success, precision, accuracy
// curves of all trackers, presence pie per tracker, and each metric against training steps when
// trackers carry training_steps) and the same plots as PNG files into `dir`.
void write_report(const std::string& dir, const std::vector<TrackerReport>& reports, Protocol protocol,
                  int resolution = 96);

}  // namespace pvm
