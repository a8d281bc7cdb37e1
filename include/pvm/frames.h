// Frame sources: video files (anything OpenCV/FFmpeg reads), image folders (sorted by name), single
// images, camera devices ("camera:N"), and lists of them played in order and cycled (PVM_SPEC.md §3.4).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace pvm {

// One input (a video, an image folder, one image or a camera), frames at native size, BGR (or grey
// for 1-channel output) uint8.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Reads the next frame into `out`; returns false at the end (never for a camera). Throws DataError
  // when a frame cannot be decoded (names the file).
  virtual bool read(cv::Mat& out) = 0;
  // Starts again from the first frame. Throws DataError for a camera.
  virtual void rewind() = 0;
  virtual bool is_live() const = 0;
  virtual std::string describe() const = 0;
};

// Opens `path`: "camera:N" (device N), a folder (images sorted by name; .png .jpg .jpeg .bmp .tif
// .tiff .ppm .pgm), an image file, or a video file. Throws DataError naming the path and the fix
// when it does not exist, cannot be opened, or yields no frame (empty folder, zero-frame video,
// absent camera).
std::unique_ptr<FrameSource> open_frame_source(const std::string& path);

// Image files in playing order, by their file names: by number when every name is a number (9.jpg
// before 10.jpg) or every name is one common text followed by a number (frame_2.png before
// frame_10.png); otherwise in name (byte) order. Every reader of image folders uses it.
void sort_frame_files(std::vector<std::string>& files);

// Whether a video just written with `frames_written` frames reads back whole: it opens, its header
// claims no fewer frames, and its last frame decodes (a full disk or a file-size limit cuts a video
// off, and cv::VideoWriter says nothing; AVI headers claim frames that are not there).
bool video_reads_back(const std::string& path, long frames_written);

// Interpolation used to bring frames to the model input (§3.4: training uses cubic).
enum class Resize { kCubic, kLinear, kArea, kNearest };

// A playlist of sources played in order and cycled forever, each frame converted to `channels`
// (3: BGR, 1: grey) and resized (square squash, §7.3) to size × size.
// Contract: next() never returns an empty Mat; the n-th frame delivered is the same for the same
// list whatever else happens (deterministic), so skip_to() after a restart reproduces the stream.
class FrameStream {
 public:
  FrameStream(std::vector<std::string> paths, int size, int channels, Resize interp = Resize::kCubic);
  ~FrameStream();
  FrameStream(const FrameStream&) = delete;
  FrameStream& operator=(const FrameStream&) = delete;

  // The next frame (size × size, CV_8UC3 or CV_8UC1). The reference stays valid until the next call.
  const cv::Mat& next();
  // Number of frames delivered so far.
  int64_t delivered() const;
  // Frames in one cycle of the list (0 for a live camera).
  int64_t frames_per_cycle() const;
  // Repositions so that the next frame is frame number `delivered` of the (cycled) stream.
  // For a live camera it only sets the counter.
  void skip_to(int64_t delivered);
  bool is_live() const;
  const std::vector<std::string>& paths() const;
  std::string describe() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pvm
