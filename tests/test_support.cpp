// Implementation of the shared test helpers.
#include "test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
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

}  // namespace pvm::test
