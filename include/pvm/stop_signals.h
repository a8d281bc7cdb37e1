// SIGINT and SIGTERM as a request to stop at the next boundary (a training step, a tracked frame), so
// that whatever is being written is finished first: a loop polls signal() and ends cleanly.
#pragma once
#include <signal.h>

#include <atomic>
#include <string>

#include "pvm/errors.h"

namespace pvm {

namespace detail {
inline std::atomic<int> g_stop_signal{0};
inline std::atomic<int> g_installed{0};  // StopSignals alive (nested ones count)
extern "C" inline void pvm_on_stop_signal(int sig) { g_stop_signal.store(sig); }
}  // namespace detail

// Installs the handlers for its lifetime (the previous ones come back after).
class StopSignals {
 public:
  StopSignals() {
    // A nested one (a training stage inside `pvm experiment`) keeps a signal the outer one received.
    if (detail::g_installed.load() == 0) detail::g_stop_signal.store(0);
    struct sigaction sa {};
    sa.sa_handler = detail::pvm_on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
    detail::g_installed.fetch_add(1);
  }
  ~StopSignals() {
    detail::g_installed.fetch_sub(1);
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  // The signal received (SIGINT, SIGTERM), or 0.
  int signal() const { return detail::g_stop_signal.load(); }
  // The same, for code that does not hold the object (0 also when no StopSignals is installed).
  static int received() { return detail::g_stop_signal.load(); }
  // For commands that write their outputs whole or not at all (bench, approach, synth): throws
  // Interrupted when a signal came while a StopSignals is installed, so that unwinding removes what
  // was staged. `what` says what is left.
  static void throw_if_received(
      const std::string& what = "nothing was written (the outputs of an earlier run are as they were)") {
    if (detail::g_installed.load() == 0) return;
    if (const int sig = received())
      throw Interrupted(sig, std::string("stopped by ") + (sig == SIGTERM ? "SIGTERM" : "SIGINT") + ": " + what);
  }

 private:
  struct sigaction old_int_ {}, old_term_ {};
};

}  // namespace pvm
