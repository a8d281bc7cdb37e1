// `pvm` subcommands of this area (see commands.h).
#include "commands.h"

namespace pvm {

void add_speed_commands(CLI::App& /*app*/, std::vector<Subcommand>& /*out*/) {}

}  // namespace pvm
