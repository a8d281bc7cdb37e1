// Frame sources (video files, image folders, single images, cameras) and FrameStream, the cycled,
// resized playlist that feeds training (PVM_SPEC.md §3.4, §7.3).
//
// FrameStream design: on construction it makes one pass over every source, converting and resizing
// each frame and keeping it in memory while the total stays under a budget (512 MiB by default;
// environment variable PVM_FRAME_CACHE_MIB overrides it, 0 disables the cache). Like the reference,
// which preloads the whole training list, it then serves frames from memory. When the budget is
// exceeded (known up front from folder sizes and the videos' container frame counts, or found during
// the pass) the cache is dropped and the pass only counts frames (grab() for video, no decoding for
// folders); frames are then decoded again on every cycle. Either way the number of frames
// of each source is known after construction, so skip_to() is an index computation (cached) or one
// rewind plus a skip within one source (streamed), and frame n is byte-identical in both modes.
#include "pvm/frames.h"

#include "pvm/dataset.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <system_error>

#include "pvm/errors.h"
#include "pvm/stop_signals.h"

namespace fs = std::filesystem;

namespace pvm {
namespace {

constexpr const char* kImageExtensions[] = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm"};
constexpr const char* kImageExtensionList = ".png .jpg .jpeg .bmp .tif .tiff .ppm .pgm";
constexpr int64_t kDefaultCacheMiB = 512;

bool has_image_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return std::any_of(std::begin(kImageExtensions), std::end(kImageExtensions), [&](const char* e) { return ext == e; });
}

std::string no_frames_message(const std::string& path) {
  return fmt::format(
      "{} contains no decodable frames — check that it plays (ffprobe '{}'), or re-encode it "
      "(ffmpeg -i '{}' out.mp4)",
      path, path, path);
}

// The internal face of a source: skip() advances one frame as cheaply as the source allows (no
// decoding where possible); it is used to count frames and to reposition.
class SourceBase : public FrameSource {
 public:
  virtual bool skip() = 0;
  // A cheap guess of the frame count (0: unknown), used only to decide whether to try caching.
  virtual int64_t estimated_frames() const = 0;
};

// A sorted list of image files (a folder) or one image file. Images are decoded on each read so a
// folder costs no memory beyond the stream's cache.
class ImageListSource : public SourceBase {
 public:
  ImageListSource(std::string description, std::vector<std::string> files)
      : description_(std::move(description)), files_(std::move(files)) {}

  bool read(cv::Mat& out) override {
    if (next_ >= files_.size()) return false;
    const std::string& file = files_[next_];
    cv::Mat img;
    try {
      img = cv::imread(file, cv::IMREAD_ANYCOLOR);
    } catch (const cv::Exception&) {
      img.release();
    }
    if (img.empty()) {
      throw DataError(
          fmt::format("{}: cannot be decoded as an image — the file is damaged or not an image; replace it or "
                      "remove it from the folder",
                      file));
    }
    ++next_;
    out = img;
    return true;
  }
  bool skip() override {
    if (next_ >= files_.size()) return false;
    ++next_;
    return true;
  }
  void rewind() override { next_ = 0; }
  bool is_live() const override { return false; }
  std::string describe() const override { return description_; }
  int64_t estimated_frames() const override { return static_cast<int64_t>(files_.size()); }

 private:
  std::string description_;
  std::vector<std::string> files_;
  size_t next_ = 0;
};

// The sequences of a labeled dataset (a sequence folder of any format, or a folder of them) played one
// after the other as plain frames, their labels unused: unsupervised training, render and track take
// the data a supervised run or a benchmark takes.
class SequenceListSource : public SourceBase {
 public:
  SequenceListSource(std::string description, std::vector<Sequence> seqs)
      : description_(std::move(description)), seqs_(std::move(seqs)) {
    for (const Sequence& q : seqs_) total_ += q.frame_count;
  }
  bool read(cv::Mat& out) override {
    while (k_ < seqs_.size()) {
      if (!cur_) cur_ = std::make_unique<SequenceFrames>(seqs_[k_]);
      if (cur_->next(out)) return true;
      cur_.reset();
      ++k_;
    }
    return false;
  }
  bool skip() override {
    cv::Mat m;
    return read(m);
  }
  void rewind() override {
    cur_.reset();
    k_ = 0;
  }
  bool is_live() const override { return false; }
  std::string describe() const override { return description_; }
  int64_t estimated_frames() const override { return total_; }

 private:
  std::string description_;
  std::vector<Sequence> seqs_;
  std::unique_ptr<SequenceFrames> cur_;
  size_t k_ = 0;
  int64_t total_ = 0;
};

// One image file, decoded once when opened.
class SingleImageSource : public SourceBase {
 public:
  SingleImageSource(std::string path, cv::Mat img) : path_(std::move(path)), img_(std::move(img)) {}
  bool read(cv::Mat& out) override {
    if (done_) return false;
    img_.copyTo(out);
    done_ = true;
    return true;
  }
  bool skip() override {
    if (done_) return false;
    done_ = true;
    return true;
  }
  void rewind() override { done_ = false; }
  bool is_live() const override { return false; }
  std::string describe() const override { return path_ + " (image)"; }
  int64_t estimated_frames() const override { return 1; }

 private:
  std::string path_;
  cv::Mat img_;
  bool done_ = false;
};

// A video file read through FFmpeg. Rewinding reopens the file: seeking with CAP_PROP_POS_FRAMES is
// not frame-exact for every codec, reopening is.
class VideoSource : public SourceBase {
 public:
  explicit VideoSource(std::string path) : path_(std::move(path)) {
    if (!open_and_prime()) throw DataError(no_frames_message(path_));
  }
  bool read(cv::Mat& out) override {
    if (!pending_.empty()) {
      out = pending_;
      pending_ = cv::Mat();
      return true;
    }
    try {
      if (!cap_.read(out) || out.empty()) return false;
    } catch (const cv::Exception& e) {
      throw DataError(
          fmt::format("{}: a frame cannot be decoded ({}) — the video is damaged; re-encode it "
                      "(ffmpeg -i '{}' out.mp4)",
                      path_, e.what(), path_));
    }
    return true;
  }
  bool skip() override {
    if (!pending_.empty()) {
      pending_ = cv::Mat();
      return true;
    }
    try {
      return cap_.grab();
    } catch (const cv::Exception&) {
      return false;
    }
  }
  void rewind() override {
    if (!open_and_prime()) {
      throw DataError(fmt::format("{}: cannot be reopened to play it again — was it moved or changed?", path_));
    }
  }
  bool is_live() const override { return false; }
  std::string describe() const override { return path_ + " (video)"; }
  int64_t estimated_frames() const override {
    double n = cap_.get(cv::CAP_PROP_FRAME_COUNT);  // container metadata: often approximate
    return n > 0 && n < 1e12 ? static_cast<int64_t>(n) : 0;
  }

 private:
  // Opens the file and decodes its first frame (kept in pending_), so "opens but has no frame" is
  // caught at open time.
  bool open_and_prime() {
    cap_.release();
    pending_ = cv::Mat();
    try {
      if (!cap_.open(path_, cv::CAP_FFMPEG)) return false;
      if (!cap_.read(pending_) || pending_.empty()) {
        pending_ = cv::Mat();
        return false;
      }
    } catch (const cv::Exception&) {
      pending_ = cv::Mat();
      return false;
    }
    return true;
  }

  std::string path_;
  cv::VideoCapture cap_;
  cv::Mat pending_;
};

class CameraSource : public SourceBase {
 public:
  CameraSource(std::string spec, int index) : spec_(std::move(spec)), index_(index) {
    bool opened = false;
    try {
      opened = cap_.open(index_) && cap_.isOpened();
    } catch (const cv::Exception&) {
      opened = false;
    }
    if (!opened) {
      throw DataError(
          fmt::format("{}: no camera device /dev/video{} could be opened — check the device number (ls /dev/video*)",
                      spec_, index_));
    }
    if (!grab_frame(pending_)) {
      throw DataError(
          fmt::format("{}: device /dev/video{} opened but delivered no frame — it may be a metadata node or in use by "
                      "another program; try another number (ls /dev/video*)",
                      spec_, index_));
    }
  }
  bool read(cv::Mat& out) override {
    if (!pending_.empty()) {
      out = pending_;
      pending_ = cv::Mat();
      return true;
    }
    if (!grab_frame(out)) {
      throw DataError(
          fmt::format("{}: the camera stopped delivering frames — check that it is still connected", spec_));
    }
    return true;
  }
  bool skip() override {
    cv::Mat scratch;
    return read(scratch);
  }
  void rewind() override { throw DataError(fmt::format("{}: a live camera cannot be rewound", spec_)); }
  bool is_live() const override { return true; }
  std::string describe() const override { return fmt::format("{} (camera /dev/video{})", spec_, index_); }
  int64_t estimated_frames() const override { return 0; }

 private:
  bool grab_frame(cv::Mat& out) {
    try {
      return cap_.read(out) && !out.empty();
    } catch (const cv::Exception&) {
      return false;
    }
  }
  std::string spec_;
  int index_;
  cv::VideoCapture cap_;
  cv::Mat pending_;
};

std::unique_ptr<SourceBase> open_source(const std::string& path) {
  static constexpr std::string_view kCamera = "camera:";
  if (path.rfind(kCamera, 0) == 0) {
    std::string num = path.substr(kCamera.size());
    bool digits = !num.empty() && num.size() <= 6 &&
                  std::all_of(num.begin(), num.end(), [](unsigned char c) { return std::isdigit(c); });
    if (!digits) {
      throw DataError(fmt::format("{}: the camera number must be a non-negative integer, e.g. camera:0", path));
    }
    return std::make_unique<CameraSource>(path, std::stoi(num));
  }

  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) {
    if (ec && ec != std::errc::no_such_file_or_directory) {
      throw DataError(
          fmt::format("{}: cannot be accessed ({}) — check the path and its permissions", path, ec.message()));
    }
    throw DataError(
        fmt::format("{} does not exist — check the path (relative paths start from the current "
                    "folder {})",
                    path, fs::current_path(ec).string()));
  }

  if (fs::is_directory(st)) {
    std::vector<std::string> files;
    try {
      for (const fs::directory_entry& e : fs::directory_iterator(path)) {
        // Hidden files (".thumb.png", macOS "._frame.png") are not frames.
        if (e.is_regular_file() && has_image_extension(e.path()) && e.path().filename().string()[0] != '.')
          files.push_back(e.path().string());
      }
    } catch (const fs::filesystem_error& e) {
      throw DataError(fmt::format("folder {} cannot be listed ({}) — check its permissions", path, e.code().message()));
    }
    if (files.empty()) {
      // A labeled dataset (an OTB, VOT, TLD or pvm sequence folder, or a folder of them): its frames.
      std::vector<Sequence> seqs;
      std::string as_dataset;  // why it is not a readable labeled dataset either
      try {
        seqs = load_sequences(path);
      } catch (const DataError& e) {
        seqs.clear();
        as_dataset = e.what();
      }
      if (!seqs.empty()) {
        int64_t n = 0;
        for (const Sequence& q : seqs) n += q.frame_count;
        std::string desc = fmt::format("{} ({} sequence(s), {} frames; labels not used)", path, seqs.size(), n);
        return std::make_unique<SequenceListSource>(std::move(desc), std::move(seqs));
      }
      // A folder that holds sequences but whose labels fail (one label file short): that error, which
      // says what to fix, rather than "no images".
      bool has_subfolders = false;
      for (const fs::directory_entry& e : fs::directory_iterator(path, ec))
        has_subfolders = has_subfolders || e.is_directory(ec);
      if (!as_dataset.empty() && (has_subfolders || !label_files_for(path).empty()) &&
          as_dataset.find("no sequence") == std::string::npos && as_dataset.find("holds no") == std::string::npos)
        throw DataError(fmt::format("folder {} has no images of its own, and read as a labeled dataset (its sequences' "
                                    "frames) it fails: {} — fix that, or point to a folder of frames",
                                    path, as_dataset));
      throw DataError(
          fmt::format("folder {} contains no images ({}) — point to a folder of frames, a video file or camera:N", path,
                      kImageExtensionList));
    }
    sort_frame_files(files);
    std::string desc = fmt::format("{} ({} images)", path, files.size());
    return std::make_unique<ImageListSource>(std::move(desc), std::move(files));
  }

  if (!fs::is_regular_file(st)) {
    throw DataError(fmt::format(
        "{} is neither a regular file nor a folder — give a video, an image, a folder of images, or camera:N", path));
  }

  if (has_image_extension(path)) {
    cv::Mat img;
    try {
      img = cv::imread(path, cv::IMREAD_ANYCOLOR);
    } catch (const cv::Exception&) {
      img.release();
    }
    if (img.empty())
      throw DataError(fmt::format("{}: cannot be decoded as an image — the file is damaged or not an image; replace it",
                                  path));
    return std::make_unique<SingleImageSource>(path, std::move(img));
  }
  // FFmpeg renders text files as video (its "tty" demuxer draws .txt files as ANSI art): a label file
  // given as --data would train on pictures of its text.
  {
    std::string ext = fs::path(path).extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    for (const char* t : {".txt", ".csv", ".json", ".md", ".xml", ".yaml", ".yml", ".ini", ".log", ".html", ".nfo",
                          ".asc", ".ans", ".diz"})
      if (ext == t)
        throw DataError(fmt::format(
            "{} is a text file ({}), not a video or an image — labels go with their frames as a labeled sequence "
            "(--supervised --data FOLDER, docs/datasets.md); give a video, an image, a folder of images or camera:N",
            path, ext));
  }
  return std::make_unique<VideoSource>(path);
}

int cv_interpolation(Resize r) {
  switch (r) {
    case Resize::kCubic:
      return cv::INTER_CUBIC;
    case Resize::kLinear:
      return cv::INTER_LINEAR;
    case Resize::kArea:
      return cv::INTER_AREA;
    case Resize::kNearest:
      return cv::INTER_NEAREST;
  }
  return cv::INTER_CUBIC;
}

int64_t cache_budget_bytes() {
  int64_t mib = kDefaultCacheMiB;
  if (const char* env = std::getenv("PVM_FRAME_CACHE_MIB")) {
    char* end = nullptr;
    errno = 0;
    long long v = std::strtoll(env, &end, 10);
    if (errno != 0 || end == env || *end != '\0' || v < 0 || v > (int64_t{1} << 40)) {
      throw DataError(
          fmt::format("PVM_FRAME_CACHE_MIB='{}' is not a non-negative number of MiB — unset it or give e.g. 512", env));
    }
    mib = v;
  }
  return mib * 1024 * 1024;
}

}  // namespace

std::unique_ptr<FrameSource> open_frame_source(const std::string& path) { return open_source(path); }

struct FrameStream::Impl {
  std::vector<std::string> paths;
  int size = 0;
  int channels = 3;
  int interp = cv::INTER_CUBIC;
  std::vector<std::unique_ptr<SourceBase>> sources;
  bool live = false;

  std::vector<int64_t> counts;  // frames of each source (non-live)
  int64_t total = 0;            // frames per cycle (non-live)
  std::vector<cv::Mat> cache;   // every frame of the cycle, prepared, when it fits the budget
  bool cached = false;

  int64_t delivered = 0;
  // Streaming position: source `cur` has delivered `cur_index` frames of this cycle.
  size_t cur = 0;
  int64_t cur_index = 0;
  cv::Mat raw;
  cv::Mat current;

  // Channel conversion and square resize (§7.3). Reducing channels before the resize and expanding
  // after it does the resize on the fewest bytes; the order is fixed, so output is deterministic.
  void prepare(const cv::Mat& in, cv::Mat& out, const SourceBase& from) const {
    cv::Mat src = in;
    if (src.depth() != CV_8U) {
      cv::Mat tmp;
      double scale = src.depth() == CV_16U ? 1.0 / 256.0 : 1.0;
      src.convertTo(tmp, CV_8U, scale);
      src = tmp;
    }
    const int in_ch = src.channels();
    if (in_ch != 1 && in_ch != 3 && in_ch != 4) {
      throw DataError(fmt::format("{}: frames with {} channels are not supported — convert to BGR or grey",
                                  from.describe(), in_ch));
    }
    cv::Mat reduced;
    if (channels == 1 && in_ch == 3) {
      cv::cvtColor(src, reduced, cv::COLOR_BGR2GRAY);
    } else if (channels == 1 && in_ch == 4) {
      cv::cvtColor(src, reduced, cv::COLOR_BGRA2GRAY);
    } else if (channels == 3 && in_ch == 4) {
      cv::cvtColor(src, reduced, cv::COLOR_BGRA2BGR);
    } else {
      reduced = src;
    }
    cv::Mat resized;
    if (reduced.cols == size && reduced.rows == size) {
      resized = reduced.clone();
    } else {
      cv::resize(reduced, resized, cv::Size(size, size), 0, 0, interp);
    }
    if (channels == 3 && resized.channels() == 1) {
      cv::cvtColor(resized, out, cv::COLOR_GRAY2BGR);
    } else {
      out = resized;
    }
  }

  // Next raw frame of the streamed cycle, moving to the next source (and wrapping) at each end.
  void read_streamed(cv::Mat& out) {
    if (live) {
      sources[0]->read(out);
      return;
    }
    while (cur_index >= counts[cur]) {
      cur = (cur + 1) % sources.size();
      cur_index = 0;
      sources[cur]->rewind();
    }
    if (!sources[cur]->read(out)) {
      throw DataError(
          fmt::format("{} ended after {} frames although it had {} when the stream was opened — was the file changed?",
                      sources[cur]->describe(), cur_index, counts[cur]));
    }
    ++cur_index;
  }

  // Rewinds and advances so that the next streamed frame is cycle position `pos`.
  void seek_streamed(int64_t pos) {
    size_t k = 0;
    while (pos >= counts[k]) {
      pos -= counts[k];
      ++k;
    }
    cur = k;
    cur_index = 0;
    sources[cur]->rewind();
    for (; cur_index < pos; ++cur_index) {
      if (!sources[cur]->skip()) {
        throw DataError(fmt::format(
            "{} ended after {} frames although it had {} when the stream was opened — was the file changed?",
            sources[cur]->describe(), cur_index, counts[cur]));
      }
    }
  }

  // The construction pass: counts frames, fills the cache while it fits the budget.
  void first_pass() {
    const int64_t frame_bytes = int64_t{size} * size * channels;
    const int64_t budget = cache_budget_bytes();
    int64_t estimate = 0;
    for (const auto& s : sources) estimate += s->estimated_frames();
    // Known not to fit: count only, so that the pass stays cheap for large datasets.
    bool caching = budget >= frame_bytes && estimate <= budget / frame_bytes;
    int64_t cached_bytes = 0;
    counts.assign(sources.size(), 0);
    for (size_t k = 0; k < sources.size(); ++k) {
      SourceBase& s = *sources[k];
      for (;;) {
        // Ctrl-C while a long video is read: nothing has been trained or written yet.
        StopSignals::throw_if_received("while the data was being read; nothing was trained or written");
        if (caching) {
          if (!s.read(raw)) break;
          if (cached_bytes + frame_bytes > budget) {
            caching = false;
            cache.clear();
            cache.shrink_to_fit();
          } else {
            cv::Mat f;
            prepare(raw, f, s);
            cache.push_back(std::move(f));
            cached_bytes += frame_bytes;
          }
        } else if (!s.skip()) {
          break;
        }
        ++counts[k];
      }
      total += counts[k];
    }
    cached = caching;
    if (cached) {
      sources.clear();  // everything is in memory; release decoders and file handles
    } else if (total > 0) {
      seek_streamed(0);
    }
  }
};

FrameStream::FrameStream(std::vector<std::string> paths, int size, int channels, Resize interp)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (paths.empty()) {
    throw DataError("no frame source given — pass at least one video, image folder, image or camera:N");
  }
  if (size <= 0 || size > 16384) {
    throw DataError(fmt::format("frame size {} is out of range — use a positive size such as 80", size));
  }
  if (channels != 1 && channels != 3) {
    throw DataError(fmt::format("{} channels requested — frames can be 3 (BGR) or 1 (grey)", channels));
  }
  m.paths = std::move(paths);
  m.size = size;
  m.channels = channels;
  m.interp = cv_interpolation(interp);
  for (const std::string& p : m.paths) m.sources.push_back(open_source(p));
  for (const auto& s : m.sources) {
    if (s->is_live() && m.sources.size() > 1) {
      throw DataError(
          fmt::format("{} is a live camera: it must be the only source of a frame stream (it never "
                      "ends, so the sources after it would never play)",
                      s->describe()));
    }
  }
  m.live = m.sources[0]->is_live();
  if (m.live) return;
  m.first_pass();
  if (m.total == 0) {
    std::string list;
    for (const std::string& p : m.paths) list += (list.empty() ? "" : ", ") + p;
    throw DataError(
        fmt::format("the frame sources {} yield no frame at all — check that they hold images or "
                    "decodable video",
                    list));
  }
}

void sort_frame_files(std::vector<std::string>& files) {
  // Each name as (text before its trailing digits, the digits); numeric order applies when the text is
  // the same for every name and every name has digits.
  struct Key {
    std::string name, prefix, digits;
  };
  std::vector<Key> keys;
  keys.reserve(files.size());
  for (const std::string& f : files) {
    Key k;
    k.name = fs::path(f).filename().string();
    const std::string stem = fs::path(f).stem().string();
    size_t d = stem.size();
    while (d > 0 && std::isdigit(static_cast<unsigned char>(stem[d - 1]))) --d;
    k.prefix = stem.substr(0, d);
    k.digits = stem.substr(d);
    k.digits.erase(0, std::min(k.digits.find_first_not_of('0'), k.digits.size() - (k.digits.empty() ? 0 : 1)));
    keys.push_back(std::move(k));
  }
  const bool numeric = !keys.empty() && std::all_of(keys.begin(), keys.end(), [&](const Key& k) {
    return !k.digits.empty() && k.prefix == keys.front().prefix;
  });
  std::vector<size_t> order(files.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const Key &x = keys[a], &y = keys[b];
    if (numeric && x.digits != y.digits)
      return x.digits.size() != y.digits.size() ? x.digits.size() < y.digits.size() : x.digits < y.digits;
    return x.name < y.name;
  });
  std::vector<std::string> sorted;
  sorted.reserve(files.size());
  for (size_t i : order) sorted.push_back(std::move(files[i]));
  files = std::move(sorted);
}

FrameStream::~FrameStream() = default;

const cv::Mat& FrameStream::next() {
  Impl& m = *impl_;
  if (m.cached) {
    // A copy, so that a caller writing into the returned frame cannot damage the cache.
    m.cache[static_cast<size_t>(m.delivered % m.total)].copyTo(m.current);
  } else {
    m.read_streamed(m.raw);
    m.prepare(m.raw, m.current, *m.sources[m.live ? 0 : m.cur]);
  }
  ++m.delivered;
  return m.current;
}

int64_t FrameStream::delivered() const { return impl_->delivered; }

int64_t FrameStream::frames_per_cycle() const { return impl_->live ? 0 : impl_->total; }

void FrameStream::skip_to(int64_t delivered) {
  Impl& m = *impl_;
  if (delivered < 0) {
    throw DataError(fmt::format("skip_to({}): a frame count cannot be negative", delivered));
  }
  if (!m.live && !m.cached) m.seek_streamed(delivered % m.total);
  m.delivered = delivered;
}

bool FrameStream::is_live() const { return impl_->live; }

const std::vector<std::string>& FrameStream::paths() const { return impl_->paths; }

std::string FrameStream::describe() const {
  const Impl& m = *impl_;
  std::string kind = m.channels == 3 ? "BGR" : "grey";
  if (m.live) {
    return fmt::format("{} live, {}x{} {}", m.paths[0], m.size, m.size, kind);
  }
  std::string list;
  for (const std::string& p : m.paths) list += (list.empty() ? "" : ", ") + p;
  return fmt::format("{} ({} source{}, {} frames a cycle, {}x{} {}, {})", list, m.paths.size(),
                     m.paths.size() == 1 ? "" : "s", m.total, m.size, m.size, kind,
                     m.cached ? "cached in memory" : "decoded on each cycle");
}

bool video_reads_back(const std::string& path, long frames_written) {
  if (frames_written <= 0) return true;
  cv::VideoCapture cap(path, cv::CAP_FFMPEG);
  if (!cap.isOpened()) return false;
  const double n = cap.get(cv::CAP_PROP_FRAME_COUNT);
  if (n > 0 && n < static_cast<double>(frames_written)) return false;
  if (frames_written > 1 && !cap.set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(frames_written - 1))) return false;
  cv::Mat last;
  return cap.read(last) && !last.empty();
}

}  // namespace pvm
