// The command interpreter of a running PVM (PVM_SPEC.md §8.1 minus code execution) and the run
// control behind the TCP console and the web dashboard: commands are parsed at once in the caller's
// thread, queued, and applied by the training thread at the next step boundary, in arrival order —
// so the same commands at the same steps give the same result.
#pragma once
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pvm/network.h"
#include "pvm/serve_panels.h"
#include "pvm/trainer.h"

namespace pvm {

// One answer to one command: a single line of text (never a newline inside) and, optionally,
// structured data for the JSON form.
struct Reply {
  bool ok = true;
  std::string text;
  nlohmann::json data;  // null when there is nothing beyond the text
  // A vector reply (`get`): the values, turned into text and data only when the reply is formatted or
  // resolved — in the server's thread, not the training thread that answered the command.
  std::shared_ptr<const std::vector<float>> values;
  // "ok TEXT" / "error: TEXT", or the JSON object {"ok":..,"reply":..,"data":..} — always one line.
  std::string format(bool json) const;
  // Fills text and data from `values` (no-op without them).
  void resolve();
  static Reply error(std::string msg);
  static Reply okay(std::string msg, nlohmann::json data = nullptr);
  // `what` is the text's subject ("unit 3 hidden").
  static Reply vector(std::string what, std::vector<float> v);
};

// A parsed command line: the canonical command name and its arguments. `json` is set by a trailing
// `--json` token (that one reply in JSON).
struct Command {
  std::string name;
  std::vector<std::string> args;
  bool json = false;
};

// Parses one line. Returns false and sets `error` (one line, naming the command and the fix) for an
// empty line, an unknown command, wrong arity or a malformed number. Never throws.
bool parse_command(const std::string& line, Command& out, std::string& error);

// A decimal number of a command ("1e-4", "0.5"; not hex, inf or nan); one too small for a double
// (1e-320) is 0 or subnormal, and -0 is 0.
bool parse_decimal(const std::string& s, double& v);

// The command table for `help`: names, usage, one-line description.
struct CommandInfo {
  const char* name;
  const char* usage;
  const char* help;
};
const std::vector<CommandInfo>& command_table();

// Input manipulations of §8.1 (flags[0]); at most one is active.
enum class InputMode {
  kNone,
  kDream,
  kBlindspot,
  kGray,
  kNoise,
  kNoiseSpot,
  kInverseSpot,
  kPartialDream,
  kBlinks,
  kNoisySignal,
  kInverseSpotNoise,
  kDreamSpot,
  kDeepDream
};
const char* to_string(InputMode m);

// Writes the manipulated frame of step n into `out` (same size as `frame`: side × side × channels).
// `predicted` is the network's predicted frame (layer-0 predictions ×255, same layout). Noise comes
// from a stream seeded by (seed, n): deterministic. `wrap` reproduces the uint8 wraparound of
// noisy_signal (compat_uint8_wrap); otherwise values saturate.
void apply_input_mode(InputMode mode, const uint8_t* frame, const uint8_t* predicted, uint8_t* out, int side,
                      int channels, int64_t n, uint64_t seed, bool wrap);

// The run control: a TrainHook for `pvm train`, fed by any number of threads.
class Controller : public TrainHook {
 public:
  Controller();
  ~Controller() override;
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // Thread-safe. A parse error is answered at once; any other command is answered by the training
  // thread at its next step boundary (or at once with an error if no run is attached any more).
  // The future always receives exactly one Reply.
  std::shared_future<Reply> submit(const std::string& line);
  // submit + wait; a reply that does not come within `timeout` is an error reply (the command
  // still runs at the boundary).
  Reply call(const std::string& line, std::chrono::milliseconds timeout = std::chrono::seconds(30));

  // The latest view of the network for the dashboard: taken by the training thread at a step
  // boundary when asked, at most once per `min_interval` for all clients together; waits up to
  // `timeout` for a fresh one. Returns null before the first step.
  std::shared_ptr<const Capture> capture(std::chrono::milliseconds min_interval, std::chrono::milliseconds timeout);
  // Status as JSON (step, steps/s, paused, learning state, input mode, error and rate history);
  // safe from any thread, never touches the network.
  nlohmann::json status_json() const;
  bool attached() const { return attached_.load(); }
  // The model of the attached run (null before on_start), for drawing captures.
  std::shared_ptr<const Topology> topology() const;
  std::shared_ptr<const ModelSpec> spec() const;
  bool ended() const { return ended_.load(); }

  // TrainHook (training thread only).
  void on_start(const TrainSession& session) override;
  bool at_boundary(int64_t n) override;
  const uint8_t* input_frame(const uint8_t* frame, int64_t n) override;
  void after_step(const uint8_t* input) override;
  void on_end(int64_t steps_done, const std::string& final_snapshot, bool finished) override;

  // Tracking mode (`pvm track --dashboard`): learning and input commands are refused, run control and
  // inspection work. Call before on_start.
  void set_tracking(bool on) { tracking_ = on; }

  // For tests: apply the queued commands now, as at a boundary, without blocking for a pause.
  void drain_for_test(int64_t n) { drain(n); }
  bool paused() const { return paused_.load(); }

 private:
  struct Pending {
    Command cmd;
    std::promise<Reply> promise;
  };
  void drain(int64_t n);
  Reply execute(const Command& c, int64_t n);
  Reply cmd_get(const std::vector<std::string>& path);
  Reply cmd_status(int64_t n);
  Reply cmd_nanscheck();
  Reply cmd_set(const Command& c);
  Reply cmd_input(const Command& c);
  void take_capture(int64_t n);
  void publish_status(int64_t n);
  void predicted_frame(std::vector<uint8_t>& out) const;

  TrainSession session_;
  Network* net_ = nullptr;
  std::shared_ptr<const Topology> topo_;  // guarded by cap_mu_
  std::shared_ptr<const ModelSpec> spec_;
  std::atomic<bool> attached_{false}, ended_{false};

  std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::deque<std::unique_ptr<Pending>> queue_;
  std::atomic<bool> has_pending_{false};

  // Run control (training thread; paused_ is read by status_json).
  std::atomic<bool> paused_{false};
  int64_t step_budget_ = 0;
  bool finish_ = false;
  InputMode mode_ = InputMode::kNone;
  bool tracking_ = false;
  std::vector<uint8_t> input_buf_, pred_buf_;
  const uint8_t* last_input_ = nullptr;

  // Dashboard capture.
  mutable std::mutex cap_mu_;
  std::condition_variable cap_cv_;
  std::atomic<bool> want_capture_{false};
  std::atomic<bool> watching_{false};
  std::shared_ptr<const Capture> capture_;
  std::chrono::steady_clock::time_point capture_time_{};
  uint64_t capture_seq_ = 0;
  // Predictions made before the last step (aligned with the signal it saw), kept only while a
  // dashboard watches: [0] = before the last step, [1] = before the current one.
  std::vector<std::vector<float>> pred_hist_[2];
  int64_t pred_hist_step_[2] = {-1, -1};
  std::chrono::steady_clock::time_point last_watch_{};
  double serve_seconds_ = 0.0;  // training-thread time spent for the dashboard
  int64_t captures_ = 0;

  // Speed and history (written by the training thread under status_mu_).
  mutable std::mutex status_mu_;
  nlohmann::json status_;  // the last published status
  std::chrono::steady_clock::time_point t_sample_{};
  int64_t step_sample_ = 0;
  double steps_per_s_ = 0.0;
  std::vector<double> err_sum_;
  int64_t err_count_ = 0;
  int64_t window_ = 100;
  nlohmann::json history_ = nlohmann::json::array();
};

}  // namespace pvm
