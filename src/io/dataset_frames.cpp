// Reading a sequence's frames: image files (imread), entries of a zip export (libzip + imdecode) and
// videos (VideoCapture, counted by grabbing). SequenceFrames is the throwing face of FramePlayer.
#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>

#include "io/dataset_internal.h"
#include "pvm/errors.h"

namespace pvm::dataset_detail {

ZipReader::ZipReader(const std::string& path) : path_(path) {
  int err = 0;
  zip_ = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (!zip_) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, err);
    std::string why = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw DataError(
        fmt::format("{}: cannot be opened as a zip archive ({}) — check that it is a complete .zip "
                    "(unzip -t '{}')",
                    path, why, path));
  }
}

ZipReader::~ZipReader() {
  if (zip_) zip_discard(zip_);  // read-only: nothing to write back
}

std::vector<std::string> ZipReader::entry_names() const {
  std::vector<std::string> out;
  zip_int64_t n = zip_get_num_entries(zip_, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* name = zip_get_name(zip_, static_cast<zip_uint64_t>(i), 0);
    if (name) out.emplace_back(name);
  }
  return out;
}

bool ZipReader::read(const std::string& entry, std::string& out, std::string& why) const {
  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_stat(zip_, entry.c_str(), 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE)) {
    why = fmt::format("entry {} is missing from {} — re-export the archive", entry, path_);
    return false;
  }
  zip_file_t* f = zip_fopen(zip_, entry.c_str(), 0);
  if (!f) {
    why = fmt::format("entry {} of {} cannot be opened ({}) — re-export the archive", entry, path_, zip_strerror(zip_));
    return false;
  }
  out.resize(static_cast<size_t>(st.size));
  zip_int64_t got = st.size ? zip_fread(f, out.data(), st.size) : 0;
  zip_fclose(f);
  if (got < 0 || static_cast<zip_uint64_t>(got) != st.size) {
    why = fmt::format("entry {} of {} is truncated or corrupt (read {} of {} bytes) — re-export the archive", entry,
                      path_, got, st.size);
    return false;
  }
  return true;
}

void count_video_frames(const std::string& video, int& frames, int& width, int& height) {
  cv::VideoCapture cap;
  if (!cap.open(video, cv::CAP_FFMPEG) && !cap.open(video)) {
    throw DataError(
        fmt::format("{}: cannot be opened as a video — check that it plays (ffprobe '{}') or re-encode "
                    "it (ffmpeg -i '{}' out.mp4)",
                    video, video, video));
  }
  cv::Mat first;
  if (!cap.read(first) || first.empty()) {
    throw DataError(fmt::format("{}: has no decodable frame — check that it plays (ffprobe '{}')", video, video));
  }
  width = first.cols;
  height = first.rows;
  frames = 1;
  while (cap.grab()) ++frames;  // the container's CAP_PROP_FRAME_COUNT is often wrong
}

FramePlayer::FramePlayer(const Sequence& seq) : seq_(seq) {
  if (!seq.zip.empty()) {
    zip_ = std::make_unique<ZipReader>(seq.zip);
  } else if (!seq.video.empty()) {
    video_ = std::make_unique<cv::VideoCapture>();
    if (!video_->open(seq.video, cv::CAP_FFMPEG) && !video_->open(seq.video)) {
      throw DataError(
          fmt::format("{}: cannot be opened as a video — check that it plays (ffprobe '{}')", seq.video, seq.video));
    }
  }
}

FramePlayer::~FramePlayer() = default;

FramePlayer::Result FramePlayer::next(cv::Mat& out, std::string& what) {
  if (video_) {
    if (video_done_ || !video_->read(out) || out.empty()) {
      video_done_ = true;
      return Result::kEnd;
    }
    ++index_;
    return Result::kFrame;
  }
  if (index_ + 1 >= static_cast<int>(seq_.frame_files.size())) return Result::kEnd;
  ++index_;
  const std::string& file = seq_.frame_files[static_cast<size_t>(index_)];
  if (zip_) {
    std::string bytes, why;
    if (!zip_->read(file, bytes, why)) {
      what = why;
      return Result::kUnreadable;
    }
    cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, bytes.data());
    out = bytes.empty() ? cv::Mat() : cv::imdecode(buf, cv::IMREAD_COLOR);
    if (out.empty()) {
      what =
          fmt::format("{}:{}: frame {} cannot be decoded as an image — re-export the archive", seq_.zip, file, index_);
      return Result::kUnreadable;
    }
    return Result::kFrame;
  }
  out = cv::imread(file, cv::IMREAD_COLOR);
  if (out.empty()) {
    what = fmt::format(
        "{}: frame {} cannot be read as an image — replace the file or remove the frame and its "
        "label line",
        file, index_);
    return Result::kUnreadable;
  }
  return Result::kFrame;
}

}  // namespace pvm::dataset_detail

namespace pvm {

struct SequenceFrames::Impl {
  explicit Impl(const Sequence& s) : seq(s), player(seq) {}
  Sequence seq;  // a copy, so the caller's Sequence may go away
  dataset_detail::FramePlayer player;
};

SequenceFrames::SequenceFrames(const Sequence& seq) : impl_(std::make_unique<Impl>(seq)) {}
SequenceFrames::~SequenceFrames() = default;

bool SequenceFrames::next(cv::Mat& out) {
  std::string what;
  switch (impl_->player.next(out, what)) {
    case dataset_detail::FramePlayer::Result::kFrame:
      return true;
    case dataset_detail::FramePlayer::Result::kUnreadable:
      throw DataError(what);
    case dataset_detail::FramePlayer::Result::kEnd:
      break;
  }
  const Sequence& s = impl_->seq;
  int played = impl_->player.index() + 1;
  if (!s.video.empty() && s.frame_count > 0 && played < s.frame_count) {
    throw DataError(
        fmt::format("{}: the video ended after {} frames but {} were counted when it was loaded — the "
                    "file changed or is damaged; re-encode it (ffmpeg -i '{}' out.mp4)",
                    s.video, played, s.frame_count, s.video));
  }
  return false;
}

int SequenceFrames::index() const { return impl_->player.index(); }

}  // namespace pvm
