// Subcommands defined outside main.cpp: each cmd_*.cpp adds its own to the CLI app and says what to run.
#pragma once
#include <charconv>
#include <cstdint>
#include <functional>
#include <string>
#include <system_error>
#include <vector>

#include <CLI/CLI.hpp>

namespace pvm {

// --seed: a whole number in 0 .. 2^64 - 1 (CLI11 would wrap a negative one around and clamp a larger
// one, so that different seeds gave the same run).
inline const CLI::Validator kSeedCheck(
    [](std::string& v) {
      uint64_t x = 0;
      const auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
      return ec == std::errc() && p == v.data() + v.size() && !v.empty()
                 ? std::string()
                 : std::string("a seed is a whole number from 0 to 18446744073709551615, e.g. 1");
    },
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
// A model argument that is not a file: the model_zoo spec of that name (beside the current folder or
// the binary; ".json" optional), or "" when there is none. `pvm info`, `train --model`, bench-speed.
std::string find_zoo_model(const std::string& arg);

}  // namespace pvm
