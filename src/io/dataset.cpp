// load_sequences and check_sequences: count each sequence's frames, match its labels to them one to
// one (never padding or truncating) and, for `pvm data check`, list every problem found.
#include "pvm/dataset.h"

#include <fmt/format.h>
#include <fmt/ranges.h>  // fmt::join

#include <algorithm>
#include <set>

#include "io/dataset_internal.h"
#include "pvm/errors.h"

namespace pvm {
namespace {

using namespace dataset_detail;

std::string frames_where(const Sequence& s) {
  if (!s.video.empty()) return "video " + s.video;
  if (!s.zip.empty()) return "archive " + s.zip;
  if (s.frame_files.empty()) return s.path;
  std::string dir = s.frame_files.front();
  size_t slash = dir.find_last_of('/');
  return slash == std::string::npos ? s.path : "folder " + dir.substr(0, slash);
}

const char* inverted_text(LabelFormat f) {
  switch (f) {
    case LabelFormat::kTld:
      return "is inverted (x2 < x1 or y2 < y1)";
    case LabelFormat::kVot:
      return "is inverted (negative width or height)";
    default:
      return "is inverted (negative w or h)";
  }
}

// Every problem of a sequence's labels, and (when `boxes` is given) the boxes one per frame.
// Geometry (a box outside the image) is only judged when width and height are known.
std::vector<DataIssue> label_issues(const Draft& d, const ParsedLabels& p, int frames, int width, int height,
                                    std::vector<MaybeBox>* boxes) {
  std::vector<DataIssue> out;
  const std::string& file = p.file;
  for (const LabelProblem& pr : p.problems) out.push_back({file, pr.line, pr.message, true});
  if (p.frame_indexed) {
    std::set<int> labeled;
    for (const LabelRow& r : p.rows) {
      if (r.frame >= frames) {
        out.push_back({file, r.line,
                       fmt::format("frame {} does not exist: the sequence has {} frames (0 to {}) in {} — frame "
                                   "numbers are 0-based",
                                   r.frame, frames, frames - 1, frames_where(d.seq)),
                       true});
      } else {
        labeled.insert(r.frame);
      }
    }
    if (static_cast<int>(labeled.size()) != frames && p.problems.empty()) {
      std::vector<int> missing;
      for (int f = 0; f < frames && missing.size() < 5; ++f) {
        if (!labeled.count(f)) missing.push_back(f);
      }
      out.push_back({file, 0,
                     fmt::format("labels {} of the {} frames in {} (frames {}{} have no line) — add a line for every "
                                 "frame, with empty x,y,w,h fields where the target is absent",
                                 labeled.size(), frames, frames_where(d.seq), fmt::join(missing, ", "),
                                 frames - static_cast<int>(labeled.size()) > 5 ? ", ..." : ""),
                     true});
    }
  } else if (p.label_lines != frames) {
    out.push_back({file, 0,
                   fmt::format("has {} label lines but the sequence has {} frames ({}) — line i labels frame i, so "
                               "they must match one to one (a trailing blank line is not a label): add or remove "
                               "label lines, or add or remove frames",
                               p.label_lines, frames, frames_where(d.seq)),
                   true});
  }
  if (boxes) boxes->assign(static_cast<size_t>(std::max(frames, 0)), std::nullopt);
  for (const LabelRow& r : p.rows) {
    if (!r.box) continue;
    const Box& b = *r.box;
    if (b.w < 0 || b.h < 0) {
      out.push_back({file, r.line,
                     fmt::format("box '{}' {} — write the corners in the right order, or the absent marker if the "
                                 "target is not visible",
                                 r.text, inverted_text(d.label_format)),
                     true});
      continue;
    }
    if (b.w == 0 || b.h == 0) {
      out.push_back({file, r.line,
                     fmt::format("box '{}' is empty (w or h = 0): it is read as target absent — write the format's "
                                 "absent marker to say so, or fix the box",
                                 r.text),
                     false});
      continue;
    }
    if (width > 0 && height > 0) {
      bool disjoint = b.x + b.w <= 0 || b.y + b.h <= 0 || b.x >= width || b.y >= height;
      bool crosses = b.x < 0 || b.y < 0 || b.x + b.w > width || b.y + b.h > height;
      if (disjoint) {
        out.push_back({file, r.line,
                       fmt::format("box '{}' (x,y,w,h = {}) lies entirely outside the {}x{} image — fix the box, or "
                                   "mark the target absent",
                                   r.text, box_text(b), width, height),
                       true});
      } else if (crosses) {
        // Common and legitimate: a target partly out of view. Scorers clip it; say so without failing.
        out.push_back({file, r.line,
                       fmt::format("box '{}' (x,y,w,h = {}) extends past the border of the {}x{} image (target "
                                   "partly out of view?)",
                                   r.text, box_text(b), width, height),
                       false});
      }
    }
    if (boxes && r.frame >= 0 && r.frame < frames) (*boxes)[static_cast<size_t>(r.frame)] = b;
  }
  std::stable_sort(out.begin(), out.end(), [](const DataIssue& a, const DataIssue& b) { return a.line < b.line; });
  return out;
}

std::string issue_text(const DataIssue& i) {
  return i.line > 0 ? fmt::format("{}:{}: {}", i.file, i.line, i.message) : fmt::format("{}: {}", i.file, i.message);
}

std::vector<std::string> check_declared(const Draft& d, int frames, int width, int height) {
  std::vector<std::string> out;
  if (d.seq.format != "pvm") return out;
  std::string json = d.seq.path + "/sequence.json";
  if (d.declared_frames >= 0 && d.declared_frames != frames) {
    out.push_back(
        fmt::format("says \"frames\": {} but frames/ holds {} frames — restore the missing frames or "
                    "rewrite the sequence",
                    d.declared_frames, frames));
  }
  if (width > 0 &&
      ((d.declared_width > 0 && d.declared_width != width) || (d.declared_height > 0 && d.declared_height != height))) {
    out.push_back(fmt::format("says {}x{} but the first frame is {}x{} — fix \"width\"/\"height\"", d.declared_width,
                              d.declared_height, width, height));
  }
  return out;
}

}  // namespace

std::vector<Sequence> load_sequences(const std::string& path) {
  std::vector<Sequence> out;
  for (Draft& d : scan_sequences(path, nullptr)) {
    Sequence& s = d.seq;
    if (!s.video.empty()) {
      count_video_frames(s.video, s.frame_count, s.width, s.height);
    } else {
      s.frame_count = static_cast<int>(s.frame_files.size());
      FramePlayer player(s);
      cv::Mat first;
      std::string what;
      if (player.next(first, what) != FramePlayer::Result::kFrame) throw DataError(what);
      s.width = first.cols;
      s.height = first.rows;
    }
    for (const std::string& m : check_declared(d, s.frame_count, s.width, s.height)) {
      throw DataError(fmt::format("{}/sequence.json: {}", s.path, m));
    }
    if (d.has_labels) {
      ParsedLabels p = parse_labels(d.label_format, s.label_file, d.label_text);
      // Geometry is `pvm data check`'s business: a box partly out of view is a valid label.
      std::vector<DataIssue> issues = label_issues(d, p, s.frame_count, 0, 0, &s.boxes);
      auto first_error = std::find_if(issues.begin(), issues.end(), [](const DataIssue& i) { return i.error; });
      if (first_error != issues.end()) {
        long more = std::count_if(issues.begin(), issues.end(), [](const DataIssue& i) { return i.error; }) - 1;
        std::string tail =
            more > 0 ? fmt::format(" ({} more problem{}: run `pvm data check {}`)", more, more > 1 ? "s" : "", path)
                     : "";
        throw DataError(issue_text(*first_error) + tail);
      }
      s.labeled = true;
    } else {
      s.labeled = false;
      s.boxes.clear();
    }
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<DataIssue> check_sequences(const std::string& path) {
  std::vector<DataIssue> issues;
  std::vector<Draft> drafts = scan_sequences(path, &issues);
  for (Draft& d : drafts) {
    Sequence& s = d.seq;
    int frames = 0, width = 0, height = 0;
    int size_mismatches = 0;
    std::string first_mismatch;
    try {
      FramePlayer player(s);
      cv::Mat img;
      std::string what;
      for (;;) {
        FramePlayer::Result r = player.next(img, what);
        if (r == FramePlayer::Result::kEnd) break;
        ++frames;
        if (r == FramePlayer::Result::kUnreadable) {
          const std::string& frame = s.frame_files[static_cast<size_t>(player.index())];
          std::string file = s.zip.empty() ? frame : s.zip + ":" + frame;
          // `what` starts with the file; keep only the cause for the message.
          std::string msg = what.rfind(file, 0) == 0 ? what.substr(std::min(what.size(), file.size() + 2)) : what;
          issues.push_back({file, 0, msg, true});
          continue;
        }
        if (width == 0) {
          width = img.cols, height = img.rows;
        } else if (img.cols != width || img.rows != height) {
          if (size_mismatches++ == 0) {
            first_mismatch = s.video.empty() ? s.frame_files[static_cast<size_t>(player.index())]
                                             : fmt::format("{} frame {}", s.video, player.index());
            first_mismatch += fmt::format(" is {}x{}", img.cols, img.rows);
          }
        }
      }
    } catch (const DataError& e) {
      issues.push_back({s.video.empty() ? s.zip : s.video, 0, e.what(), true});
      continue;
    }
    if (frames == 0) {
      issues.push_back({s.path, 0, "holds no decodable frame — check the frames or re-encode the video", true});
      continue;
    }
    if (size_mismatches > 0) {
      issues.push_back(
          {s.path, 0,
           fmt::format("frames differ in size: the first is {}x{} but {}{} — resize them to one size", width, height,
                       first_mismatch, size_mismatches > 1 ? fmt::format(" (and {} more)", size_mismatches - 1) : ""),
           true});
    }
    for (const std::string& m : check_declared(d, frames, width, height)) {
      issues.push_back({s.path + "/sequence.json", 0, m, true});
    }
    if (d.has_labels) {
      ParsedLabels p = parse_labels(d.label_format, s.label_file, d.label_text);
      std::vector<DataIssue> li = label_issues(d, p, frames, width, height, nullptr);
      issues.insert(issues.end(), li.begin(), li.end());
    }
  }
  return issues;
}

}  // namespace pvm
