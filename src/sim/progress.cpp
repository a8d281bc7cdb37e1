// Progress display of the virtual world's commands: a bar on a terminal, a few plain lines otherwise.
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "pvm/sim_tools.h"

namespace pvm::sim {

namespace {
double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
}  // namespace

Progress::Progress(std::string what, long total, bool enabled)
    : what_(std::move(what)), total_(std::max(1L, total)), enabled_(enabled), tty_(isatty(2) != 0), start_(now_s()) {}

void Progress::update(long done, const std::string& note) {
  if (!enabled_) return;
  const double t = now_s();
  const int percent = static_cast<int>(100.0 * done / total_);
  const double el = t - start_;
  const double rate = el > 0 ? done / el : 0;
  const double eta = rate > 0 ? (total_ - done) / rate : 0;
  if (tty_) {
    if (t - last_print_ < 0.1 && done < total_) return;
    last_print_ = t;
    const int width = 30, fill = static_cast<int>(width * done / total_);
    std::string bar(fill, '#');
    bar += std::string(width - fill, '.');
    std::fprintf(stderr, "\r%s [%s] %3d%% %ld/%ld  %.1f/s  ETA %.0fs  %s\033[K", what_.c_str(), bar.c_str(), percent,
                 done, total_, rate, eta, note.c_str());
  } else {
    // Plain lines at every 10 %.
    if (percent / 10 == last_percent_ / 10 && done < total_) return;
    std::fprintf(stderr, "%s: %ld/%ld (%d%%), %.1f/s, ETA %.0fs %s\n", what_.c_str(), done, total_, percent, rate, eta,
                 note.c_str());
  }
  last_percent_ = percent;
  std::fflush(stderr);
}

void Progress::finish(const std::string& note) {
  if (!enabled_) return;
  const double el = now_s() - start_;
  if (tty_) std::fprintf(stderr, "\r\033[K");
  std::fprintf(stderr, "%s: done in %.1fs %s\n", what_.c_str(), el, note.c_str());
  std::fflush(stderr);
}

}  // namespace pvm::sim
