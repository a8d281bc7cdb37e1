// The per-sequence benchmark protocol (PVM_SPEC.md §6.1 evaluate_on_file, and OTB's one-pass
// evaluation): feeds a sequence's frames to one tracker and records GT, output and time per frame.
#include <chrono>
#include <exception>
#include <opencv2/imgproc.hpp>
#include <string>

#include "pvm/dataset.h"
#include "pvm/errors.h"
#include "pvm/pvm_tracker.h"
#include "pvm/scoring.h"
#include "pvm/stop_signals.h"

namespace pvm {
namespace {

std::string where(const Sequence& seq) {
  return "sequence '" + seq.name + "' (" + (seq.label_file.empty() ? seq.path : seq.label_file) + ")";
}

MaybeBox scaled_gt(const MaybeBox& gt, Protocol protocol, int native_w, int native_h, int resolution) {
  if (!gt || protocol == Protocol::kOtb) return gt;
  return scale_box_to_image(*gt, static_cast<double>(resolution) / native_w, static_cast<double>(resolution) / native_h,
                            resolution, resolution);
}

void require_labeled(const Sequence& seq) {
  if (!seq.labeled) {
    throw DataError(where(seq) +
                    " has no ground truth; the benchmark needs a box (or 'absent') for every frame — "
                    "label it or pick a labeled sequence");
  }
}

}  // namespace

SequenceRun run_sequence(Tracker& tracker, const Sequence& seq, Protocol protocol, int resolution,
                         bool keep_heatmaps) {
  require_labeled(seq);
  const PvmTracker* pvm_tracker = keep_heatmaps ? dynamic_cast<const PvmTracker*>(&tracker) : nullptr;
  if (protocol == Protocol::kPvm && resolution <= 0) {
    throw UsageError("benchmark resolution " + std::to_string(resolution) + " is not positive; use e.g. 96");
  }
  const int n_labels = static_cast<int>(seq.boxes.size());
  if (seq.frame_count > 0 && seq.frame_count != n_labels) {
    throw DataError(where(seq) + " has " + std::to_string(seq.frame_count) + " frames but " + std::to_string(n_labels) +
                    " labels; give one label line per frame");
  }
  const bool otb = protocol == Protocol::kOtb;
  SequenceRun run;
  run.tracker = tracker.name();
  run.sequence = seq.name;
  tracker.begin_sequence(seq);

  SequenceFrames frames(seq);
  bool primed = false;
  bool started = !otb;  // kOtb records nothing before the first GT box
  int native_w = 0, native_h = 0;
  int i = 0;
  for (;; ++i) {
    StopSignals::throw_if_received();  // Ctrl-C on a bench: stop at a frame, the staged outputs removed
    cv::Mat native;
    if (!frames.next(native)) break;
    if (i >= n_labels) {
      throw DataError(where(seq) + " has more frames than its " + std::to_string(n_labels) +
                      " labels; give one label line per frame");
    }
    cv::Mat img;
    if (otb) {
      img = native.clone();  // the tracker may keep the Mat; never hand it a reused buffer
    } else {
      cv::resize(native, img, cv::Size(resolution, resolution), 0, 0, cv::INTER_LINEAR);
    }
    // The native size: under the pvm protocol every frame is resized to one side, which would hide a
    // frame of another size (its box would be scaled by that frame's own size).
    if (i == 0) {
      native_w = native.cols;
      native_h = native.rows;
    } else if (native.cols != native_w || native.rows != native_h) {
      throw DataError(where(seq) + ": frame " + std::to_string(i) + " is " + std::to_string(native.cols) + "x" +
                      std::to_string(native.rows) + " but earlier frames are " + std::to_string(native_w) + "x" +
                      std::to_string(native_h) + "; all frames of a sequence must have one size");
    }
    if (seq.boxes[i]) {
      const Box& b = *seq.boxes[i];
      if (b.w > 0 && b.h > 0 && (b.x >= native.cols || b.y >= native.rows || b.x + b.w <= 0 || b.y + b.h <= 0))
        throw DataError(where(seq) + ": the box of frame " + std::to_string(i) + " (x,y,w,h = " + std::to_string(b.x) +
                        "," + std::to_string(b.y) + "," + std::to_string(b.w) + "," + std::to_string(b.h) +
                        ") lies entirely outside the " + std::to_string(native.cols) + "x" +
                        std::to_string(native.rows) +
                        " image — fix the label, or mark the target absent (`pvm data check` lists every problem)");
    }
    if (run.width == 0) {
      run.width = img.cols;
      run.height = img.rows;
    }
    const MaybeBox gt = scaled_gt(seq.boxes[i], protocol, native.cols, native.rows, resolution);

    if (!primed) {
      if (!gt) {
        if (started) run.frames.push_back({gt, std::nullopt, 0.0});  // TN for every tracker
        continue;
      }
      if (!started) {
        started = true;
        run.first_frame = i;
      }
      try {
        tracker.prime(img, *gt);
        primed = true;
      } catch (const std::exception&) {
        // §6.1: the GT stands in for the output and priming is retried on the next frame.
        run.frames.push_back({gt, gt, 0.0});
        continue;
      }
      if (otb) {
        // OTB convention: the initialisation frame's result is the initial box; tracking starts after it.
        run.frames.push_back({gt, gt, 0.0});
        continue;
      }
    }

    tracker.set_ground_truth(gt, i);
    FrameResult r;
    r.gt = gt;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      r.out = tracker.track(img).box;
    } catch (const std::exception&) {
      r.out = std::nullopt;  // §6.1: an exception in track records an empty box
    }
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    run.frames.push_back(r);
    if (pvm_tracker) {
      run.heatmaps.resize(run.frames.size());
      run.heatmaps.back() = pvm_tracker->last_heatmap().clone();
    }
  }
  if (i != n_labels) {
    throw DataError(where(seq) + " yielded " + std::to_string(i) + " frames but has " + std::to_string(n_labels) +
                    " labels; give one label line per frame");
  }
  if (run.width == 0 && !otb) run.width = run.height = resolution;
  return run;
}

void attach_ground_truth(SequenceRun& run, const Sequence& seq, Protocol protocol, int resolution) {
  require_labeled(seq);
  if (seq.width <= 0 || seq.height <= 0) {
    throw DataError(where(seq) + " has no frame size; load it with load_sequences so width/height are set");
  }
  if (protocol == Protocol::kPvm && resolution <= 0) {
    throw UsageError("benchmark resolution " + std::to_string(resolution) + " is not positive; use e.g. 96");
  }
  if (run.first_frame < 0 || static_cast<size_t>(run.first_frame) + run.frames.size() > seq.boxes.size()) {
    throw DataError(
        "the result of '" + run.tracker + "' on " + where(seq) + " covers frames " + std::to_string(run.first_frame) +
        ".." + std::to_string(run.first_frame + static_cast<long>(run.frames.size()) - 1) + " but the sequence has " +
        std::to_string(seq.boxes.size()) + " labels; rerun the tracker on this sequence");
  }
  for (size_t k = 0; k < run.frames.size(); ++k) {
    run.frames[k].gt = scaled_gt(seq.boxes[run.first_frame + k], protocol, seq.width, seq.height, resolution);
  }
  run.width = protocol == Protocol::kOtb ? seq.width : resolution;
  run.height = protocol == Protocol::kOtb ? seq.height : resolution;
}

}  // namespace pvm
