// MuJoCo reports fatal errors through a global callback that by default prints and exits the process;
// pvm turns them into SimError exceptions and its warnings into one stderr line each (not MUJOCO_LOG.TXT).
#pragma once

namespace pvm::sim {

// Installs the handlers (idempotent, thread-safe).
void install_mujoco_handlers();

}  // namespace pvm::sim
