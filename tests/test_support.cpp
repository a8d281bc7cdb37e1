// Implementation of the shared test helpers.
#include "test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <csignal>
#include <fstream>
#include <sstream>
#include <thread>
#include <cstdio>
#include <filesystem>

namespace fs = std::filesystem;

namespace pvm::test {

std::string source_path(const std::string& rel) { return std::string(PVM_SOURCE_DIR) + "/" + rel; }

std::string shared_data_dir() {
  if (const char* env = std::getenv("PVM_SHARED_DATA")) {
    return fs::is_directory(env) ? std::string(env) : std::string();
  }
  fs::path p = fs::path(PVM_SOURCE_DIR).parent_path() / "shared" / "data";
  return fs::is_directory(p) ? p.string() : std::string();
}

std::string temp_dir(const std::string& tag) {
  fs::path p = fs::temp_directory_path() / ("pvm_test_" + std::to_string(getpid()) + "_" + tag);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

int run_command(const std::string& cmd, std::string& output) {
  output.clear();
  FILE* f = popen((cmd + " 2>&1").c_str(), "r");
  if (!f) return -1;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), f)) > 0) output.append(buf.data(), n);
  int st = pclose(f);
  if (WIFEXITED(st)) return WEXITSTATUS(st);
  if (WIFSIGNALED(st)) return 128 + WTERMSIG(st);
  return -1;
}

int run_and_signal(const std::vector<std::string>& argv, const std::string& ready, int sig, std::string& output) {
  const std::string log = temp_dir("signal_log") + "/log.txt";
  const int pid = spawn_until(argv, ready, log);
  int code = -1;
  if (pid > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    code = signal_and_wait(pid, sig);
  }
  std::ifstream in(log, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  output = ss.str();
  return code;
}

int spawn_until(const std::vector<std::string>& argv, const std::string& ready, const std::string& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (!std::freopen(log.c_str(), "a", stdout) || !std::freopen(log.c_str(), "a", stderr)) _exit(126);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  for (int i = 0; i < 1200; ++i) {
    if (fs::exists(ready)) return pid;
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return -1;
}

int signal_and_wait(int pid, int sig) {
  kill(pid, sig);
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

}  // namespace pvm::test
