// Outputs written whole or not at all, for commands that write a folder of results into an --out that
// may hold an earlier run's (pvm bench, pvm approach): everything goes into a hidden staging folder
// inside --out, and publish() replaces the earlier run's entries with it once the whole run has
// succeeded. A run that fails (an exception, so the object is destroyed unpublished; SIGINT and SIGTERM
// become one through StopSignals::throw_if_received) removes the staging folder, and --out too if this
// run made it and it is empty. A run killed outright (SIGKILL, a crash) leaves only the hidden staging
// folder, which the next run to the same --out removes. Header-only.
#pragma once
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "pvm/errors.h"
#include "pvm/out_lock.h"

namespace pvm {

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
