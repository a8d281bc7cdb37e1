// Subcommands defined outside main.cpp: each cmd_*.cpp adds its own to the CLI app and says what to run.
#pragma once
#include <functional>
#include <vector>

#include <CLI/CLI.hpp>

namespace pvm {

struct Subcommand {
  CLI::App* sub = nullptr;   // runs when this subcommand was given
  std::function<int()> run;  // exit status; pvm::Error exceptions are reported by main()
};

// cmd_sim.cpp: the virtual world (synth, approach).
void add_sim_commands(CLI::App& app, std::vector<Subcommand>& out);
// cmd_serve.cpp: rendered panels (render).
void add_serve_commands(CLI::App& app, std::vector<Subcommand>& out);
// cmd_speed.cpp: bench-speed.
void add_speed_commands(CLI::App& app, std::vector<Subcommand>& out);

}  // namespace pvm
