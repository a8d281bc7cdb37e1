// Outputs written whole or not at all, for commands that write a folder of results into an --out that
// may hold an earlier run's (pvm bench, pvm approach): everything goes into a hidden staging folder
// inside --out, and publish() replaces the earlier run's entries with it once the whole run has
// succeeded. A run that fails (an exception, so the object is destroyed unpublished; SIGINT and SIGTERM
// become one through StopSignals::throw_if_received) removes the staging folder, and --out too if this
// run made it and it is empty. A run killed outright (SIGKILL, a crash) leaves only the hidden staging
// folder, which the next run to the same --out removes. Header-only.
#pragma once
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "pvm/errors.h"
#include "pvm/out_lock.h"

namespace pvm {

// The longest last name a file system takes (NAME_MAX on Linux).
inline constexpr size_t kNameMax = 255;

// An output that is written under a longer name beside it first (a staging folder, a temporary file)
// and put in place at the end: refused before any work when that would fail only then. A dangling
// symbolic link, and a last name that is too long once `added` bytes are added (file systems count
// bytes, so a name in UTF-8 reaches the limit in fewer characters) (`how` says what
// is written beside it: "synth stages the output beside it"). `shown` is the path as given; throws
// UsageError naming `option`.
inline void check_output_name(const std::filesystem::path& out, const std::string& option, const std::string& shown,
                              size_t added, const std::string& how) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_symlink(fs::symlink_status(out, ec)) && !fs::exists(out, ec))
    throw UsageError(option + " " + shown + ": is a symbolic link to nothing (" + fs::read_symlink(out, ec).string() +
                     ") — make its target, or choose another " + option);
  const size_t n = out.filename().string().size();
  if (n > kNameMax - added)
    throw UsageError(option + " " + shown + ": its last name is " + std::to_string(n) + " bytes long, and " + how +
                     " under a name up to " + std::to_string(added) + " bytes longer; at most " +
                     std::to_string(kNameMax - added) + " bytes (a file system's limit: " +
                     std::to_string(kNameMax) + ") — choose a shorter name");
}

class StagingFolder {
 public:
  // Makes `out` (if needed) and an empty `out/hidden_name`; throws UsageError naming `option` when either
  // cannot be made.
  // `what` names the command for a second run into the same `out`, which is refused (it once removed
  // the first one's staging folder).
  StagingFolder(const std::filesystem::path& out, const std::string& hidden_name, const std::string& option,
                const std::string& what)
      : out_(out), stage_(out / hidden_name) {
    namespace fs = std::filesystem;
    std::error_code ec;
    made_out_ = !fs::exists(out_, ec);
    fs::create_directories(out_, ec);
    if (ec || !fs::is_directory(out_))
      throw UsageError("cannot create the output folder '" + out_.string() + "'" + (ec ? ": " + ec.message() : "") +
                       " — choose another " + option);
    lock_ = std::make_unique<OutLock>(out_.string(), hidden_name + ".lock", what);
    fs::remove_all(stage_, ec);
    fs::create_directories(stage_, ec);
    if (ec) throw UsageError("cannot create '" + stage_.string() + "': " + ec.message() + " — choose another " + option);
  }
  ~StagingFolder() {
    if (lock_) lock_->release();
    if (published_) return;
    std::error_code e;
    std::filesystem::remove_all(stage_, e);
    if (made_out_ && std::filesystem::is_empty(out_, e)) std::filesystem::remove(out_, e);
  }
  StagingFolder(const StagingFolder&) = delete;
  StagingFolder& operator=(const StagingFolder&) = delete;

  const std::filesystem::path& path() const { return stage_; }

  // Removes `earlier` (an earlier run's entries of out), then moves every entry of the staging folder
  // into out.
  void publish(const std::vector<std::filesystem::path>& earlier) {
    namespace fs = std::filesystem;
    std::error_code ec;
    for (const auto& p : earlier) {
      fs::remove_all(p, ec);
      if (ec)
        throw UsageError("cannot replace " + p.string() + " of an earlier run: " + ec.message() +
                         " — remove it, or choose another output folder");
    }
    for (const auto& e : fs::directory_iterator(stage_, ec)) {
      fs::rename(e.path(), out_ / e.path().filename(), ec);
      if (ec) throw UsageError("cannot move " + e.path().string() + " into " + out_.string() + ": " + ec.message());
    }
    fs::remove_all(stage_, ec);
    published_ = true;
  }

 private:
  std::filesystem::path out_, stage_;
  bool made_out_ = false, published_ = false;
  std::unique_ptr<OutLock> lock_;
};

}  // namespace pvm
