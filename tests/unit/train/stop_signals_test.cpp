// StopSignals: SIGINT / SIGTERM as a request to stop at the next boundary (include/pvm/stop_signals.h).
#include "pvm/stop_signals.h"

#include <gtest/gtest.h>

#include <csignal>

namespace pvm {
namespace {

TEST(StopSignals, ASignalIsRecordedAndThrownOnlyWhileInstalled) {
  StopSignals::throw_if_received();  // nothing installed, nothing received: no throw
  {
    StopSignals stop;
    EXPECT_EQ(stop.signal(), 0);
    StopSignals::throw_if_received();
    std::raise(SIGTERM);
    EXPECT_EQ(stop.signal(), SIGTERM);
    try {
      StopSignals::throw_if_received("what is left");
      ADD_FAILURE() << "no Interrupted thrown";
    } catch (const Interrupted& e) {
      EXPECT_EQ(e.signal(), SIGTERM);
      EXPECT_STREQ(e.what(), "stopped by SIGTERM: what is left");
    }
  }
  // Uninstalled: the signal is the caller's business again (no throw from library loops).
  StopSignals::throw_if_received();
  // A fresh, outermost one starts clean.
  StopSignals again;
  EXPECT_EQ(again.signal(), 0);
}

// A nested StopSignals (a training stage inside `pvm experiment`) keeps a signal the outer one got: it
// once reset it, and a Ctrl-C during an experiment's checks was lost.
TEST(StopSignals, NestedOnesKeepASignalAlreadyReceived) {
  StopSignals outer;
  std::raise(SIGINT);
  {
    StopSignals inner;
    EXPECT_EQ(inner.signal(), SIGINT);
  }
  EXPECT_EQ(outer.signal(), SIGINT);
  EXPECT_THROW(StopSignals::throw_if_received(), Interrupted);
}

}  // namespace
}  // namespace pvm
