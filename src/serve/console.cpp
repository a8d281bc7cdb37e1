// The TCP console (serve.h): one poll() loop, non-blocking sockets, bounded buffers.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <optional>

#include "pvm/errors.h"
#include "pvm/serve.h"

namespace pvm {

namespace {

constexpr size_t kMaxOut = 1 << 20;     // replies waiting for a slow reader before it is dropped
constexpr size_t kMaxQueuedLines = 64;  // lines read ahead per connection before reading stops
// Seconds from the environment variable `name` (1..86400), else `fallback`.
std::chrono::seconds env_seconds(const char* name, int fallback) {
  const char* v = std::getenv(name);
  const long s = v ? std::strtol(v, nullptr, 10) : 0;
  return std::chrono::seconds(s >= 1 && s <= 86400 ? s : fallback);
}
// A connection that has not sent its token by then is closed, so that connections which never
// authenticate cannot hold every slot (PVM_CONSOLE_AUTH_S, default 20).
const std::chrono::seconds kAuthDeadline = env_seconds("PVM_CONSOLE_AUTH_S", 20);
// When every slot is taken, a connection idle this long gives its slot to a new one
// (PVM_CONSOLE_IDLE_S, default 60).
const std::chrono::seconds kIdleEvict = env_seconds("PVM_CONSOLE_IDLE_S", 60);

void set_nonblocking(int fd) { ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL, 0) | O_NONBLOCK); }

struct Client {
  int fd = -1;
  std::string in, out;
  std::deque<std::string> lines;
  std::optional<std::shared_future<Reply>> inflight;
  bool inflight_json = false;
  bool json = false;
  bool authed = false;
  int bad_tokens = 0;
  bool discarding = false;  // inside an overlong line, up to its newline
  bool closing = false;     // close once `out` is written
  bool eof = false;         // the peer sent everything: answer what is queued, then close
  std::chrono::steady_clock::time_point opened, active;  // accepted; last line received
};

// Bytes a line may hold: printable text and tabs. Telnet negotiation is dropped: IAC (255) with
// WILL/WONT/DO/DONT and their option byte, IAC SB ... IAC SE, IAC and another command byte; IAC IAC is
// a 255 byte; a 255 before anything else is dropped alone.
std::string clean_line(const std::string& raw) {
  std::string s;
  const auto byte = [&](size_t i) { return i < raw.size() ? static_cast<unsigned char>(raw[i]) : 0u; };
  for (size_t i = 0; i < raw.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(raw[i]);
    if (c == 255) {
      const unsigned cmd = byte(i + 1);
      if (cmd == 255) {
        s += static_cast<char>(255);
        i += 1;
      } else if (cmd >= 251) {
        i += 2;
      } else if (cmd == 250) {  // subnegotiation: up to IAC SE
        size_t j = i + 2;
        while (j + 1 < raw.size() && !(byte(j) == 255 && byte(j + 1) == 240)) ++j;
        i = j + 1;
      } else if (cmd >= 240) {
        i += 1;
      }
      continue;
    }
    if (c == '\t' || c >= 32) s += static_cast<char>(c);
  }
  return s;
}

}  // namespace

ConsoleServer::ConsoleServer(Controller& ctl, const std::string& addr, int port, std::string token)
    : ctl_(ctl), token_(std::move(token)) {
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  const std::string ps = std::to_string(port);
  if (::getaddrinfo(addr.c_str(), ps.c_str(), &hints, &res) != 0 || !res)
    throw UsageError("--listen " + addr + ": not an address this machine has — use e.g. 127.0.0.1 or 0.0.0.0");
  listen_fd_ = ::socket(res->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  int one = 1;
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (listen_fd_ < 0 || ::bind(listen_fd_, res->ai_addr, res->ai_addrlen) != 0 || ::listen(listen_fd_, 16) != 0) {
    const int err = errno;
    const std::string why = std::strerror(err);
    ::freeaddrinfo(res);
    if (listen_fd_ >= 0) ::close(listen_fd_);
    // Not every failure is the port's: an address this machine does not have, or a port below 1024
    // without the privilege, need another fix.
    const std::string fix = err == EADDRNOTAVAIL ? " — --listen " + addr + " is not an address of this machine: use "
                                                                            "127.0.0.1, 0.0.0.0 or one of its own"
                            : err == EACCES ? " — ports below 1024 need privileges: choose a port from 1024 up "
                                              "(0 = any free port)"
                                            : " — choose another port (0 = any free port)";
    throw UsageError("--console " + std::to_string(port) + ": cannot listen on " + addr + ": " + why + fix);
  }
  ::freeaddrinfo(res);
  sockaddr_storage sa{};
  socklen_t len = sizeof sa;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&sa), &len);
  port_ = sa.ss_family == AF_INET6 ? ntohs(reinterpret_cast<sockaddr_in6*>(&sa)->sin6_port)
                                   : ntohs(reinterpret_cast<sockaddr_in*>(&sa)->sin_port);
  set_nonblocking(listen_fd_);
  if (::pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) throw UsageError("--console: cannot create a pipe");
  thread_ = std::thread([this] { loop(); });
}

ConsoleServer::~ConsoleServer() { stop(); }

void ConsoleServer::stop() {
  if (stop_.exchange(true)) return;
  const char b = 1;
  [[maybe_unused]] auto w = ::write(wake_[1], &b, 1);
  if (thread_.joinable()) thread_.join();
  ::close(listen_fd_);
  ::close(wake_[0]);
  ::close(wake_[1]);
}

void ConsoleServer::loop() {
  std::deque<Client> clients;
  auto greet = [&](Client& c) {
    c.authed = token_.empty();
    c.out += token_.empty() ? "ok pvm console — type help for the commands\n"
                            : "ok pvm console — authenticate first: token YOUR_TOKEN\n";
  };
  // Handles the next queued line of `c` unless a command is in flight.
  auto advance = [&](Client& c) {
    while (!c.inflight && !c.lines.empty() && !c.closing) {
      std::string line = std::move(c.lines.front());
      c.lines.pop_front();
      Command cmd;
      std::string err;
      const bool parsed = parse_command(line, cmd, err);
      const bool json = c.json || (parsed && cmd.json);
      auto reply = [&](const Reply& r) { c.out += r.format(json) + "\n"; };
      if (!parsed && !c.authed && line.compare(0, 5, "token") == 0 && (line.size() == 5 || line[5] == ' ')) {
        reply(Reply::error(err));  // a token line of the wrong shape: its usage, not "not authenticated"
        if (++c.bad_tokens >= 3) c.closing = true;
        continue;
      }
      if (parsed && cmd.name == "token") {
        if (token_.empty() || token_matches(token_, cmd.args[0])) {
          c.authed = true;
          reply(Reply::okay("authenticated"));
        } else {
          reply(Reply::error("token: wrong token — use the one `pvm train` printed"));
          if (++c.bad_tokens >= 3) c.closing = true;
        }
        continue;
      }
      if (!c.authed) {
        if (++c.bad_tokens >= 3) {
          reply(Reply::error("not authenticated after 3 lines — closing; send `token YOUR_TOKEN` first"));
          c.closing = true;
        } else {
          reply(Reply::error("not authenticated — send `token YOUR_TOKEN` first (printed by `pvm train`)"));
        }
        continue;
      }
      if (parsed && cmd.name == "json") {
        c.json = cmd.args[0] == "on";
        c.out += Reply::okay(std::string("json ") + (c.json ? "on" : "off")).format(c.json) + "\n";
        continue;
      }
      if (parsed && cmd.name == "quit") {
        reply(Reply::okay("bye"));
        c.closing = true;
        continue;
      }
      if (!parsed) {
        reply(Reply::error(err));
        continue;
      }
      c.inflight = ctl_.submit(line);
      c.inflight_json = json;
    }
  };
  std::vector<pollfd> fds;
  while (!stop_) {
    fds.clear();
    fds.push_back({listen_fd_, POLLIN, 0});
    fds.push_back({wake_[0], POLLIN, 0});
    bool any_inflight = false;
    for (auto& c : clients) {
      short ev = 0;
      if (c.lines.size() < kMaxQueuedLines && !c.closing && !c.eof) ev |= POLLIN;
      if (!c.out.empty()) ev |= POLLOUT;
      fds.push_back({c.fd, ev, 0});
      any_inflight = any_inflight || c.inflight.has_value();
    }
    ::poll(fds.data(), fds.size(), any_inflight ? 5 : 500);
    if (stop_) break;
    if (fds[1].revents & POLLIN) {
      char buf[64];
      while (::read(wake_[0], buf, sizeof buf) > 0) {
      }
    }
    for (size_t i = 0; i < clients.size(); ++i) {
      Client& c = clients[i];
      const short re = fds[i + 2].revents;
      if (re & (POLLERR | POLLNVAL)) {
        c.closing = true;
        c.out.clear();
      }
      if ((re & (POLLIN | POLLHUP)) && !c.eof && !c.closing) {
        char buf[16384];
        const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
        if (n == 0) {
          c.eof = true;
          // A last line without its newline (printf status | nc ...) is still a line.
          if (!c.discarding && !c.in.empty() && c.in.size() <= kMaxLine) {
            std::string line = clean_line(c.in);
            if (line.find_first_not_of(" \t") != std::string::npos) c.lines.push_back(std::move(line));
          }
          c.in.clear();
        } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
          c.closing = true;
          c.out.clear();
        } else if (n > 0) {
          c.in.append(buf, static_cast<size_t>(n));
          size_t pos;
          while ((pos = c.in.find('\n')) != std::string::npos) {
            std::string raw = c.in.substr(0, pos);
            c.in.erase(0, pos + 1);
            if (c.discarding) {
              c.discarding = false;
              continue;
            }
            if (raw.size() > kMaxLine) {
              c.out +=
                  Reply::error("line too long (over " + std::to_string(kMaxLine) + " bytes) — ignored").format(c.json) +
                  "\n";
              continue;
            }
            std::string line = clean_line(raw);
            if (line.find_first_not_of(" \t") == std::string::npos) continue;  // blank lines: nothing to answer
            c.lines.push_back(std::move(line));
            c.active = std::chrono::steady_clock::now();
          }
          if (c.in.size() > kMaxLine) {  // one reply per overlong line, however long it gets
            if (!c.discarding)
              c.out += Reply::error("line too long (over " + std::to_string(kMaxLine) +
                                    " bytes) — ignored up to its newline")
                           .format(c.json) +
                       "\n";
            c.in.clear();
            c.discarding = true;
          }
        }
      }
      if (c.inflight && c.inflight->wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
        c.out += c.inflight->get().format(c.inflight_json) + "\n";
        c.inflight.reset();
      }
      advance(c);
      if (!c.out.empty()) {
        const ssize_t n = ::send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n > 0)
          c.out.erase(0, static_cast<size_t>(n));
        else if (n < 0 && errno != EAGAIN && errno != EINTR) {
          c.out.clear();
          c.closing = true;
        }
        if (c.out.size() > kMaxOut) {  // it does not read its replies: drop it, never wait for it
          c.out.clear();
          c.closing = true;
          c.lines.clear();
        }
      }
    }
    const auto now = std::chrono::steady_clock::now();
    for (auto& c : clients) {
      if (!c.authed && !c.closing && now - c.opened > kAuthDeadline) {
        c.out += Reply::error("not authenticated within " + std::to_string(kAuthDeadline.count()) +
                              " s — closing; send `token YOUR_TOKEN` right after connecting")
                     .format(c.json) +
                 "\n";
        c.closing = true;
        c.lines.clear();
      }
    }
    // Close finished connections (a command in flight still completes in the controller).
    for (size_t i = 0; i < clients.size();) {
      Client& c = clients[i];
      if (c.out.empty() && (c.closing || (c.eof && !c.inflight && c.lines.empty()))) {
        ::close(c.fd);
        clients.erase(clients.begin() + static_cast<long>(i));
      } else {
        ++i;
      }
    }
    if (fds[0].revents & POLLIN) {
      for (;;) {
        const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd < 0) break;
        if (static_cast<int>(clients.size()) >= kMaxClients) {
          // The connection idle longest (no command in flight) gives up its slot if it has been idle a while.
          size_t idle = clients.size();
          for (size_t k = 0; k < clients.size(); ++k) {
            const Client& c = clients[k];
            if (!c.inflight && c.out.empty() && !c.closing && (idle == clients.size() || c.active < clients[idle].active))
              idle = k;
          }
          if (idle < clients.size() && std::chrono::steady_clock::now() - clients[idle].active > kIdleEvict) {
            Client& c = clients[idle];
            const std::string msg = Reply::error("closed: idle for over " + std::to_string(kIdleEvict.count()) +
                                                 " s while every console slot was taken")
                                        .format(c.json) +
                                    "\n";
            [[maybe_unused]] auto w = ::send(c.fd, msg.data(), msg.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
            ::close(c.fd);
            clients.erase(clients.begin() + static_cast<long>(idle));
          }
        }
        if (static_cast<int>(clients.size()) >= kMaxClients) {
          const char msg[] = "error: too many console clients — close one and try again\n";
          [[maybe_unused]] auto w = ::send(fd, msg, sizeof msg - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
          ::close(fd);
          continue;
        }
        clients.emplace_back();
        clients.back().fd = fd;
        clients.back().opened = clients.back().active = std::chrono::steady_clock::now();
        greet(clients.back());
      }
    }
  }
  // Last words: replies that are ready (e.g. to `finish`) still go out, with a short deadline.
  for (auto& c : clients) {
    if (c.inflight && c.inflight->wait_for(std::chrono::milliseconds(100)) == std::future_status::ready)
      c.out += c.inflight->get().format(c.inflight_json) + "\n";
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
    while (!c.out.empty() && std::chrono::steady_clock::now() < end) {
      const ssize_t n = ::send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        c.out.erase(0, static_cast<size_t>(n));
      } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
        break;
      } else {
        pollfd pf{c.fd, POLLOUT, 0};
        ::poll(&pf, 1, 20);
      }
    }
    ::close(c.fd);
  }
}

}  // namespace pvm
