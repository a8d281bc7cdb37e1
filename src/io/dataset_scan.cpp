// Finds the sequences at a path: recognises each dataset layout (pvm, OTB, VOT, TLD, the reference's
// zip export, video / image folder with an optional CSV) and walks dataset folders recursively.
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <system_error>

#include "io/dataset_internal.h"
#include "pvm/json_limits.h"
#include "pvm/errors.h"
#include "pvm/frames.h"

namespace fs = std::filesystem;

namespace pvm::dataset_detail {
namespace {

constexpr const char* kImageExtensions[] = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm"};
constexpr const char* kVideoExtensions[] = {".avi",  ".mp4", ".mpg", ".mpeg", ".mov", ".mkv", ".m4v",
                                            ".webm", ".wmv", ".flv", ".ogv",  ".mts", ".m2t", ".3gp"};

std::string lower_ext(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

bool ext_in(const fs::path& p, const char* const* b, const char* const* e) {
  std::string x = lower_ext(p);
  return std::any_of(b, e, [&](const char* s) { return x == s; });
}
bool is_image_name(const fs::path& p) { return ext_in(p, std::begin(kImageExtensions), std::end(kImageExtensions)); }
bool is_video_name(const fs::path& p) { return ext_in(p, std::begin(kVideoExtensions), std::end(kVideoExtensions)); }
bool is_zip_name(const fs::path& p) { return lower_ext(p) == ".zip"; }


// Frame names in playing order (frames.h).
void sort_frame_names(std::vector<std::string>& names) { sort_frame_files(names); }

std::vector<std::string> image_files(const fs::path& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec) && is_image_name(e.path()) && e.path().filename().string()[0] != '.')
      out.push_back(e.path().string());
  }
  sort_frame_names(out);
  return out;
}

// Entries of a folder sorted by name.
std::vector<fs::path> sorted_entries(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) out.push_back(e.path());
  std::sort(out.begin(), out.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename().string() < b.filename().string(); });
  return out;
}

std::string issue_text(const std::string& file, int line, const std::string& msg) {
  return line > 0 ? fmt::format("{}:{}: {}", file, line, msg) : fmt::format("{}: {}", file, msg);
}

const std::regex kOtbLabel(R"(groundtruth_rect(\.([0-9]+))?\.txt)");

class Scanner {
 public:
  explicit Scanner(std::vector<DataIssue>* issues) : issues_(issues) {}

  std::vector<Draft> take() { return std::move(out_); }

  void fail(const std::string& file, const std::string& msg) {
    if (!issues_) throw DataError(issue_text(file, 0, msg));
    issues_->push_back({file, 0, msg, true});
  }

  bool read_label(Draft& d, const fs::path& file, LabelFormat f) {
    d.has_labels = true;
    d.label_format = f;
    d.seq.label_file = file.string();
    d.seq.labeled = true;
    if (!read_text_file(file.string(), d.label_text)) {
      fail(file.string(), "cannot be read — check its permissions");
      return false;
    }
    return true;
  }

  // A path given by the user: a folder, a video, a zip, or a label file of a sequence folder.
  void scan_path(const fs::path& p) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      scan_dir(p);
    } else if (fs::is_regular_file(p, ec)) {
      std::string fn = p.filename().string();
      if (is_zip_name(p)) {
        scan_zip(p);
      } else if (is_video_name(p)) {
        scan_video(p, /*boxes_csv_allowed=*/true);
      } else if (fn == "sequence.json" || fn == "groundtruth.txt" || fn == "gt.txt" || fn == "boxes.csv" ||
                 std::regex_match(fn, kOtbLabel)) {
        scan_dir(p.parent_path().empty() ? fs::path(".") : p.parent_path());
      } else {
        fail(p.string(), "is not a sequence — give a sequence folder, a dataset folder, a video or a .zip export");
      }
    } else if (fs::exists(p, ec)) {
      fail(p.string(), "is neither a file nor a folder (a FIFO, socket or device) — give a sequence folder, a "
                       "dataset folder, a video or a .zip export");
    } else {
      fail(p.string(), "does not exist — check the path (datasets are read in place, see docs/datasets.md)");
    }
  }

 private:
  void scan_dir(const fs::path& dir) {
    std::error_code ec;
    // Each folder once: a symbolic link back up the tree (a cycle) would otherwise be walked again and
    // again (the same sequences loaded many times, or, with two such links, without end).
    const fs::path real = fs::canonical(dir, ec);
    if (!ec && !visited_.insert(real.string()).second) return;
    std::string name = dir.filename().string();
    if (name.empty() || name == ".") name = fs::weakly_canonical(dir, ec).filename().string();
    if (fs::exists(dir / "sequence.json", ec)) return scan_pvm(dir, name);

    std::vector<fs::path> otb_labels;
    if (fs::is_directory(dir / "img", ec)) {
      for (const auto& p : sorted_entries(dir)) {
        if (std::regex_match(p.filename().string(), kOtbLabel)) otb_labels.push_back(p);
      }
    }
    if (!otb_labels.empty()) return scan_otb(dir, name, otb_labels);
    if (fs::exists(dir / "groundtruth.txt", ec)) return scan_vot(dir, name);
    if (fs::exists(dir / "gt.txt", ec)) return scan_tld(dir, name);

    // No dataset marker: the folder's own images, then its videos, archives and sub-folders by name.
    std::vector<std::string> images = image_files(dir);
    std::vector<fs::path> entries = sorted_entries(dir);
    int videos = 0;
    for (const auto& p : entries) {
      if (fs::is_regular_file(p, ec) && is_video_name(p)) ++videos;
    }
    if (!images.empty()) {
      Draft d;
      d.seq.name = name;
      d.seq.path = dir.string();
      d.seq.format = "images";
      d.seq.frame_files = images;
      fs::path inside = dir / "boxes.csv";
      fs::path canonical = fs::weakly_canonical(dir, ec);
      fs::path beside = canonical.parent_path() / (canonical.filename().string() + ".csv");
      const bool has_inside = fs::exists(inside, ec), has_beside = fs::exists(beside, ec);
      if (has_inside && has_beside) {
        // Two label files for one folder of frames: which one is meant is not for the reader to guess.
        fail(inside.string(), fmt::format("and {} both label the frames of {} — keep one of them", beside.string(),
                                          dir.string()));
      } else {
        if (has_inside || has_beside) {
          d.seq.format = "csv";
          read_label(d, has_inside ? inside : beside, LabelFormat::kCsv);
        }
        out_.push_back(std::move(d));
      }
    } else if (videos > 1 && fs::exists(dir / "boxes.csv", ec)) {
      // boxes.csv labels a video only when the video is alone in its folder; here it would label nothing.
      std::string unlabeled;
      for (const auto& p : entries) {
        if (fs::is_regular_file(p, ec) && is_video_name(p) &&
            !fs::exists(p.parent_path() / (p.stem().string() + ".csv"), ec)) {
          unlabeled = p.filename().string();
          break;
        }
      }
      if (!unlabeled.empty()) {
        fail((dir / "boxes.csv").string(),
             fmt::format("labels no video: boxes.csv labels a video only when it is alone in its folder, and {} holds "
                         "{} videos — name it after the video it labels ({}.csv for {}) or move that video into a "
                         "folder of its own",
                         dir.string(), videos, fs::path(unlabeled).stem().string(), unlabeled));
      }
    }
    for (const auto& p : entries) {
      std::string fn = p.filename().string();
      if (fn.empty() || fn[0] == '.') continue;
      if (fs::is_directory(p, ec)) {
        // A half-written pvm sequence (write_pvm_sequence writes into <dir>.tmp first) is not data.
        if (fn.size() > 4 && fn.compare(fn.size() - 4, 4, ".tmp") == 0) continue;
        scan_dir(p);
      } else if (fs::is_regular_file(p, ec)) {
        if (is_video_name(p)) scan_video(p, images.empty() && videos == 1);
        if (is_zip_name(p)) scan_zip(p);
      }
    }
  }

  // A video with labels in <stem>.csv beside it, or in boxes.csv when it is alone in its folder.
  void scan_video(const fs::path& video, bool boxes_csv_allowed) {
    std::error_code ec;
    Draft d;
    d.seq.name = video.stem().string();
    d.seq.path = video.string();
    d.seq.video = video.string();
    d.seq.format = "video";
    fs::path own = video.parent_path() / (video.stem().string() + ".csv");
    fs::path shared = video.parent_path() / "boxes.csv";
    if (boxes_csv_allowed && !fs::exists(own, ec) && fs::exists(shared, ec)) {
      // Given directly, a video takes boxes.csv only when no other video or image shares the folder.
      for (const auto& p : sorted_entries(video.parent_path())) {
        if (p != video && fs::is_regular_file(p, ec) && (is_video_name(p) || is_image_name(p))) {
          boxes_csv_allowed = false;
        }
      }
    }
    if (fs::exists(own, ec)) {
      d.seq.format = "csv";
      read_label(d, own, LabelFormat::kCsv);
    } else if (boxes_csv_allowed && fs::exists(shared, ec)) {
      d.seq.format = "csv";
      read_label(d, shared, LabelFormat::kCsv);
    }
    out_.push_back(std::move(d));
  }

  void scan_otb(const fs::path& dir, const std::string& name, const std::vector<fs::path>& labels) {
    std::vector<std::string> frames = image_files(dir / "img");
    if (frames.empty()) {
      fail((dir / "img").string(), "holds no image frames (expected img/0001.jpg, ...) — add the frames");
      return;
    }
    for (const auto& l : labels) {
      std::smatch m;
      std::string fn = l.filename().string();
      std::regex_match(fn, m, kOtbLabel);
      Draft d;
      d.seq.name = m[2].matched ? name + "." + m[2].str() : name;  // several targets: Jogging.1, Jogging.2
      d.seq.path = dir.string();
      d.seq.format = "otb";
      d.seq.frame_files = frames;
      if (read_label(d, l, LabelFormat::kOtb)) out_.push_back(std::move(d));
    }
  }

  void scan_vot(const fs::path& dir, const std::string& name) {
    std::error_code ec;
    Draft d;
    d.seq.name = name;
    d.seq.path = dir.string();
    d.seq.format = "vot";
    for (const char* sub : {"imgs", "color"}) {
      if (fs::is_directory(dir / sub, ec)) {
        d.seq.frame_files = image_files(dir / sub);
        if (!d.seq.frame_files.empty()) break;
      }
    }
    if (d.seq.frame_files.empty()) d.seq.frame_files = image_files(dir);
    if (d.seq.frame_files.empty()) {
      fail(dir.string(),
           "has groundtruth.txt (VOT) but no frames — expected 00000001.jpg, ... in the folder or in "
           "imgs/ or color/");
      return;
    }
    if (read_label(d, dir / "groundtruth.txt", LabelFormat::kVot)) out_.push_back(std::move(d));
  }

  void scan_tld(const fs::path& dir, const std::string& name) {
    std::error_code ec;
    Draft d;
    d.seq.name = name;
    d.seq.path = dir.string();
    d.seq.format = "tld";
    std::vector<std::string> videos;
    for (const auto& p : sorted_entries(dir)) {
      if (fs::is_regular_file(p, ec) && is_video_name(p)) videos.push_back(p.string());
    }
    if (videos.size() > 1) {
      fail(dir.string(), fmt::format("has gt.txt (TLD) and {} videos ({}, {}, ...) — keep one video a sequence folder",
                                     videos.size(), videos[0], videos[1]));
      return;
    }
    if (videos.size() == 1) {
      d.seq.video = videos[0];
    } else {
      d.seq.frame_files = image_files(dir);
      if (d.seq.frame_files.empty()) {
        fail(dir.string(), "has gt.txt (TLD) but no video (*.mpg) and no frames (00001.jpg, ...) — add the video");
        return;
      }
    }
    if (read_label(d, dir / "gt.txt", LabelFormat::kTld)) out_.push_back(std::move(d));
  }

  void scan_pvm(const fs::path& dir, const std::string& folder_name) {
    std::error_code ec;
    const std::string json_file = (dir / "sequence.json").string();
    std::string text;
    if (!read_text_file(json_file, text)) return fail(json_file, "cannot be read — check its permissions");
    nlohmann::json j;
    try {
      j = parse_json(text);
    } catch (const nlohmann::json::exception& e) {
      return fail(json_file, fmt::format("is not valid JSON ({}) — rewrite it with write_pvm_sequence", e.what()));
    }
    if (!j.is_object() || !j.contains("format") || j["format"] != "pvm-sequence") {
      return fail(json_file, "lacks \"format\": \"pvm-sequence\" — this is not a pvm sequence (docs/datasets.md)");
    }
    if (!j.contains("version") || !j["version"].is_number_integer()) {
      return fail(json_file, "lacks an integer \"version\" — add \"version\": 1");
    }
    int version = j["version"].get<int>();
    if (version > 1 || version < 1) {
      return fail(json_file, fmt::format("has version {}; this pvm reads version 1 — upgrade pvm", version));
    }
    Draft d;
    d.seq.name = folder_name;
    d.seq.path = dir.string();
    d.seq.format = "pvm";
    auto int_key = [&](const char* key, int& v) {
      if (!j.contains(key)) return true;
      if (!j[key].is_number_integer() || j[key].get<int>() < 0) {
        fail(json_file, fmt::format("\"{}\" must be a non-negative integer, not {}", key, j[key].dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)));
        return false;
      }
      v = j[key].get<int>();
      return true;
    };
    if (j.contains("name")) {
      if (!j["name"].is_string()) return fail(json_file, "\"name\" must be a string");
      d.seq.name = j["name"].get<std::string>();
      if (d.seq.name.find_first_not_of(" \t") == std::string::npos)
        return fail(json_file, "\"name\" is empty — give the sequence a name, or drop the key (the folder's is used)");
    }
    if (!int_key("frames", d.declared_frames) || !int_key("width", d.declared_width) ||
        !int_key("height", d.declared_height)) {
      return;
    }
    d.seq.frame_files = image_files(dir / "frames");
    if (d.seq.frame_files.empty()) {
      return fail((dir / "frames").string(), "holds no frames (expected frames/000000.png, ...)");
    }
    // Frame i is frames/<i>.png: a number missing or out of place would shift every later box.
    for (size_t i = 0; i < d.seq.frame_files.size(); ++i) {
      const std::string stem = fs::path(d.seq.frame_files[i]).stem().string();
      const std::string want = fmt::format("{:06d}", i);
      if (stem != want) {
        return fail(d.seq.frame_files[i],
                    fmt::format("is frame {} of the sequence, which should be frames/{}.png — frame i is frames/<i, "
                                "6 digits>.png, from 0 without gaps; renumber the frames (or write the sequence "
                                "again with write_pvm_sequence)",
                                i, want));
      }
    }
    fs::path boxes = dir / "boxes.csv";
    bool has_boxes = fs::exists(boxes, ec);
    if (j.contains("labeled")) {
      if (!j["labeled"].is_boolean()) return fail(json_file, "\"labeled\" must be true or false");
      if (j["labeled"].get<bool>() != has_boxes) {
        return fail(json_file, has_boxes ? "says \"labeled\": false but boxes.csv exists — remove one of them"
                                         : "says \"labeled\": true but boxes.csv is missing — restore boxes.csv");
      }
    }
    if (has_boxes && !read_label(d, boxes, LabelFormat::kCsv)) return;
    out_.push_back(std::move(d));
  }

  void scan_zip(const fs::path& zip_path) {
    std::unique_ptr<ZipReader> zip;
    try {
      zip = std::make_unique<ZipReader>(zip_path.string());
    } catch (const DataError& e) {
      if (!issues_) throw;
      std::string msg = e.what(), prefix = zip_path.string() + ": ";
      if (msg.rfind(prefix, 0) == 0) msg.erase(0, prefix.size());
      issues_->push_back({zip_path.string(), 0, msg, true});
      return;
    }
    // Entries "<name>/img/0000.jpg" and "<name>/groundtruth_rect.<k>.txt", grouped by "<name>/".
    struct Group {
      std::vector<std::string> frames;
      std::vector<std::string> labels;
    };
    std::map<std::string, Group> groups;
    for (const std::string& e : zip->entry_names()) {
      if (e.empty() || e.back() == '/') continue;
      fs::path p(e);
      std::string parent = p.parent_path().generic_string();
      if (is_image_name(p) && p.parent_path().filename() == "img") {
        std::string prefix = p.parent_path().parent_path().generic_string();
        groups[prefix].frames.push_back(e);
      } else if (std::regex_match(p.filename().string(), kOtbLabel)) {
        groups[parent].labels.push_back(e);
      }
    }
    std::string stem = zip_path.filename().string();
    for (const char* suffix : {".zip", ".pkl"}) {
      size_t n = std::string(suffix).size();
      if (stem.size() > n && stem.compare(stem.size() - n, n, suffix) == 0) stem.erase(stem.size() - n);
    }
    bool any = false;
    for (auto& [prefix, g] : groups) {
      std::string name = prefix.empty() ? stem : fs::path(prefix).filename().string();
      if (g.frames.empty()) {
        fail(zip_path.string(), fmt::format("has {} but no frames {}/img/0000.jpg, ... — re-export the movie",
                                            g.labels.front(), prefix.empty() ? name : prefix));
        continue;
      }
      any = true;
      sort_frame_names(g.frames);
      std::sort(g.labels.begin(), g.labels.end());
      auto base = [&](Draft& d) {
        d.seq.path = zip_path.string();
        d.seq.zip = zip_path.string();
        d.seq.format = "zip";
        d.seq.frame_files = g.frames;
      };
      if (g.labels.empty()) {
        Draft d;
        base(d);
        d.seq.name = name;
        out_.push_back(std::move(d));
        continue;
      }
      for (const std::string& l : g.labels) {
        Draft d;
        base(d);
        std::smatch m;
        std::string fn = fs::path(l).filename().string();
        std::regex_match(fn, m, kOtbLabel);
        // One sequence per target; with several targets the name carries the target number.
        d.seq.name = g.labels.size() > 1 && m[2].matched ? name + "." + m[2].str() : name;
        d.seq.label_file = zip_path.string() + ":" + l;
        d.seq.labeled = true;
        d.has_labels = true;
        d.label_format = LabelFormat::kZip;
        std::string why;
        if (!zip->read(l, d.label_text, why)) {
          fail(d.seq.label_file, why);
          continue;
        }
        out_.push_back(std::move(d));
      }
    }
    if (!any && groups.empty()) {
      fail(zip_path.string(),
           "holds no <name>/img/NNNN.jpg frames — expected the reference's zip export "
           "(PVM_SPEC.md §7.1, tracker_tools/export_to_zip.py)");
    }
  }

  std::vector<DataIssue>* issues_;
  std::vector<Draft> out_;
  std::set<std::string> visited_;  // canonical paths of the folders scanned
};

}  // namespace

std::string no_sequence_message(const std::string& path) {
  return fmt::format(
      "no sequence found in {} — expected one of: OTB (img/ + groundtruth_rect.txt), VOT (groundtruth.txt), TLD "
      "(gt.txt), pvm (sequence.json + frames/), the reference's zip export (*.zip with <name>/img/), a video "
      "or an image folder (labels optional: boxes.csv or <name>.csv), or a folder of such sequences "
      "(see docs/datasets.md)",
      path);
}

std::vector<Draft> scan_sequences(const std::string& path, std::vector<DataIssue>* issues) {
  Scanner s(issues);
  size_t issues_before = issues ? issues->size() : 0;
  fs::path p = fs::path(path).lexically_normal();
  if (!p.has_filename() && p.has_parent_path()) p = p.parent_path();  // "data/otb/" -> "data/otb"
  s.scan_path(p);
  std::vector<Draft> out = s.take();
  if (out.empty() && (!issues || issues->size() == issues_before)) {
    if (!issues) throw DataError(no_sequence_message(path));
    issues->push_back({path, 0, no_sequence_message(path), true});
  }
  return out;
}

}  // namespace pvm::dataset_detail

namespace pvm {

std::vector<std::string> label_files_for(const std::string& data) {
  using namespace dataset_detail;
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(data, ec);
  if (ec) return {};
  if (fs::is_directory(p, ec))
    return {(p / "boxes.csv").string(), (p.parent_path() / (p.filename().string() + ".csv")).string()};
  if (!is_video_name(p)) return {};
  std::vector<std::string> out = {(p.parent_path() / (p.stem().string() + ".csv")).string()};
  bool alone = true;
  for (const auto& q : sorted_entries(p.parent_path()))
    if (q != p && fs::is_regular_file(q, ec) && (is_video_name(q) || is_image_name(q))) alone = false;
  if (alone) out.push_back((p.parent_path() / "boxes.csv").string());
  return out;
}

}  // namespace pvm
