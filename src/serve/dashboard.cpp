// The web dashboard (serve.h): cpp-httplib in its own threads; every route checks the token; the
// panels are drawn here from a Capture, never in the training thread.
#include <httplib.h>

#include <chrono>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "pvm/errors.h"
#include "pvm/serve.h"

namespace pvm {

namespace {
constexpr auto kCaptureInterval = std::chrono::milliseconds(200);  // at most 5 copies per second, all clients
constexpr size_t kMaxBody = 64 * 1024;  // request body
constexpr size_t kMaxLine = 4096;       // a command, as on the console
constexpr int kWorkers = 32;            // connections served at once
}

struct DashboardServer::Impl {
  Controller& ctl;
  std::string token;
  httplib::Server svr;
  std::thread thread;
  std::mutex img_mu;
  std::shared_ptr<const Capture> img_cap;  // the capture `img` was drawn from
  std::string img;

  Impl(Controller& c, std::string t) : ctl(c), token(std::move(t)) {}

  bool authorized(const httplib::Request& req) const {
    if (token.empty()) return true;
    if (req.has_header("X-PVM-Token") && token_matches(token, req.get_header_value("X-PVM-Token"))) return true;
    return req.has_param("token") && token_matches(token, req.get_param_value("token"));
  }

  // JPEG of the latest capture, drawn once per capture whatever the number of clients.
  std::string panels(int& status) {
    std::shared_ptr<const Capture> cap = ctl.capture(kCaptureInterval, std::chrono::seconds(2));
    auto topo = ctl.topology();
    auto spec = ctl.spec();
    if (!cap || !topo || !spec) {
      status = 503;
      return {};
    }
    std::lock_guard<std::mutex> lk(img_mu);
    if (cap != img_cap) {
      cv::Mat m = render_panels(*topo, *spec, *cap);
      std::vector<uchar> buf;
      cv::imencode(".jpg", m, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
      img.assign(buf.begin(), buf.end());
      img_cap = cap;
    }
    status = 200;
    return img;
  }
};

DashboardServer::DashboardServer(Controller& ctl, const std::string& addr, int port, std::string token)
    : impl_(std::make_unique<Impl>(ctl, std::move(token))) {
  Impl& im = *impl_;
  httplib::Server& s = im.svr;
  // Each connection holds a worker while it is read, so idle or slow clients can occupy workers for
  // up to the read timeout each: enough workers that a few of them cannot lock the others out, and
  // short timeouts.
  s.set_read_timeout(3, 0);
  s.set_write_timeout(5, 0);
  s.set_keep_alive_timeout(3);
  s.set_payload_max_length(kMaxBody);
  s.new_task_queue = [] { return new httplib::ThreadPool(kWorkers); };
  s.set_pre_routing_handler([&im](const httplib::Request& req, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Content-Type-Options", "nosniff");
    // Runs before the body is read. cpp-httplib 0.11 does not bound a chunked body, so a request
    // without a Content-Length is refused here, and one whose length is over the limit too (with a
    // reason rather than an empty 413).
    if (req.has_header("Transfer-Encoding")) {
      res.status = 411;
      res.set_header("Connection", "close");
      res.set_content("length required: send the command with a Content-Length (at most 65536 bytes), not chunked\n",
                      "text/plain");
      return httplib::Server::HandlerResponse::Handled;
    }
    if (req.has_header("Content-Length")) {
      const std::string v = req.get_header_value("Content-Length");
      if (v.size() > 9 || std::strtoull(v.c_str(), nullptr, 10) > kMaxBody) {
        res.status = 413;
        res.set_header("Connection", "close");
        res.set_content("payload too large: a request body holds at most 65536 bytes (a command line at most 4096)\n",
                        "text/plain");
        return httplib::Server::HandlerResponse::Handled;
      }
    }
    if (im.authorized(req)) return httplib::Server::HandlerResponse::Unhandled;
    res.status = 403;
    res.set_content("forbidden: this dashboard needs its token — open the address `pvm train` printed (…/?token=…)\n",
                    "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  });
  // Errors without a body of their own (unknown path, wrong method) say what the routes are.
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    if (res.status == 404)
      res.set_content("not found: " + req.method + " " + req.path +
                          " — the dashboard serves GET /, GET /api/status, GET /api/panels.jpg and POST /api/command\n",
                      "text/plain");
    else
      res.set_content("error " + std::to_string(res.status) + "\n", "text/plain");
  });
  s.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(dashboard_html(), "text/html; charset=utf-8");
  });
  s.Get("/api/status", [&im](const httplib::Request&, httplib::Response& res) {
    res.set_content(im.ctl.status_json().dump(-1, ' ', false, nlohmann::json::error_handler_t::replace),
                    "application/json");
  });
  s.Get("/api/panels.jpg", [&im](const httplib::Request&, httplib::Response& res) {
    int status = 200;
    std::string body = im.panels(status);
    res.status = status;
    if (status == 200) {
      res.set_content(std::move(body), "image/jpeg");
    } else {
      res.set_content("no step has run yet\n", "text/plain");
    }
  });
  s.Post("/api/command", [&im](const httplib::Request& req, httplib::Response& res) {
    std::string line;
    for (char c : req.body) {
      if (c == '\n' || c == '\r') c = ' ';
      if (c != '\0') line += c;  // as on the console
    }
    if (line.size() > kMaxLine) {
      res.set_content(Reply::error("command too long (over " + std::to_string(kMaxLine) + " bytes) — not run")
                          .format(true),
                      "application/json");
      return;
    }
    Reply r = im.ctl.call(line, std::chrono::seconds(10));
    res.set_content(r.format(true), "application/json");
  });
  s.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "internal error";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    res.status = 500;
    res.set_content(Reply::error(what).format(true), "application/json");
  });
  if (port == 0) {
    port_ = s.bind_to_any_port(addr);
    if (port_ <= 0) throw UsageError("--dashboard 0: cannot listen on " + addr + " — check --listen");
  } else {
    if (!s.bind_to_port(addr, port))
      throw UsageError("--dashboard " + std::to_string(port) + ": cannot listen on " + addr +
                       " (port in use or address not local) — choose another port (0 = any free port)");
    port_ = port;
  }
  im.thread = std::thread([&im] { im.svr.listen_after_bind(); });
  // stop() only reaches a server that is running: wait for it, so an early stop cannot hang.
  for (int k = 0; k < 2000 && !s.is_running(); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

DashboardServer::~DashboardServer() { stop(); }

void DashboardServer::stop() {
  if (!impl_) return;
  impl_->svr.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace pvm
