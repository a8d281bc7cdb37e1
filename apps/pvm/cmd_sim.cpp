// `pvm` subcommands of this area (see commands.h).
#include "commands.h"

namespace pvm {

void add_sim_commands(CLI::App& /*app*/, std::vector<Subcommand>& /*out*/) {}

}  // namespace pvm
