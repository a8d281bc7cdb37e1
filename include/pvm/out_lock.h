// One run at a time in an output folder: two runs into one --out wrote over each other's files (pvm
// train's snapshots and log, an experiment's stage records, bench's staging folder). An flock on a
// hidden file in the folder, held for the run and removed at its end. Header-only.
#pragma once
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <string>

#include "pvm/errors.h"

namespace pvm {

class OutLock {
 public:
  // Throws UsageError naming `what` (e.g. "pvm train") when another run holds the lock of `dir`. A
  // folder where no lock can be taken (no flock on that file system, not writable) is left unlocked:
  // writing into it reports its own errors.
  OutLock(const std::string& dir, const std::string& name, const std::string& what)
      : path_((std::filesystem::path(dir) / name).string()) {
    // A run that ends unlinks the file while holding its lock; one that opened the file before the
    // unlink and locks it afterwards holds a lock nobody else sees, so the lock must be on the file
    // the path names now (a few tries).
    for (int attempt = 0; attempt < 8; ++attempt) {
      fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
      if (fd_ < 0) return;
      if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
        const int err = errno;
        ::close(fd_);
        fd_ = -1;
        if (err == EWOULDBLOCK)
          throw UsageError("another " + what + " is writing into '" + dir +
                           "' — wait for it to finish, or choose another output folder");
        return;
      }
      struct stat held {}, named {};
      if (::fstat(fd_, &held) == 0 && ::stat(path_.c_str(), &named) == 0 && held.st_ino == named.st_ino &&
          held.st_dev == named.st_dev)
        return;
      ::close(fd_);
      fd_ = -1;
    }
  }
  ~OutLock() { release(); }
  OutLock(const OutLock&) = delete;
  OutLock& operator=(const OutLock&) = delete;
  void release() {
    if (fd_ < 0) return;
    ::unlink(path_.c_str());
    ::close(fd_);
    fd_ = -1;
  }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace pvm
