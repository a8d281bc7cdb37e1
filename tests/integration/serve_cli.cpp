// The console and dashboard of `pvm train` over real sockets against a running tiny training, and
// `pvm render`: commands, JSON replies, several clients, oversized / slow / abusive clients, tokens,
// bit-identity without commands, the dashboard's routes.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "test_support.h"

namespace fs = std::filesystem;
using pvm::test::run_command;
using pvm::test::source_path;
using pvm::test::temp_dir;

namespace {

const std::string kPvm = PVM_EXE;

std::string make_frames(const std::string& tag, int n = 30) {
  std::string dir = temp_dir(tag);
  for (int i = 0; i < n; ++i) {
    cv::Mat img(48, 64, CV_8UC3, cv::Scalar(40, 60, 80));
    cv::rectangle(img, cv::Rect((i * 3) % 50, (i * 2) % 34, 14, 14), cv::Scalar(30, 220, 90), -1);
    char name[32];
    std::snprintf(name, sizeof name, "/f%04d.png", i);
    cv::imwrite(dir + name, img);
  }
  return dir;
}

std::string read_file(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A `pvm` run in the background, output to a log file; killed if the test ends early.
class Background {
 public:
  Background(const std::string& args, const std::string& log) : log_(log) {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::execl("/bin/sh", "sh", "-c", ("exec " + kPvm + " " + args).c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  ~Background() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  // The first match of `re` (group 1) in the log, waiting up to `timeout`.
  std::string wait_for(const std::string& re, std::chrono::seconds timeout = std::chrono::seconds(60)) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    std::regex rx(re);
    while (std::chrono::steady_clock::now() < end) {
      std::smatch m;
      const std::string s = read_file(log_);
      if (std::regex_search(s, m, rx)) return m.size() > 1 ? m[1].str() : m[0].str();
      if (!running()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ADD_FAILURE() << "no '" << re << "' in the log: " << read_file(log_);
    return "";
  }
  bool running() {
    if (exited_) return false;
    int st = 0;
    if (::waitpid(pid_, &st, WNOHANG) == pid_) {
      exited_ = true;
      code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      return false;
    }
    return true;
  }
  // Exit status, waiting up to `timeout` (-1 if still running).
  int wait_exit(std::chrono::seconds timeout = std::chrono::seconds(60)) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (running() && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return exited_ ? code_ : -1;
  }
  std::string log() const { return read_file(log_); }
  void signal(int sig) { ::kill(pid_, sig); }

 private:
  std::string log_;
  pid_t pid_ = -1;
  bool exited_ = false;
  int code_ = -1;
};

// A console connection: send lines, read reply lines with a timeout.
class Conn {
 public:
  explicit Conn(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~Conn() { ::close(fd_); }
  bool ok() const { return ok_; }
  void send_raw(const std::string& s) {
    size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::send(fd_, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += static_cast<size_t>(n);
    }
  }
  std::string line(int timeout_ms = 10000) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      const size_t p = buf_.find('\n');
      if (p != std::string::npos) {
        std::string l = buf_.substr(0, p);
        buf_.erase(0, p + 1);
        return l;
      }
      const int left = static_cast<int>(
          std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()).count());
      if (left <= 0) return "<timeout>";
      pollfd pf{fd_, POLLIN, 0};
      if (::poll(&pf, 1, left) <= 0) return "<timeout>";
      char b[4096];
      const ssize_t n = ::recv(fd_, b, sizeof b, 0);
      if (n <= 0) return "<closed>";
      buf_.append(b, static_cast<size_t>(n));
    }
  }
  std::string cmd(const std::string& c) {
    send_raw(c + "\n");
    return line();
  }
  void shutdown_write() { ::shutdown(fd_, SHUT_WR); }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buf_;
};

int64_t step_of(const std::string& status_line) {
  std::smatch m;
  if (std::regex_search(status_line, m, std::regex("step (\\d+)"))) return std::stoll(m[1]);
  return -1;
}

std::string train_args(const std::string& frames, const std::string& out, const std::string& extra) {
  return "train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
         " --steps 200000000 --threads 1 --no-progress --log-every 100000 --snapshot-every 100000000 --out " + out +
         " " + extra;
}

TEST(ServeCli, ConsoleCommandsOverARealSocket) {
  const std::string frames = make_frames("console_frames");
  const std::string out = temp_dir("console_out");
  Background p(train_args(frames, out, "--console 0"), out + "/log.txt");
  const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
  Conn c(port);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c.line().rfind("ok pvm console", 0), 0u);
  const std::string st = c.cmd("status");
  EXPECT_EQ(st.rfind("ok step ", 0), 0u) << st;
  EXPECT_NE(c.cmd("pause").find("paused before step"), std::string::npos);
  const int64_t s0 = step_of(c.cmd("status"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(step_of(c.cmd("status")), s0) << "the step moved while paused";
  EXPECT_NE(c.cmd("step 5").find("stepping 5"), std::string::npos);
  int64_t s1 = -1;
  for (int k = 0; k < 100 && s1 != s0 + 5; ++k) {
    s1 = step_of(c.cmd("status"));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(s1, s0 + 5);
  // JSON: one reply with --json, then the whole connection.
  auto j = nlohmann::json::parse(c.cmd("status --json"));
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_EQ(j["data"]["step"].get<int64_t>(), s0 + 5);
  EXPECT_EQ(c.cmd("get unit 0 hidden").rfind("ok unit 0", 0), 0u);
  EXPECT_TRUE(nlohmann::json::parse(c.cmd("json on"))["ok"].get<bool>());
  auto h = nlohmann::json::parse(c.cmd("get layer 0 hidden"));
  EXPECT_EQ(h["data"]["values"].size(), 36u);
  EXPECT_FALSE(nlohmann::json::parse(c.cmd("frobnicate"))["ok"].get<bool>());
  EXPECT_EQ(c.cmd("json off"), "ok json off");
  // Errors are one line; an oversized line is refused and the connection goes on.
  EXPECT_EQ(c.cmd("set lr 9 0.1").rfind("error: set lr: layer 9", 0), 0u);
  c.send_raw(std::string(100000, 'x') + "\n");
  EXPECT_NE(c.line().find("line too long"), std::string::npos);
  EXPECT_EQ(c.cmd("status").rfind("ok step", 0), 0u);
  // Several clients at once.
  {
    Conn a(port), b(port);
    a.line();
    b.line();
    a.send_raw("status\n");
    b.send_raw("get step\n");
    EXPECT_EQ(a.line().rfind("ok step", 0), 0u);
    EXPECT_EQ(b.line().rfind("ok step", 0), 0u);
  }
  const std::string snap = c.cmd("snapshot");
  EXPECT_EQ(snap.rfind("ok snapshot of step", 0), 0u) << snap;
  EXPECT_TRUE(fs::exists(out + "/snapshot_" + std::string(10 - std::to_string(s0 + 5).size(), '0') +
                         std::to_string(s0 + 5) + ".pvm"))
      << snap;
  EXPECT_NE(c.cmd("resume").find("resumed"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_GT(step_of(c.cmd("status")), s0 + 5);
  EXPECT_EQ(c.cmd("noise on").rfind("ok noise on", 0), 0u);
  EXPECT_EQ(c.cmd("freeze_learning").rfind("ok learning frozen", 0), 0u);
  EXPECT_EQ(c.cmd("finish").rfind("ok finishing", 0), 0u);
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
  EXPECT_TRUE(fs::exists(out + "/final.pvm"));
  EXPECT_NE(p.log().find("finished by command"), std::string::npos) << p.log();
}

TEST(ServeCli, SlowAndAbusiveClientsNeverStallTraining) {
  const std::string frames = make_frames("abuse_frames");
  const std::string out = temp_dir("abuse_out");
  Background p(train_args(frames, out, "--console 0"), out + "/log.txt");
  const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
  std::vector<std::unique_ptr<Conn>> idle;
  for (int i = 0; i < 10; ++i) idle.push_back(std::make_unique<Conn>(port));  // connect, never send or read
  Conn flood(port);  // asks for big replies and never reads them
  std::string burst;
  for (int i = 0; i < 2000; ++i) burst += "get layer 0 hidden --json\n";
  std::thread flooder([&] { flood.send_raw(burst); });
  Conn garbage(port);
  std::string junk;
  for (int i = 0; i < 20000; ++i) junk += static_cast<char>((i * 7919) % 251 + 1);
  garbage.send_raw(junk + "\n");
  Conn good(port);
  good.line();
  const int64_t a = step_of(good.cmd("status"));
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  const int64_t b = step_of(good.cmd("status"));
  EXPECT_GT(b - a, 1000) << "training stalled: " << a << " -> " << b;
  // Too many clients: refused with a message, the rest keep working.
  std::vector<std::unique_ptr<Conn>> many;
  for (int i = 0; i < 40; ++i) many.push_back(std::make_unique<Conn>(port));
  EXPECT_EQ(good.cmd("status").rfind("ok step", 0), 0u);
  flooder.join();
  EXPECT_TRUE(p.running());
  EXPECT_EQ(good.cmd("finish").rfind("ok finishing", 0), 0u);
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
}

TEST(ServeCli, TokenIsCheckedOnEveryConnectionAndRequest) {
  const std::string frames = make_frames("token_frames");
  const std::string out = temp_dir("token_out");
  Background p(train_args(frames, out, "--console 0 --dashboard 0 --token s3cret-token"), out + "/log.txt");
  const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
  const int dport = std::stoi(p.wait_for("dashboard: http://127\\.0\\.0\\.1:(\\d+)/\\?token=s3cret-token"));
  Conn c(port);
  EXPECT_NE(c.line().find("authenticate"), std::string::npos);
  EXPECT_NE(c.cmd("status").find("not authenticated"), std::string::npos);
  EXPECT_NE(c.cmd("token wrong-token!").find("wrong token"), std::string::npos);
  EXPECT_EQ(c.cmd("token s3cret-token"), "ok authenticated");
  EXPECT_EQ(c.cmd("status").rfind("ok step", 0), 0u);
  httplib::Client http("127.0.0.1", dport);
  auto r1 = http.Get("/api/status");
  ASSERT_TRUE(r1);
  EXPECT_EQ(r1->status, 403);
  EXPECT_EQ(http.Get("/")->status, 403);
  EXPECT_EQ(http.Get("/?token=nope")->status, 403);
  EXPECT_EQ(http.Get("/?token=s3cret-token")->status, 200);
  auto r2 = http.Get("/api/status", {{"X-PVM-Token", "s3cret-token"}});
  ASSERT_TRUE(r2);
  EXPECT_EQ(r2->status, 200);
  EXPECT_EQ(http.Post("/api/command", "finish", "text/plain")->status, 403);
  EXPECT_TRUE(p.running());
  EXPECT_EQ(c.cmd("finish").rfind("ok finishing", 0), 0u);
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
}

TEST(ServeCli, NonLocalAddressGetsAGeneratedToken) {
  const std::string frames = make_frames("gen_frames");
  const std::string out = temp_dir("gen_out");
  Background p(train_args(frames, out, "--console 0 --listen 0.0.0.0"), out + "/log.txt");
  const std::string tok = p.wait_for("token: ([0-9a-f]{32}) \\(generated");
  const int port = std::stoi(p.wait_for("console: nc 0\\.0\\.0\\.0 (\\d+)"));
  Conn c(port);
  c.line();
  EXPECT_NE(c.cmd("status").find("not authenticated"), std::string::npos);
  EXPECT_EQ(c.cmd("token " + tok), "ok authenticated");
  EXPECT_EQ(c.cmd("finish").rfind("ok finishing", 0), 0u);
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
}

TEST(ServeCli, DashboardServesThePageStatusPanelsAndCommands) {
  const std::string frames = make_frames("dash_frames");
  const std::string out = temp_dir("dash_out");
  Background p(train_args(frames, out, "--dashboard 0"), out + "/log.txt");
  const int dport = std::stoi(p.wait_for("dashboard: http://127\\.0\\.0\\.1:(\\d+)/"));
  httplib::Client http("127.0.0.1", dport);
  // The servers are up before the model is loaded: wait for the run.
  for (int k = 0; k < 200; ++k) {
    auto s = http.Get("/api/status");
    if (s && nlohmann::json::parse(s->body).contains("model")) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  auto page = http.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("<html"), std::string::npos);
  EXPECT_EQ(page->body.find("http://"), std::string::npos) << "the page must not load anything from outside";
  EXPECT_EQ(page->body.find("https://"), std::string::npos);
  auto st = http.Get("/api/status");
  ASSERT_TRUE(st);
  auto j = nlohmann::json::parse(st->body);
  EXPECT_EQ(j["model"], "tiny");
  auto img = http.Get("/api/panels.jpg");
  ASSERT_TRUE(img);
  ASSERT_EQ(img->status, 200);
  ASSERT_GT(img->body.size(), 1000u);
  cv::Mat m = cv::imdecode(std::vector<uchar>(img->body.begin(), img->body.end()), cv::IMREAD_COLOR);
  EXPECT_EQ(m.cols, 128 * 4);
  auto pr = http.Post("/api/command", "pause", "text/plain");
  ASSERT_TRUE(pr);
  EXPECT_TRUE(nlohmann::json::parse(pr->body)["ok"].get<bool>());
  const int64_t s0 = nlohmann::json::parse(http.Get("/api/status")->body)["step"].get<int64_t>();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  EXPECT_EQ(nlohmann::json::parse(http.Get("/api/status")->body)["step"].get<int64_t>(), s0);
  EXPECT_TRUE(nlohmann::json::parse(http.Get("/api/status")->body)["paused"].get<bool>());
  auto bad = http.Post("/api/command", "no_such_command", "text/plain");
  EXPECT_FALSE(nlohmann::json::parse(bad->body)["ok"].get<bool>());
  EXPECT_EQ(http.Get("/api/nothing")->status, 404);
  EXPECT_TRUE(nlohmann::json::parse(http.Post("/api/command", "finish", "text/plain")->body)["ok"].get<bool>());
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
}

TEST(ServeCli, NoCommandsMeansTheSameResultAsWithoutServers) {
  const std::string frames = make_frames("same_frames");
  const std::string a = temp_dir("same_a"), b = temp_dir("same_b");
  std::string o;
  const std::string base = "train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                           " --steps 3000 --threads 1 --no-progress --out ";
  ASSERT_EQ(run_command(kPvm + " " + base + a, o), 0) << o;
  ASSERT_EQ(run_command(kPvm + " " + base + b + " --console 0 --dashboard 0", o), 0) << o;
  std::string ia, ib;
  ASSERT_EQ(run_command(kPvm + " info " + a + "/final.pvm --json", ia), 0);
  ASSERT_EQ(run_command(kPvm + " info " + b + "/final.pvm --json", ib), 0);
  EXPECT_EQ(nlohmann::json::parse(ia)["state_hash"], nlohmann::json::parse(ib)["state_hash"]);
}

TEST(ServeCli, RenderWritesTheMosaicVideoAndStills) {
  const std::string frames = make_frames("render_frames", 25);
  const std::string out = temp_dir("render_out");
  std::string o;
  ASSERT_EQ(run_command(kPvm + " train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                            " --steps 500 --no-progress --out " + out,
                        o),
            0)
      << o;
  ASSERT_EQ(run_command(kPvm + " render --snapshot " + out + "/final.pvm --data " + frames + " --out " + out +
                            "/mosaic.mp4 --png-every 10 --settle 2",
                        o),
            0)
      << o;
  EXPECT_NE(o.find("25 frames"), std::string::npos) << o;
  cv::VideoCapture cap(out + "/mosaic.mp4");
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)), 25);
  for (const char* png : {"/mosaic_000000.png", "/mosaic_000010.png", "/mosaic_000020.png"}) {
    cv::Mat m = cv::imread(out + png);
    ASSERT_FALSE(m.empty()) << png;
    EXPECT_EQ(m.cols, 128 * 4);
  }
  EXPECT_NE(
      run_command(kPvm + " render --snapshot " + out + "/final.pvm --data " + frames + " --out " + out + "/x.txt", o),
      0);
  EXPECT_NE(o.find("--out"), std::string::npos) << o;
  for (const char* bad : {" --max-frames -5", " --threads -1"}) {
    EXPECT_EQ(run_command(kPvm + " render --snapshot " + out + "/final.pvm --data " + frames + " --out " + out +
                              "/neg.mp4" + bad,
                          o),
              2)
        << bad;
    EXPECT_NE(o.find(std::string(bad).substr(1) + ":"), std::string::npos) << o;
  }
  EXPECT_FALSE(fs::exists(out + "/neg.mp4"));
  // A frame that fails to decode part way: neither the video nor the stills written before it remain.
  const std::string broken = make_frames("render_broken_frames", 12);
  { std::ofstream(broken + "/zzzz_bad.png") << "not an image"; }
  const std::string dir = temp_dir("render_broken_out");
  EXPECT_EQ(run_command(kPvm + " render --snapshot " + out + "/final.pvm --data " + broken + " --out " + dir +
                            "/m.mp4 --png-every 2 --settle 1",
                        o),
            1)
      << o;
  EXPECT_NE(o.find("zzzz_bad.png"), std::string::npos) << o;
  EXPECT_TRUE(fs::is_empty(dir)) << o;
}

// A tiny snapshot for the render tests below (a few steps: what it renders does not matter).
std::string render_snapshot(const std::string& frames, const std::string& dir) {
  std::string o;
  EXPECT_EQ(run_command(kPvm + " train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                            " --steps 3 --no-progress --out " + dir + "/t",
                        o),
            0)
      << o;
  return dir + "/t/final.pvm";
}

// Frames in a video, or -1 when it does not open.
int video_frames(const std::string& path) {
  cv::VideoCapture cap(path);
  return cap.isOpened() ? static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)) : -1;
}

// Names of the folder's entries, sorted.
std::vector<std::string> entries(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// SIGINT or SIGTERM during a render: the earlier complete video at --out and its stills stay as they
// were (the partial video replaced them); the frames rendered are kept beside it as NAME.partial.mp4,
// with their stills as NAME.partial_<frame>.png, replacing an earlier partial file; exit 130 / 143.
TEST(ServeCli, RenderStoppedBySignalKeepsItsFramesBesideAnEarlierVideo) {
  const std::string frames = make_frames("render_signal_frames", 30);
  const std::string dir = temp_dir("render_signal");
  const std::string snap = render_snapshot(frames, dir);
  std::string o;
  ASSERT_EQ(run_command(kPvm + " render --snapshot " + snap + " --data " + frames + " --out " + dir +
                            "/m.mp4 --png-every 10 --settle 1",
                        o),
            0)
      << o;
  const std::string video = read_file(dir + "/m.mp4"), still = read_file(dir + "/m_000000.png");
  ASSERT_EQ(video_frames(dir + "/m.mp4"), 30);
  fs::create_symlink("m.mp4", dir + "/link.mp4");
  std::ofstream(dir + "/link.partial.mp4") << "an older partial file";
  std::ofstream(dir + "/link.partial_000029.png") << "a still of an older partial file";
  // 100000 settle steps a frame: seconds for the 30 frames; the signal comes once the first frame is
  // being written (the video's temporary file exists).
  for (const auto& [name, sig] : {std::pair<std::string, int>{"m", SIGINT}, {"link", SIGTERM}}) {
    const std::string log = dir + "/" + name + "_log.txt";
    const int pid = pvm::test::spawn_until({kPvm, "render", "--snapshot", snap, "--data", frames, "--out",
                                            dir + "/" + name + ".mp4", "--png-every", "1", "--settle", "100000"},
                                           snap, log);
    ASSERT_GT(pid, 0);
    // (The link's video is staged beside the file it names: m.partial.PID.N.mp4.)
    const std::string temp = ".partial." + std::to_string(pid) + ".";
    auto writing = [&] {
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().find(temp) != std::string::npos) return true;
      return false;
    };
    for (int i = 0; i < 1200 && !writing(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_EQ(pvm::test::signal_and_wait(pid, sig), 128 + sig) << read_file(log);
    const std::string said = read_file(log);
    std::smatch m;
    ASSERT_TRUE(std::regex_search(said, m,
                                  std::regex("stopped by SIG(INT|TERM) after (\\d+) frames: they are in " + dir + "/" +
                                             name + "\\.partial\\.mp4, with \\d+ PNG stills")))
        << said;
    const int rendered = std::stoi(m[2]);
    EXPECT_GE(rendered, 1);
    EXPECT_LT(rendered, 30);
    EXPECT_NE(said.find(dir + "/" + name + ".mp4 is as it was"), std::string::npos) << said;
    EXPECT_EQ(video_frames(dir + "/" + name + ".partial.mp4"), rendered) << said;
    EXPECT_FALSE(cv::imread(dir + "/" + name + ".partial_000000.png").empty());
    EXPECT_FALSE(writing());
  }
  // Both runs left m.mp4 (once through the link, which stays a link) and its stills as they were.
  EXPECT_EQ(read_file(dir + "/m.mp4"), video);
  EXPECT_TRUE(fs::is_symlink(dir + "/link.mp4"));
  EXPECT_EQ(read_file(dir + "/m_000000.png"), still);
  for (const char* png : {"/m_000010.png", "/m_000020.png"}) EXPECT_TRUE(fs::exists(dir + png)) << png;
  EXPECT_FALSE(fs::exists(dir + "/m_000001.png"));
  EXPECT_FALSE(fs::exists(dir + "/link.partial_000029.png"));
}

// A complete render removes nothing beside its video: files named like its stills may be the user's
// (frames extracted as clip_%06d.png before `render --out clip.mp4`; a review found them deleted when a
// render removed "the stills of earlier renders"), so an earlier render's stills stay too.
TEST(ServeCli, RenderLeavesFilesNamedLikeItsStillsAlone) {
  const std::string frames = make_frames("render_stale_frames", 6);
  const std::string dir = temp_dir("render_stale");
  const std::string snap = render_snapshot(frames, dir);
  const std::string render =
      kPvm + " render --snapshot " + snap + " --data " + frames + " --out " + dir + "/m.mp4 --settle 1";
  const std::vector<std::string> mine = {"m_000001.png", "m_000003.png", "m_000123.png", "m.partial_000002.png"};
  for (const std::string& f : mine) std::ofstream(dir + "/" + f) << "mine";
  std::string o;
  ASSERT_EQ(run_command(render + " --png-every 2", o), 0) << o;
  for (const char* png : {"/m_000000.png", "/m_000002.png", "/m_000004.png"}) EXPECT_TRUE(fs::exists(dir + png)) << png;
  ASSERT_EQ(run_command(render, o), 0) << o;
  for (const char* png : {"/m_000000.png", "/m_000002.png", "/m_000004.png"}) EXPECT_TRUE(fs::exists(dir + png)) << png;
  for (const std::string& f : mine) EXPECT_EQ(read_file(dir + "/" + f), "mine") << f;
}

// A video or still that cannot be written is a failure while running (exit 1, 2 is for bad options):
// one line naming the file and the fix, and nothing written.
TEST(ServeCli, RenderWriteFailuresExitOneNamingTheFile) {
  const std::string frames = make_frames("render_unwritable_frames", 4);
  const std::string dir = temp_dir("render_unwritable");
  const std::string snap = render_snapshot(frames, dir);
  std::ofstream(dir + "/file") << "a plain file";
  fs::create_directories(dir + "/s/m_000000.png");  // a folder where the first still goes
  struct Case {
    std::string out, extra, says;
  };
  for (const Case& c :
       {Case{dir + "/file/m.mp4", "",
             "cannot write the video " + dir + "/file/m.mp4: cannot create its folder " + dir +
                 "/file: Not a directory — choose another --out"},
        Case{dir + "/" + std::string(300, 'x') + "/m.mp4", "", "File name too long — choose another --out"},
        Case{"/proc/pvm_render_test.mp4", "",
             "cannot write the video /proc/pvm_render_test.mp4: it cannot be created in /proc — check that the folder "
             "is writable, or choose another --out"},
        Case{dir + "/s/m.mp4", " --png-every 1",
             "cannot write the still " + dir + "/s/m_000000.png — check the folder and its free space"}}) {
    std::string o;
    EXPECT_EQ(
        run_command(
            kPvm + " render --snapshot " + snap + " --data " + frames + " --out " + c.out + c.extra + " --settle 1", o),
        1)
        << o;
    EXPECT_EQ(o.rfind("pvm: cannot write the ", 0), 0u) << o;
    EXPECT_NE(o.find(c.says), std::string::npos) << o;
    EXPECT_EQ(std::count(o.begin(), o.end(), '\n'), 1) << o;
    std::error_code ec;
    EXPECT_FALSE(fs::exists(c.out, ec)) << c.out;
  }
  EXPECT_EQ(entries(dir + "/s"), std::vector<std::string>{"m_000000.png"});
  EXPECT_EQ(read_file(dir + "/file"), "a plain file");
}

// Names that failed only once the video was to be written (its temporary name beside it is longer) or
// put in place are refused before any rendering: a name too long, a symbolic link to nothing.
TEST(ServeCli, RenderRefusesNamesTooLongAndLinksToNothingBeforeRendering) {
  const std::string frames = make_frames("render_names_frames", 4);
  const std::string dir = temp_dir("render_names");
  const std::string snap = render_snapshot(frames, dir);
  fs::create_symlink(dir + "/nowhere/x.mp4", dir + "/dangling.mp4");
  fs::create_symlink(dir + "/x.mp4", dir + "/dangling_here.mp4");
  struct Case {
    std::string out, extra, says;
  };
  for (const Case& c :
       {Case{dir + "/" + std::string(236, 'n') + ".mp4", "", "its last name is 240 bytes long"},
        // File systems count bytes: 118 two-byte letters are 236 bytes, over the limit in fewer characters.
        Case{dir + "/" + [] { std::string e; for (int i = 0; i < 118; ++i) e += "\xc3\xa9"; return e; }() + ".mp4", "",
             "its last name is 240 bytes long"},
        Case{dir + "/" + std::string(246, 'n') + ".mp4", "", "at most 231 bytes (a file system's limit: 255) — choose a shorter name"},
        Case{dir + "/" + std::string(224, 'n') + ".mp4", " --png-every 1", "at most 223 bytes (a file system's limit: 255) — choose a shorter name"},
        Case{dir + "/dangling.mp4", "",
             "--out " + dir + "/dangling.mp4: is a symbolic link to nothing (" + dir +
                 "/nowhere/x.mp4) — make its target, or choose another --out"},
        Case{dir + "/dangling_here.mp4", "", "is a symbolic link to nothing"}}) {
    std::string o;
    // --settle 100000 on every frame: a refusal that came only after rendering would take seconds.
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(run_command(kPvm + " render --snapshot " + snap + " --data " + frames + " --out " + c.out + c.extra +
                              " --settle 100000",
                          o),
              2)
        << o;
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3)) << o;
    EXPECT_NE(o.find(c.says), std::string::npos) << o;
    EXPECT_EQ(std::count(o.begin(), o.end(), '\n'), 1) << o;
  }
  std::vector<std::string> expected = {"dangling.mp4", "dangling_here.mp4", "t"};
  EXPECT_EQ(entries(dir), expected);
  // The longest name taken is rendered.
  std::string o;
  const std::string longest = dir + "/" + std::string(227, 'n') + ".mp4";
  ASSERT_EQ(
      run_command(kPvm + " render --snapshot " + snap + " --data " + frames + " --out " + longest + " --settle 1", o),
      0)
      << o;
  EXPECT_EQ(video_frames(longest), 4);
}

TEST(ServeCli, TrackWithADashboardServesThePanelsAndRefusesLearningCommands) {
  const std::string frames = make_frames("track_frames", 20);
  const std::string out = temp_dir("track_out");
  std::string o;
  ASSERT_EQ(run_command(kPvm + " train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                            " --steps 300 --no-progress --out " + out,
                        o),
            0)
      << o;
  // 20 frames x 20,000 settle steps: seconds of tracking, time enough to connect.
  Background p("track --snapshot " + out + "/final.pvm --data " + frames + " --settle 20000 --console 0 --dashboard 0",
               out + "/track_log.txt");
  const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
  const int dport = std::stoi(p.wait_for("dashboard: http://127\\.0\\.0\\.1:(\\d+)/"));
  Conn c(port);
  c.line();
  EXPECT_NE(c.cmd("pause").find("paused"), std::string::npos);
  EXPECT_EQ(c.cmd("status").rfind("ok step", 0), 0u);
  EXPECT_NE(c.cmd("set lr all 0.1").find("not available in `pvm track`"), std::string::npos);
  EXPECT_NE(c.cmd("dream on").find("not available in `pvm track`"), std::string::npos);
  EXPECT_EQ(c.cmd("get unit 0 hidden").rfind("ok unit 0", 0), 0u);
  // A tracker's "step" is a frame of settle steps, and it runs until its video ends.
  const std::string st = c.cmd("status");
  EXPECT_EQ(st.find(" of 0"), std::string::npos) << st;
  const std::string stepped = c.cmd("step");
  EXPECT_NE(stepped.find("stepping 1 frame(s) of 20000 step(s) each: pauses before step " +
                         std::to_string(step_of(st) + 20000)),
            std::string::npos)
      << stepped;
  httplib::Client http("127.0.0.1", dport);
  auto img = http.Get("/api/panels.jpg");
  ASSERT_TRUE(img);
  EXPECT_EQ(img->status, 200);
  const std::string fin = c.cmd("finish");
  EXPECT_EQ(fin.rfind("ok finishing", 0), 0u);
  EXPECT_NE(fin.find("the boxes and video tracked so far are written next"), std::string::npos) << fin;
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
  EXPECT_NE(p.log().find("pvm track:"), std::string::npos) << p.log();
}

// Paused, a tracker still stops on SIGINT / SIGTERM (it once waited for a `resume`).
TEST(ServeCli, PausedTrackerStopsOnASignal) {
  const std::string frames = make_frames("track_sig_frames", 20);
  const std::string out = temp_dir("track_sig_out");
  std::string o;
  ASSERT_EQ(run_command(kPvm + " train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                            " --steps 50 --no-progress --out " + out,
                        o),
            0)
      << o;
  for (int sig : {SIGINT, SIGTERM}) {
    Background p("track --snapshot " + out + "/final.pvm --data " + frames + " --settle 20000 --console 0 --out " +
                     out + "/boxes.csv",
                 out + "/track_sig_log" + std::to_string(sig) + ".txt");
    const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
    Conn c(port);
    c.line();
    const std::string paused = c.cmd("pause");
    EXPECT_NE(paused.find("paused"), std::string::npos) << paused << "\n" << p.log();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    p.signal(sig);
    EXPECT_EQ(p.wait_exit(std::chrono::seconds(10)), 128 + sig) << p.log();
    EXPECT_TRUE(fs::exists(out + "/boxes.csv")) << p.log();
  }
}

// What one client could do to the run or to the other clients is refused (a probe found each).
TEST(ServeCli, ServersRefuseWhatWouldHurtTheRunOrOtherClients) {
  const std::string frames = make_frames("hurt_frames");
  const std::string out = temp_dir("hurt_out");
  ::setenv("PVM_CONSOLE_AUTH_S", "2", 1);
  Background p(train_args(frames, out, "--console 0 --dashboard 0 --token abcdefghijkl"), out + "/log.txt");
  ::unsetenv("PVM_CONSOLE_AUTH_S");
  const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
  const int dport = std::stoi(p.wait_for("dashboard: http://127\\.0\\.0\\.1:(\\d+)/"));
  auto raw_http = [&](const std::string& request) {
    Conn h(dport);
    h.send_raw(request);
    std::string all;
    for (std::string l = h.line(); l != "<closed>" && l != "<timeout>"; l = h.line()) all += l + "\n";
    return all;
  };
  // A chunked body is refused before it is read (cpp-httplib would buffer it without a bound).
  std::string r = raw_http("POST /api/command?token=abcdefghijkl HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: "
                           "chunked\r\nConnection: close\r\n\r\n10\r\nstatus          \r\n0\r\n\r\n");
  EXPECT_NE(r.find("411"), std::string::npos) << r;
  EXPECT_NE(r.find("send the command with a Content-Length"), std::string::npos) << r;
  r = raw_http("POST /api/command?token=abcdefghijkl HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n"
               "Connection: close\r\n\r\n");
  EXPECT_NE(r.find("413"), std::string::npos) << r;
  EXPECT_NE(r.find("a request body holds at most 65536 bytes"), std::string::npos) << r;
  httplib::Client http("127.0.0.1", dport);
  auto nf = http.Get("/nonexistent?token=abcdefghijkl");
  ASSERT_TRUE(nf);
  EXPECT_EQ(nf->status, 404);
  EXPECT_NE(nf->body.find("the dashboard serves GET /"), std::string::npos) << nf->body;
  // A command over 4,096 bytes is refused, not cut and run ("step" + spaces + "7" once ran `step`).
  auto longc = http.Post("/api/command?token=abcdefghijkl", "step" + std::string(4093, ' ') + "7", "text/plain");
  ASSERT_TRUE(longc);
  EXPECT_NE(longc->body.find("command too long"), std::string::npos) << longc->body;
  auto st = http.Post("/api/command?token=abcdefghijkl", "status", "text/plain");
  ASSERT_TRUE(st);
  EXPECT_NE(st->body.find("(running)"), std::string::npos) << st->body;
  // Idle connections do not lock the others out (4 of them once did, for 5 s each).
  {
    std::vector<std::unique_ptr<Conn>> idle;
    for (int i = 0; i < 8; ++i) idle.push_back(std::make_unique<Conn>(dport));
    const auto t0 = std::chrono::steady_clock::now();
    auto s2 = http.Get("/api/status?token=abcdefghijkl");
    ASSERT_TRUE(s2);
    EXPECT_EQ(s2->status, 200);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  }

  // Console: a connection that does not authenticate in time, or sends 3 other lines, is closed.
  {
    Conn silent(port);
    silent.line();
    const std::string bye = silent.line(6000);
    EXPECT_NE(bye.find("not authenticated within 2 s"), std::string::npos) << bye;
    EXPECT_EQ(silent.line(3000), "<closed>");
  }
  {
    Conn chatty(port);
    chatty.line();
    chatty.cmd("status");
    chatty.cmd("help");
    EXPECT_NE(chatty.cmd("status").find("not authenticated after 3 lines"), std::string::npos);
    EXPECT_EQ(chatty.line(3000), "<closed>");
    Conn wrong(port);
    wrong.line();
    EXPECT_NE(wrong.cmd("token").find("token"), std::string::npos);  // its usage, not "not authenticated"
  }
  // The last line before the end of the input is answered though it has no newline.
  {
    Conn piped(port);
    piped.send_raw("token abcdefghijkl\nget step");
    piped.shutdown_write();
    piped.line();
    EXPECT_EQ(piped.line(), "ok authenticated");
    EXPECT_EQ(piped.line().rfind("ok step ", 0), 0u);
  }
  Conn c(port);
  c.line();
  ASSERT_EQ(c.cmd("token abcdefghijkl"), "ok authenticated");
  // Rates that would end the run on NaN, and numbers that are not decimal.
  EXPECT_NE(c.cmd("set lr all 1e308").find("is above 1"), std::string::npos);
  EXPECT_NE(c.cmd("set readout_lr 5").find("is above 1"), std::string::npos);
  EXPECT_NE(c.cmd("set lr all 0x10").find("is not a learning rate"), std::string::npos);
  EXPECT_EQ(c.cmd("set lr all 1e-320").rfind("ok lr of all", 0), 0u);
  EXPECT_EQ(c.cmd("set lr all -0"), "ok lr of all 2 layers = 0");
  EXPECT_EQ(c.cmd("get step --json --json").rfind("{\"data\"", 0), 0u);
  EXPECT_NE(c.cmd("get unit 1 5 5").find("no unit at row 5 column 5 of layer 1"), std::string::npos);
  // Snapshots replace nothing but snapshots: not the data, not the log, not other files.
  const std::string copy = out + "/data_copy.avi";
  std::ofstream(copy) << "video";
  EXPECT_NE(c.cmd("snapshot " + copy).find("ends in .pvm"), std::string::npos);
  EXPECT_NE(c.cmd("snapshot train_log.csv").find("ends in .pvm"), std::string::npos);
  std::ofstream(out + "/notes.pvm") << "my notes";
  EXPECT_NE(c.cmd("snapshot notes.pvm").find("is not a pvm snapshot, so it is not replaced"), std::string::npos);
  EXPECT_EQ(read_file(out + "/notes.pvm"), "my notes");
  EXPECT_EQ(read_file(copy), "video");
  // Relative paths are inside OUT, and an earlier snapshot may be replaced.
  EXPECT_NE(c.cmd("snapshot sub_snap.pvm").find("written to " + out + "/sub_snap.pvm"), std::string::npos);
  EXPECT_EQ(c.cmd("snapshot sub_snap.pvm").rfind("ok snapshot", 0), 0u);
  EXPECT_TRUE(p.running());
  EXPECT_EQ(c.cmd("finish").rfind("ok finishing", 0), 0u);
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
}

// With every console slot taken, one that has been idle long enough gives its place to a newcomer.
TEST(ServeCli, IdleConsoleConnectionsGiveWayWhenTheSlotsAreFull) {
  const std::string frames = make_frames("evict_frames");
  const std::string out = temp_dir("evict_out");
  ::setenv("PVM_CONSOLE_IDLE_S", "2", 1);
  Background p(train_args(frames, out, "--console 0"), out + "/log.txt");
  ::unsetenv("PVM_CONSOLE_IDLE_S");
  const int port = std::stoi(p.wait_for("console: nc 127\\.0\\.0\\.1 (\\d+)"));
  std::vector<std::unique_ptr<Conn>> held;
  for (int i = 0; i < 32; ++i) {
    held.push_back(std::make_unique<Conn>(port));
    EXPECT_EQ(held.back()->line().rfind("ok pvm console", 0), 0u);
  }
  Conn busy(port);  // all 32 slots were active a moment ago
  EXPECT_NE(busy.line().find("too many console clients"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  Conn late(port);
  EXPECT_EQ(late.line().rfind("ok pvm console", 0), 0u);
  EXPECT_EQ(late.cmd("status").rfind("ok step", 0), 0u);
  EXPECT_NE(held.front()->line().find("closed: idle for over 2 s"), std::string::npos);
  EXPECT_EQ(late.cmd("finish").rfind("ok finishing", 0), 0u);
  EXPECT_EQ(p.wait_exit(), 0) << p.log();
}

TEST(ServeCli, BadServeOptionsAreOneLineErrors) {
  const std::string frames = make_frames("badopt_frames", 5);
  const std::string out = temp_dir("badopt_out");
  std::string o;
  const std::string base = "train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                           " --steps 10 --no-progress --out " + out;
  EXPECT_EQ(run_command(kPvm + " " + base + " --console 70000", o), 2);
  EXPECT_NE(o.find("--console: 70000 is not a port"), std::string::npos) << o;
  EXPECT_EQ(run_command(kPvm + " " + base + " --dashboard 0 --token short", o), 2);
  EXPECT_NE(o.find("--token"), std::string::npos) << o;
  // A port that is taken.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ::listen(fd, 1);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  const int taken = ntohs(a.sin_port);
  EXPECT_EQ(run_command(kPvm + " " + base + " --console " + std::to_string(taken), o), 2);
  EXPECT_NE(o.find("--console " + std::to_string(taken)), std::string::npos) << o;
  EXPECT_EQ(run_command(kPvm + " " + base + " --dashboard " + std::to_string(taken), o), 2);
  EXPECT_NE(o.find("--dashboard " + std::to_string(taken)), std::string::npos) << o;
  EXPECT_NE(o.find("choose another port"), std::string::npos) << o;
  ::close(fd);
  // An address this machine does not have (TEST-NET-3) is not a port problem.
  EXPECT_EQ(run_command(kPvm + " " + base + " --console 0 --listen 203.0.113.7 --token abcdefghijkl", o), 2);
  EXPECT_NE(o.find("--listen 203.0.113.7 is not an address of this machine"), std::string::npos) << o;
  EXPECT_EQ(o.find("choose another port"), std::string::npos) << o;
}

}  // namespace
