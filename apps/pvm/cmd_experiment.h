// `pvm experiment` (Experiments 1 and 2 end to end).
#pragma once
#include <string>

namespace pvm {

// kind: "exp1" or "exp2". Returns the exit code. Throws pvm::Error subclasses for bad configs.
int cmd_experiment(const std::string& kind, const std::string& config_path, const std::string& out_override);

}  // namespace pvm
