// Output files written whole or not at all. A PendingFile is written under a temporary name beside its
// target (".partial.PID.N" before the extension, which stays last so that OpenCV picks the same
// container; the process id and a counter keep two runs, or two outputs of one run, apart) and renamed
// over the target by commit() (or over another name by commit_as(): an interrupted `pvm render` keeps
// what it rendered beside its target); if the command fails first, the destructor removes it.
// PendingFiles does the same for a set of files (stills) committed together.
#pragma once
#include <signal.h>
#include <unistd.h>

#include <cerrno>

#include <atomic>
#include <filesystem>
#include <memory>
#include <opencv2/videoio.hpp>
#include <string>
#include <system_error>
#include <vector>

#include "pvm/errors.h"
#include "pvm/frames.h"

namespace pvm {

class PendingFile {
 public:
  // The most characters a temporary name adds to its target's: ".partial.", a process id (Linux's are
  // at most 4194304, 7 digits), ".", the counter (7 digits: ten million files in one run).
  static constexpr size_t kTempNameAdded = 9 + 7 + 1 + 7;

  explicit PendingFile(std::string target) : target_(std::move(target)) {
    if (target_.empty()) return;
    // A target that exists and is not a plain file (a device such as /dev/null or /dev/stdout, a FIFO,
    // a symbolic link) is written as it is: renaming over it would replace the node itself.
    std::error_code ec;
    const auto st = std::filesystem::symlink_status(target_, ec);
    if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
      temp_ = target_;
      direct_ = true;
      return;
    }
    static std::atomic<int> counter{0};
    const std::filesystem::path t(target_);
    remove_stale(t);
    temp_ = (t.parent_path() / (t.stem().string() + ".partial." + std::to_string(::getpid()) + "." +
                                std::to_string(counter++) + t.extension().string()))
                .string();
  }
  ~PendingFile() {
    if (!temp_.empty() && !committed_ && !direct_) {
      std::error_code ec;
      std::filesystem::remove(temp_, ec);
    }
  }
  PendingFile(const PendingFile&) = delete;
  PendingFile& operator=(const PendingFile&) = delete;

  // Where to write ("" when there is no target).
  const std::string& path() const { return temp_; }
  const std::string& target() const { return target_; }
  // Temporary files of this target left by a run that was killed (its process is gone): removed, so they
  // do not pile up (or, inside a data folder, get read as data).
  static void remove_stale(const std::filesystem::path& t) {
    namespace fs = std::filesystem;
    const std::string prefix = t.stem().string() + ".partial.", ext = t.extension().string();
    std::error_code ec;
    const fs::path dir = t.parent_path().empty() ? fs::path(".") : t.parent_path();
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string n = e.path().filename().string();
      if (n.size() <= prefix.size() + ext.size() || n.rfind(prefix, 0) != 0 ||
          n.compare(n.size() - ext.size(), ext.size(), ext) != 0)
        continue;
      const std::string mid = n.substr(prefix.size(), n.size() - prefix.size() - ext.size());  // PID.N
      const size_t dot = mid.find('.');
      if (dot == std::string::npos || dot == 0 || dot > 9 || mid.find_first_not_of("0123456789.") != std::string::npos)
        continue;
      const long pid = std::stol(mid.substr(0, dot));
      if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
        std::error_code rec;
        fs::remove(e.path(), rec);
      }
    }
  }

  void commit() { commit_as(target_); }
  // Puts the file in place under `name` instead of its target (beside it: a rename, in one folder).
  void commit_as(const std::string& name) {
    if (temp_.empty() || committed_ || direct_) return;
    std::error_code ec;
    std::filesystem::rename(temp_, name, ec);
    if (ec) throw DataError("cannot write " + name + ": " + ec.message() + " — check the folder");
    committed_ = true;
  }
  // Written in place (a device, a FIFO, a symbolic link): there is no temporary file to commit.
  bool direct() const { return direct_; }
  // For a video that cv::VideoWriter wrote (and released): the writer reports no errors, so a full disk
  // or a file-size limit left a truncated file that no player opens. The file is read back: one that
  // does not open, says it holds fewer frames than were written, or whose last frame cannot be decoded
  // (an AVI's header is rewritten in place even when its frames were cut off) is an error.
  // `name`: what the video is to be put in place as (the target, unless commit_as).
  void check_video(long frames_written, const std::string& name = {}) const {
    if (temp_.empty() || direct_ || frames_written <= 0) return;
    if (!video_reads_back(temp_, frames_written))
      throw DataError("cannot write the video " + (name.empty() ? target_ : name) +
                      ": the file written cannot be read back whole (is the disk full, or a file-size limit set?) — "
                      "free some space or choose another path");
  }
  void commit_video(long frames_written) { commit_video_as(frames_written, target_); }
  void commit_video_as(long frames_written, const std::string& name) {
    if (committed_) return;
    check_video(frames_written, name);
    commit_as(name);
  }

 private:
  std::string target_, temp_;
  bool committed_ = false;
  bool direct_ = false;
};

class PendingFiles {
 public:
  // A file to write: returns the temporary path to write it under.
  const std::string& add(std::string target) {
    files_.push_back(std::make_unique<PendingFile>(std::move(target)));
    return files_.back()->path();
  }
  void commit() {
    for (auto& f : files_) f->commit();
  }
  // Each file under `name(target)` instead of its target.
  template <class Name>
  void commit_as(Name&& name) {
    for (auto& f : files_) f->commit_as(name(f->target()));
  }

 private:
  std::vector<std::unique_ptr<PendingFile>> files_;
};

}  // namespace pvm
