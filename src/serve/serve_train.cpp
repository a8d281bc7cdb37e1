// `pvm train` with its console and dashboard (serve.h), and the address / token rules.
#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "pvm/errors.h"
#include "pvm/serve.h"

namespace pvm {

bool is_local_address(const std::string& a) { return a == "localhost" || a == "::1" || a.rfind("127.", 0) == 0; }

std::string generate_token() {
  unsigned char b[16] = {};
  const int fd = ::open("/dev/urandom", O_RDONLY | O_CLOEXEC);
  if (fd < 0 || ::read(fd, b, sizeof b) != static_cast<ssize_t>(sizeof b)) {
    if (fd >= 0) ::close(fd);
    throw UsageError("--token: cannot read /dev/urandom to make a token — give one with --token");
  }
  ::close(fd);
  std::string s;
  for (unsigned char c : b) s += fmt::format("{:02x}", c);
  return s;
}

bool token_matches(const std::string& expected, const std::string& given) {
  // Length is not secret (tokens are generated at a fixed size); the bytes are compared in constant time.
  if (expected.size() != given.size()) return false;
  unsigned char d = 0;
  for (size_t i = 0; i < expected.size(); ++i) d |= static_cast<unsigned char>(expected[i] ^ given[i]);
  return d == 0;
}

bool prepare_serve_options(ServeOptions& o) {
  if (o.console_port < -1 || o.console_port > 65535)
    throw UsageError("--console " + std::to_string(o.console_port) + ": give a TCP port 1..65535 (0 = any free port)");
  if (o.dashboard_port < -1 || o.dashboard_port > 65535)
    throw UsageError("--dashboard " + std::to_string(o.dashboard_port) +
                     ": give a TCP port 1..65535 (0 = any free port)");
  if (o.listen.empty()) throw UsageError("--listen: give an address, e.g. 127.0.0.1 (default) or 0.0.0.0");
  for (char c : o.token)
    if (c <= 32 || c >= 127)
      throw UsageError("--token: use printable characters without spaces (e.g. the hex token pvm generates)");
  if (!o.token.empty() && o.token.size() < 8) throw UsageError("--token: too short — use at least 8 characters");
  if (o.token.empty() && !is_local_address(o.listen)) {
    o.token = generate_token();
    return true;
  }
  return false;
}

int run_train_served(TrainOptions topt, ServeOptions sopt) {
  if (sopt.console_port < 0 && sopt.dashboard_port < 0) return run_train(topt);
  const bool generated = prepare_serve_options(sopt);
  Controller ctl;
  std::unique_ptr<ConsoleServer> console;
  std::unique_ptr<DashboardServer> dashboard;
  if (sopt.console_port >= 0) {
    console = std::make_unique<ConsoleServer>(ctl, sopt.listen, sopt.console_port, sopt.token);
    std::printf("console: nc %s %d%s\n", sopt.listen.c_str(), console->port(),
                sopt.token.empty() ? "" : "  (first line: token TOKEN)");
  }
  if (sopt.dashboard_port >= 0) {
    dashboard = std::make_unique<DashboardServer>(ctl, sopt.listen, sopt.dashboard_port, sopt.token);
    const std::string host = sopt.listen.find(':') != std::string::npos ? "[" + sopt.listen + "]" : sopt.listen;
    std::printf("dashboard: http://%s:%d/%s\n", host.c_str(), dashboard->port(),
                sopt.token.empty() ? "" : ("?token=" + sopt.token).c_str());
  }
  if (!sopt.token.empty())
    std::printf("token: %s%s\n", sopt.token.c_str(), generated ? " (generated: --listen is not a local address)" : "");
  std::fflush(stdout);
  topt.hook = &ctl;
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = run_train(topt);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (dashboard) {
    const nlohmann::json st = ctl.status_json();
    const double spent = st.value("serve_seconds", 0.0);
    std::printf("dashboard: %lld capture(s); the training thread spent %.3f s on them (%.2f%% of %.1f s)\n",
                static_cast<long long>(st.value("captures", int64_t{0})), spent, wall > 0 ? 100 * spent / wall : 0.0,
                wall);
  }
  if (console) console->stop();
  if (dashboard) dashboard->stop();
  return rc;
}

}  // namespace pvm
