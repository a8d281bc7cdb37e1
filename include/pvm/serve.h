// The two doors to a running PVM: a line-based TCP console and a web dashboard, both in front of one
// Controller (serve_control.h). Neither ever blocks the training thread: sockets live in their own
// threads, and the training thread only applies queued commands and copies state when asked.
#pragma once
#include <atomic>
#include <memory>
#include <string>
#include <thread>

#include "pvm/serve_control.h"
#include "pvm/trainer.h"

namespace pvm {

struct ServeOptions {
  int console_port = -1;    // -1 = no console; 0 = any free port (printed)
  int dashboard_port = -1;  // -1 = no dashboard; 0 = any free port (printed)
  std::string listen = "127.0.0.1";
  std::string token;  // required on every connection/request when set; generated for a non-local address
};

// True for 127.0.0.0/8, ::1 and "localhost".
bool is_local_address(const std::string& addr);
// 128 random bits as 32 hex digits (from /dev/urandom).
std::string generate_token();
// Checks listen/ports/token and generates a token when a non-local address has none. Throws
// UsageError naming the option and the fix. Returns whether a token was generated.
bool prepare_serve_options(ServeOptions& o);
// Constant-time comparison of a presented token with the expected one.
bool token_matches(const std::string& expected, const std::string& given);

// The TCP console: one poll() thread for every client; lines of at most kMaxLine bytes; one command
// in flight per connection; replies are one line each. A slow reader is dropped once 1 MiB of
// replies wait for it; at most kMaxClients connections at once.
class ConsoleServer {
 public:
  static constexpr size_t kMaxLine = 4096;
  static constexpr int kMaxClients = 32;
  // Binds at once (throws UsageError if the port is taken), serves from a thread until stop().
  ConsoleServer(Controller& ctl, const std::string& addr, int port, std::string token);
  ~ConsoleServer();
  int port() const { return port_; }
  void stop();

 private:
  void loop();
  Controller& ctl_;
  std::string token_;
  int listen_fd_ = -1;
  int wake_[2] = {-1, -1};
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// The dashboard: a self-contained page and a small JSON/PNG API (cpp-httplib), read-only for the
// network except through the Controller's command queue.
class DashboardServer {
 public:
  // Binds at once (throws UsageError if the port is taken), serves from a thread until stop().
  DashboardServer(Controller& ctl, const std::string& addr, int port, std::string token);
  ~DashboardServer();
  int port() const { return port_; }
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

// The HTML of the dashboard (no external URLs).
const std::string& dashboard_html();

// `pvm train` with a console and/or a dashboard: starts the servers, prints their addresses (and
// the token), runs run_train with the Controller as hook, stops the servers. Same exit codes.
int run_train_served(TrainOptions topt, ServeOptions sopt);

}  // namespace pvm
