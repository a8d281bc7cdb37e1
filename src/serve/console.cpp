// The TCP console (serve.h): one poll() loop, non-blocking sockets, bounded buffers.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <optional>

#include "pvm/errors.h"
#include "pvm/serve.h"

namespace pvm {

namespace {

constexpr size_t kMaxOut = 1 << 20;     // replies waiting for a slow reader before it is dropped
constexpr size_t kMaxQueuedLines = 64;  // lines read ahead per connection before reading stops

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
};

// Bytes a line may hold: printable text and tabs; telnet negotiation (IAC x y) is dropped.
std::string clean_line(const std::string& raw) {
  std::string s;
  for (size_t i = 0; i < raw.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(raw[i]);
    if (c == 255) {
      i += 2;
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
        reply(Reply::error("not authenticated — send `token YOUR_TOKEN` first (printed by `pvm train`)"));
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
          const char msg[] = "error: too many console clients — close one and try again\n";
          [[maybe_unused]] auto w = ::send(fd, msg, sizeof msg - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
          ::close(fd);
          continue;
        }
        clients.emplace_back();
        clients.back().fd = fd;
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
