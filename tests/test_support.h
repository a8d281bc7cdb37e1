// Small helpers shared by the test programs: locating real data, temporary folders, running `pvm`.
#pragma once
#include <string>
#include <vector>

namespace pvm::test {

// The project's ../shared/data folder, or "" when it is absent (tests then GTEST_SKIP with a message).
std::string shared_data_dir();
// Path under the project root.
std::string source_path(const std::string& rel);
// A fresh, empty temporary folder unique to this test process and `tag`.
std::string temp_dir(const std::string& tag);
// Runs a shell command, returns its exit status (as from WEXITSTATUS, or 128+signal) and captures
// stdout+stderr into `output`.
int run_command(const std::string& cmd, std::string& output);
// Runs argv[0] with argv (no shell), waits until `ready` exists (at most 60 s), sends `sig` and waits
// for the process. Returns its exit status (the code, or 128 + the signal that killed it; -1 when
// `ready` never appeared, the process then killed) with stdout+stderr in `output`.
int run_and_signal(const std::vector<std::string>& argv, const std::string& ready, int sig, std::string& output);
// Starts argv[0] with argv (no shell), stdout+stderr appended to `log`, and returns once `ready` exists
// (at most 60 s). Returns the process id (-1 when `ready` never appeared; the process is then killed).
int spawn_until(const std::vector<std::string>& argv, const std::string& ready, const std::string& log);
// Sends `sig` to `pid` and waits: the exit status as run_command gives it.
int signal_and_wait(int pid, int sig);

}  // namespace pvm::test

#define PVM_REQUIRE_SHARED_DATA(dir_var)                                                        \
  std::string dir_var = ::pvm::test::shared_data_dir();                                          \
  if (dir_var.empty()) GTEST_SKIP() << "../shared/data is absent: real-video test skipped";
