// The online training loop behind `pvm train`: frames -> schedule -> step, with a progress display,
// a CSV learning log, periodic and final snapshots, clean stop on SIGINT/SIGTERM, and exact resume.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace pvm {

class Network;

// What the trainer lends a TrainHook for the run (valid from on_start to on_end, training thread only).
struct TrainSession {
  Network* net = nullptr;
  std::string out_dir;
  std::string data_description;
  int64_t first_step = 0;  // steps_done() when this invocation started
  int64_t last_step = 0;   // the step count the run ends at (unless stopped); 0: until its data ends
  // Network steps between two boundaries: 1 for training; `pvm track` runs its settle steps per frame.
  int64_t steps_per_boundary = 1;
  // Writes a snapshot with the trainer's run metadata (frame position, data list) to `path` (a file
  // name alone goes into out_dir); returns the path written. Throws SnapshotError / UsageError.
  std::function<std::string(const std::string& path)> save_snapshot;
  // True once SIGINT/SIGTERM arrived: a hook that blocks (pause) must return soon after.
  std::function<bool()> stop_requested;
};

// Steering a run from outside the core (the console and dashboard of src/serve implement it; the
// trainer does not depend on them). All calls come from the training thread, at step boundaries.
// Contract: a hook that receives no command must change nothing — training stays bit-identical.
class TrainHook {
 public:
  virtual ~TrainHook() = default;
  virtual void on_start(const TrainSession& session) = 0;
  // Before step n runs, after its schedule events were applied: may change the network's learning
  // state, block while paused, write snapshots. Returns false to end the run now (`finish`).
  virtual bool at_boundary(int64_t n) = 0;
  // The frame step n is given: `frame` itself, or a manipulated copy owned by the hook (valid until
  // the next call).
  virtual const uint8_t* input_frame(const uint8_t* frame, int64_t n) = 0;
  // After the step ran on `input` (the pointer input_frame returned).
  virtual void after_step(const uint8_t* input) = 0;
  // Once, after the final snapshot was written (`finished` = ended by at_boundary returning false).
  virtual void on_end(int64_t steps_done, const std::string& final_snapshot, bool finished) = 0;
};

struct TrainOptions {
  std::string model_path;   // a model spec (new model) ...
  std::string resume_path;  // ... or a snapshot to continue from (exactly one of the two)
  std::vector<std::string> data;  // frame sources; empty with --resume = the snapshot's own list
  int64_t steps = 0;              // steps to run in this invocation
  int threads = 0;                // 0 = all cores
  uint64_t seed = 1;
  std::string out_dir = "runs/train";
  int64_t snapshot_every = 100000;
  // False: --snapshot-every was not given, and a resumed run keeps its snapshot's interval (which
  // compat_supervised_reset's labeled stream also follows).
  bool snapshot_every_given = true;
  std::vector<int64_t> snapshot_at;  // also write snapshot_<N>.pvm when the step count reaches each N
  int64_t log_every = 1000;
  // False: --log-every was not given, and a resumed run keeps its snapshot's interval.
  bool log_every_given = true;
  bool frozen = false;  // run with learning frozen (forward passes and features only)
  // Supervised readout training on labeled sequences (§5.1): the readouts learn at supervised_rate
  // (the spec's, or supervised_rate_override when >= 0) against teaching heatmaps of the boxes.
  bool supervised = false;
  // False: neither --supervised nor --no-supervised was given, and a resumed run goes on as its
  // snapshot's did (a supervised one supervised).
  bool supervised_given = true;
  double supervised_rate_override = -1.0;
  // Experiment 2 priming (§4.3, needs --resume and --supervised): the predictor is frozen for good
  // (no update at all, no schedule), only the readouts learn.
  bool prime = false;
  bool progress = true; // a progress bar when stderr is a terminal, plain lines otherwise
  bool quiet = false;   // no learning-curve summary at the end
  // Optional steering (console / dashboard): called at every step boundary. Not owned.
  TrainHook* hook = nullptr;
};

// Runs training. Returns the process exit code: 0 when all steps ran or a hook finished the run, 130 / 143 after a clean stop on
// SIGINT / SIGTERM (a final snapshot is written first). Throws pvm::Error subclasses for bad input.
int run_train(const TrainOptions& opt);

}  // namespace pvm
