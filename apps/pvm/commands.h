// Subcommands defined outside main.cpp: each cmd_*.cpp adds its own to the CLI app and says what to run.
#pragma once
#include <functional>
#include <vector>

#include <CLI/CLI.hpp>

namespace pvm {

// --seed: a whole number >= 0 (CLI11 would wrap a negative one around to 2^64 - 1).
inline const CLI::Validator kSeedCheck(
    [](std::string& v) { return !v.empty() && v[0] == '-' ? std::string("a seed is a whole number >= 0, e.g. 1") : std::string(); },
    "SEED");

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
