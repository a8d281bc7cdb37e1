// Parsing of console / dashboard command lines and the command table (serve_control.h).
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iterator>
#include <sstream>

#include <fmt/format.h>

#include "pvm/serve_control.h"

namespace pvm {

namespace {

const char* const kInputModes[] = {"dream",        "blindspot",          "gray",          "noise",
                                   "noise_spot",   "inverse_spot",       "partial_dream", "blinks",
                                   "noisy_signal", "inverse_spot_noise", "dream_spot",    "deep_dream"};

bool is_input_mode(const std::string& s) {
  for (const char* m : kInputModes)
    if (s == m) return true;
  return false;
}

}  // namespace

bool parse_decimal(const std::string& s, double& v) {
  if (s.empty() || s.size() > 64) return false;
  if (s.find_first_not_of("0123456789.eE+-") != std::string::npos) return false;
  errno = 0;
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  const bool underflow = errno == ERANGE && std::fabs(v) <= 1.0;
  v += 0.0;
  return (errno == 0 || underflow) && end == s.c_str() + s.size() && std::isfinite(v);
}

namespace {

bool parse_double(const std::string& s, double& v) { return parse_decimal(s, v); }

// Learning rates a live run accepts: above 1 the weights diverge within steps (PVM rates are
// 1e-5..1e-2), and a non-finite value ends the run with whatever it had not snapshotted.
constexpr double kMaxRate = 1.0;

bool parse_int(const std::string& s, long long& v) {
  if (s.empty() || s.size() > 20) return false;
  errno = 0;
  char* end = nullptr;
  v = std::strtoll(s.c_str(), &end, 10);
  return errno == 0 && end == s.c_str() + s.size();
}

// Printable, bounded echo of user input inside an error message.
std::string quote(const std::string& s) {
  std::string o = "'";
  for (size_t i = 0; i < s.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    o += (c >= 32 && c < 127) ? static_cast<char>(c) : '?';
  }
  if (s.size() > 40) o += "...";
  return o + "'";
}

std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

}  // namespace

const std::vector<CommandInfo>& command_table() {
  static const std::vector<CommandInfo> t = {
      {"status", "status", "step, steps/s, paused or running, learning rates, context factors, input mode"},
      {"pause", "pause", "stop before the next step (the dashboard keeps showing the state)"},
      {"resume", "resume", "continue after pause or step"},
      {"step", "step [N]", "run N steps (default 1), then pause"},
      {"finish", "finish", "end the run now: write final.pvm and exit 0"},
      {"snapshot", "snapshot [PATH]",
       "write a snapshot now (default OUT/snapshot_<step>.pvm; a bare name goes into OUT)"},
      {"freeze_learning", "freeze_learning", "learning off: every rate masked to 0, scheduled values kept (§3.6)"},
      {"unfreeze_learning", "unfreeze_learning", "learning on again with the scheduled rates"},
      {"enable", "enable lateral|feedback", "context factor 1 (a later schedule event may change it)"},
      {"disable", "disable lateral|feedback", "context factor 0 (a later schedule event may change it)"},
      {"set", "set lr LAYER|all VALUE | set readout_lr VALUE", "set a predictor or the readout learning rate"},
      {"dream", "dream [on|off]", "input = the network's predicted frame"},
      {"blindspot", "blindspot [on|off]", "centre square (half the frame height) gray 127"},
      {"gray", "gray [on|off]", "whole frame gray 127"},
      {"noise", "noise [on|off]", "whole frame uniform noise"},
      {"noise_spot", "noise_spot [on|off]", "noise in the centre square"},
      {"inverse_spot", "inverse_spot [on|off]", "periphery gray 127, centre real"},
      {"partial_dream", "partial_dream [on|off]", "periphery predicted, centre real"},
      {"blinks", "blinks [on|off]", "the predicted frame when step % 20 is 0 or 1"},
      {"noisy_signal", "noisy_signal [on|off]", "frame - 32 + U[0,64) (wraps like uint8 with compat_uint8_wrap)"},
      {"inverse_spot_noise", "inverse_spot_noise [on|off]", "periphery noise, centre real"},
      {"dream_spot", "dream_spot [on|off]", "centre predicted, periphery real"},
      {"deep_dream", "deep_dream [on|off]", "every unit gets its own prediction as its signal"},
      {"nanscheck", "nanscheck", "scan weights, momenta, unit state and published vectors for NaN/Inf"},
      {"get", "get PATH",
       "inspect: step | learning | stats | layer L [hidden|prediction|heatmap] | unit U|L/R/C "
       "[hidden|prediction|signal|integral|context|weights]"},
      {"help", "help [CMD]", "this list, or one command's usage"},
      {"json", "json on|off", "console only: replies of this connection as JSON (or append --json to one command)"},
      {"token", "token T", "console only: authenticate the connection (needed when the server has a token)"},
      {"quit", "quit", "console only: close the connection"},
  };
  return t;
}

Reply Reply::error(std::string msg) {
  Reply r;
  r.ok = false;
  r.text = one_line(std::move(msg));
  return r;
}

Reply Reply::okay(std::string msg, nlohmann::json data) {
  Reply r;
  r.text = one_line(std::move(msg));
  r.data = std::move(data);
  return r;
}

namespace {
constexpr size_t kTextValues = 2000;    // values printed in a text reply
constexpr size_t kJsonValues = 200000;  // values in a JSON reply

// The text or the data of a vector reply.
void fill_vector(const std::string& what, const std::vector<float>& v, bool text, bool json, std::string& out_text,
                 nlohmann::json& out_data) {
  if (text) {
    fmt::memory_buffer b;
    fmt::format_to(std::back_inserter(b), "{} ({} values):", what, v.size());
    const size_t shown = std::min(v.size(), kTextValues);
    for (size_t i = 0; i < shown; ++i) fmt::format_to(std::back_inserter(b), " {:.5g}", v[i]);
    if (shown < v.size())
      fmt::format_to(std::back_inserter(b), " ... ({} more; use --json for up to {})", v.size() - shown, kJsonValues);
    out_text = fmt::to_string(b);
  } else {
    out_text = fmt::format("{} ({} values)", what, v.size());
  }
  if (json) {
    nlohmann::json d = {{"path", what}, {"size", v.size()}};
    const size_t js = std::min(v.size(), kJsonValues);
    nlohmann::json arr = nlohmann::json::array();
    arr.get_ref<nlohmann::json::array_t&>().reserve(js);
    for (size_t i = 0; i < js; ++i) arr.push_back(std::isfinite(v[i]) ? nlohmann::json(v[i]) : nlohmann::json(nullptr));
    d["values"] = std::move(arr);
    if (js < v.size()) d["truncated"] = true;
    out_data = std::move(d);
  }
}
}  // namespace

Reply Reply::vector(std::string what, std::vector<float> v) {
  Reply r = okay(std::move(what));
  r.values = std::make_shared<const std::vector<float>>(std::move(v));
  return r;
}

void Reply::resolve() {
  if (!values) return;
  const std::string what = text;
  fill_vector(what, *values, true, true, text, data);
  values.reset();
}

std::string Reply::format(bool json) const {
  if (values) {  // only the form asked for is built
    Reply r = *this;
    r.values.reset();
    fill_vector(text, *values, !json, json, r.text, r.data);
    return r.format(json);
  }
  if (json) {
    nlohmann::json j = {{"ok", ok}, {"reply", text}};
    if (!data.is_null()) j["data"] = data;
    // Invalid UTF-8 from a client is replaced, never thrown.
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  }
  return (ok ? "ok " : "error: ") + one_line(text);
}

bool parse_command(const std::string& line, Command& out, std::string& error) {
  out = Command{};
  std::vector<std::string> tok;
  {
    std::string cur;
    for (char ch : line) {
      if (ch == ' ' || ch == '\t' || ch == '\r' || ch == '\n') {
        if (!cur.empty()) tok.push_back(std::move(cur));
        cur.clear();
      } else {
        cur += ch;
      }
      if (tok.size() > 16) {
        error = "too many words — see `help`";
        return false;
      }
    }
    if (!cur.empty()) tok.push_back(std::move(cur));
  }
  while (!tok.empty() && tok.back() == "--json") {
    out.json = true;
    tok.pop_back();
  }
  if (tok.empty()) {
    error = "empty command — type `help` for the list";
    return false;
  }
  std::string name = tok[0];
  std::vector<std::string> args(tok.begin() + 1, tok.end());
  // The reference's spellings (§8.1): toggle_X, enable_lateral, ...
  if (name.rfind("toggle_", 0) == 0 && is_input_mode(name.substr(7)) && args.empty()) name = name.substr(7);
  for (const char* what : {"lateral", "feedback"}) {
    if (name == std::string("enable_") + what || name == std::string("disable_") + what) {
      args.insert(args.begin(), what);
      name = name.substr(0, name.find('_'));
    }
  }
  if (name == "set_lr" || name == "set_readout_lr") {
    args.insert(args.begin(), name.substr(4));
    name = "set";
  }
  auto arity = [&](size_t lo, size_t hi) {
    if (args.size() < lo || args.size() > hi) {
      std::string usage;
      for (const auto& c : command_table())
        if (name == c.name) usage = c.usage;
      error = name + ": wrong number of arguments — usage: " + usage;
      return false;
    }
    return true;
  };
  out.name = name;
  if (name == "status" || name == "pause" || name == "resume" || name == "finish" || name == "freeze_learning" ||
      name == "unfreeze_learning" || name == "nanscheck" || name == "quit") {
    if (!arity(0, 0)) return false;
  } else if (name == "step") {
    if (!arity(0, 1)) return false;
    long long n = 1;
    if (!args.empty() && (!parse_int(args[0], n) || n < 1 || n > 1000000000LL)) {
      error = "step: " + quote(args[0]) + " is not a step count — give a whole number from 1 to 1e9";
      return false;
    }
  } else if (name == "snapshot") {
    if (!arity(0, 1)) return false;
  } else if (name == "enable" || name == "disable") {
    if (!arity(1, 1)) return false;
    if (args[0] != "lateral" && args[0] != "feedback") {
      error = name + ": " + quote(args[0]) + " is not a context kind — use `" + name + " lateral` or `" + name +
              " feedback`";
      return false;
    }
  } else if (name == "set") {
    if (args.empty()) {
      error = "set: what to set? — usage: set lr LAYER|all VALUE | set readout_lr VALUE";
      return false;
    }
    double v = 0;
    if (args[0] == "lr") {
      if (args.size() != 3) {
        error = "set lr: wrong number of arguments — usage: set lr LAYER|all VALUE";
        return false;
      }
      long long l = 0;
      if (args[1] != "all" && (!parse_int(args[1], l) || l < 0)) {
        error = "set lr: " + quote(args[1]) + " is not a layer — give a layer number or `all`";
        return false;
      }
      if (!parse_double(args[2], v) || v < 0) {
        error = "set lr: " + quote(args[2]) + " is not a learning rate — give a number >= 0, e.g. 0.0001";
        return false;
      }
      if (v > kMaxRate) {
        error = "set lr: " + quote(args[2]) + " is above 1, where the weights diverge within steps and the run " +
                "would stop on NaN — give a rate from 0 to 1 (PVM's are 1e-5 to 1e-2)";
        return false;
      }
    } else if (args[0] == "readout_lr") {
      if (args.size() != 2) {
        error = "set readout_lr: wrong number of arguments — usage: set readout_lr VALUE";
        return false;
      }
      if (!parse_double(args[1], v) || v < 0) {
        error = "set readout_lr: " + quote(args[1]) + " is not a learning rate — give a number >= 0, e.g. 0.001";
        return false;
      }
      if (v > kMaxRate) {
        error = "set readout_lr: " + quote(args[1]) + " is above 1, where the weights diverge within steps and the " +
                "run would stop on NaN — give a rate from 0 to 1";
        return false;
      }
    } else {
      error = "set: unknown setting " + quote(args[0]) + " — use `set lr LAYER|all VALUE` or `set readout_lr VALUE`";
      return false;
    }
  } else if (is_input_mode(name)) {
    if (!arity(0, 1)) return false;
    if (!args.empty() && args[0] != "on" && args[0] != "off") {
      error =
          name + ": " + quote(args[0]) + " — use `" + name + " on`, `" + name + " off`, or `" + name + "` to toggle";
      return false;
    }
  } else if (name == "get") {
    if (args.empty()) {
      error = "get: what? — usage: get step | learning | stats | layer L [...] | unit U [...] (see `help get`)";
      return false;
    }
    // Paths may use slashes: layer/0/hidden = layer 0 hidden.
    std::vector<std::string> parts;
    for (const auto& a : args) {
      std::stringstream ss(a);
      std::string p;
      while (std::getline(ss, p, '/'))
        if (!p.empty()) parts.push_back(p);
    }
    if (parts.empty() || parts.size() > 8) {
      error = "get: malformed path — e.g. `get layer 0 hidden` or `get unit 3 prediction`";
      return false;
    }
    args = parts;
  } else if (name == "help") {
    if (!arity(0, 1)) return false;
  } else if (name == "json") {
    if (!arity(1, 1)) return false;
    if (args[0] != "on" && args[0] != "off") {
      error = "json: use `json on` or `json off`";
      return false;
    }
  } else if (name == "token") {
    if (!arity(1, 1)) return false;
  } else if (name == "python" || name == "exec" || name == "eval") {
    error = name + ": code execution is not available — use `get PATH` to inspect the state";
    return false;
  } else {
    error = "unknown command " + quote(name) + " — type `help` for the list";
    return false;
  }
  out.args = std::move(args);
  return true;
}

}  // namespace pvm
