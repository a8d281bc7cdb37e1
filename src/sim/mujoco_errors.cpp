// MuJoCo error and warning callbacks (see mujoco_errors.h).
#include "sim/mujoco_errors.h"

#include <mujoco/mujoco.h>

#include <atomic>
#include <cstdio>
#include <mutex>
#include <string>

#include "pvm/sim.h"

namespace pvm::sim {

namespace {

void on_error(const char* msg) {
  // Appended piece by piece: GCC 12 warns (falsely, bug 105651) about operator+ chains on strings here.
  std::string what = "MuJoCo error: ";
  what.append(msg ? msg : "(no message)");
  what.append(" — check the scene's MJCF and that an OpenGL context is current (docs/virtual-world.md)");
  throw SimError(what);
}

std::atomic<int> warnings{0};

void on_warning(const char* msg) {
  // A simulation warning (e.g. an unstable step that MuJoCo resets) is reported, at most a few times.
  if (warnings.fetch_add(1) < 5) std::fprintf(stderr, "pvm: MuJoCo warning: %s\n", msg);
}

}  // namespace

void install_mujoco_handlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = on_error;
    mju_user_warning = on_warning;
  });
}

}  // namespace pvm::sim
