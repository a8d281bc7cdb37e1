// Output files written whole or not at all. A PendingFile is written under a temporary name beside its
// target (".partial" before the extension, which stays last so that OpenCV picks the same container)
// and renamed over the target by commit(); if the command fails first, the destructor removes it.
// PendingFiles collects files written under their final names (stills) to remove them the same way.
#pragma once
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "pvm/errors.h"

namespace pvm {

class PendingFile {
 public:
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
    const std::filesystem::path t(target_);
    temp_ = (t.parent_path() / (t.stem().string() + ".partial" + t.extension().string())).string();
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
  void commit() {
    if (temp_.empty() || committed_ || direct_) return;
    std::error_code ec;
    std::filesystem::rename(temp_, target_, ec);
    if (ec) throw UsageError("cannot write " + target_ + ": " + ec.message() + " — check the folder");
    committed_ = true;
  }

 private:
  std::string target_, temp_;
  bool committed_ = false;
  bool direct_ = false;
};

class PendingFiles {
 public:
  ~PendingFiles() {
    if (committed_) return;
    std::error_code ec;
    for (const auto& f : files_) std::filesystem::remove(f, ec);
  }
  void add(std::string file) { files_.push_back(std::move(file)); }
  void commit() { committed_ = true; }

 private:
  std::vector<std::string> files_;
  bool committed_ = false;
};

}  // namespace pvm
