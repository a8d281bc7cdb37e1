// Subcommands defined outside main.cpp: each cmd_*.cpp adds its own to the CLI app and says what to run.
#pragma once
#include <charconv>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <system_error>
#include <type_traits>
#include <vector>

#include <CLI/CLI.hpp>

namespace pvm {

// Integer options. CLI11 2.1 converts them with strtoll/strtoull in base 0 and does not look at their
// range: a number past the type's was read as its largest (`--steps 99999999999999999999` ran, and
// said, 9223372036854775807; `--max-frames` the same read as "all frames"), a negative one given to an
// unsigned type wrapped round, "0x10" was 16 and "010" 8 (a seed validated as decimal 010 ran seed 8).
// This check reads the value in decimal (blanks around it and a sign allowed), refuses anything else
// and anything outside lo..hi with a line naming the option (CLI11 puts "--name: " before it), the value
// and the range, and hands CLI11 the number in plain digits (so it is added with ->transform: ->check
// would not let it). Every integer option carries it (add_integer_option, kSeedCheck, kPortCheck):
// main() refuses to run with one that does not (unchecked_integer_option).
inline constexpr const char* kWholeNumberCheck = "whole number";

// The whole number in `text` ("" -> false): blanks around it and a leading '+' or '-' allowed,
// otherwise decimal digits only. `out_of_range` says whether it is one that T cannot hold.
template <class T>
bool parse_whole_number(const std::string& text, T& x, bool& out_of_range) {
  out_of_range = false;
  const size_t b = text.find_first_not_of(" \t"), e = text.find_last_not_of(" \t");
  if (b == std::string::npos) return false;
  std::string s = text.substr(b, e - b + 1);
  bool negative = false;
  if (s[0] == '+' || s[0] == '-') {
    negative = s[0] == '-';
    s.erase(0, 1);
  }
  if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos) return false;
  if (negative && s.find_first_not_of('0') == std::string::npos) negative = false;  // -0
  if (negative && !std::is_signed_v<T>) {
    out_of_range = true;
    return false;
  }
  if (negative) s.insert(0, 1, '-');
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), x);
  out_of_range = ec == std::errc::result_out_of_range;
  return ec == std::errc() && p == s.data() + s.size();
}

template <class T>
CLI::Validator whole_number_check(T lo = std::numeric_limits<T>::min(), T hi = std::numeric_limits<T>::max(),
                                  const std::string& description = "") {
  static_assert(std::is_integral_v<T> && !std::is_same_v<T, bool>);
  return CLI::Validator(
      [lo, hi](std::string& given) {
        if (given.empty()) return std::string();  // main() names an empty value as such
        // The value as the messages show it: control characters escaped, so that the error stays one line
        // (a value with a newline in it split the message in two).
        std::string v;
        for (const unsigned char ch : given) {
          static const char* hex = "0123456789abcdef";
          if (ch == '\n') v += "\\n";
          else if (ch == '\t') v += "\\t";
          else if (ch == '\r') v += "\\r";
          else if (ch < 0x20 || ch == 0x7f) v += std::string("\\x") + hex[ch >> 4] + hex[ch & 15];
          else v += static_cast<char>(ch);
        }
        T x{};
        bool out_of_range = false;
        // The range is named where it is the option's own (a seed's, a port's, or bounds given here); an
        // option that only has its type's (the command checks its own limits after parsing) is told
        // too large or too small: "from -2147483648" suggested that --threads took negative numbers.
        const bool own_range = lo != std::numeric_limits<T>::min() || hi != std::numeric_limits<T>::max() ||
                               !std::is_signed_v<T>;
        const std::string range = std::to_string(lo) + " to " + std::to_string(hi);
        if (!parse_whole_number(given, x, out_of_range) && !out_of_range)
          return "'" + v + "' is not a whole number — give one" + (own_range ? " from " + range : std::string()) +
                 " in decimal digits";
        if (!own_range && (out_of_range || x < lo || x > hi)) {
          const bool below = v.find('-') != std::string::npos;
          return v + (below ? " is too small" : " is too large") + " — give a whole number in decimal digits that " +
                 (below ? "is at least " + std::to_string(lo) : "is at most " + std::to_string(hi));
        }
        if (out_of_range || x < lo || x > hi) return v + " is out of range — give a whole number from " + range;
        given = std::to_string(x);
        return std::string();
      },
      description, kWholeNumberCheck);
}

// A whole-number option of type T (int, int64_t, ...) or a list of them, with whole_number_check of T's range.
template <class T>
CLI::Option* add_integer_option(CLI::App* app, const std::string& name, T& value, const std::string& description) {
  if constexpr (requires { typename T::value_type; })
    return app->add_option(name, value, description)->transform(whole_number_check<typename T::value_type>());
  else
    return app->add_option(name, value, description)->transform(whole_number_check<T>());
}

// --seed (->transform): a whole number in 0 .. 2^64 - 1 (CLI11 would wrap a negative one around and clamp
// a larger one, so that different seeds gave the same run).
inline const CLI::Validator kSeedCheck = whole_number_check<uint64_t>(0, std::numeric_limits<uint64_t>::max(), "SEED");

// The first option of `app` or its subcommands that reads an integer (CLI11's type INT or UINT) without
// whole_number_check as a transform, as "SUB --name" ("" when there is none).
std::string unchecked_integer_option(CLI::App& app);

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
