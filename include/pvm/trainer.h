// The online training loop behind `pvm train`: frames -> schedule -> step, with a progress display,
// a CSV learning log, periodic and final snapshots, clean stop on SIGINT/SIGTERM, and exact resume.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace pvm {

struct TrainOptions {
  std::string model_path;   // a model spec (new model) ...
  std::string resume_path;  // ... or a snapshot to continue from (exactly one of the two)
  std::vector<std::string> data;  // frame sources; empty with --resume = the snapshot's own list
  int64_t steps = 0;              // steps to run in this invocation
  int threads = 0;                // 0 = all cores
  uint64_t seed = 1;
  std::string out_dir = "runs/train";
  int64_t snapshot_every = 100000;
  std::vector<int64_t> snapshot_at;  // also write snapshot_<N>.pvm when the step count reaches each N
  int64_t log_every = 1000;
  bool frozen = false;  // run with learning frozen (forward passes and features only)
  // Supervised readout training on labeled sequences (§5.1): the readouts learn at supervised_rate
  // (the spec's, or supervised_rate_override when > 0) against teaching heatmaps of the boxes.
  bool supervised = false;
  double supervised_rate_override = -1.0;
  // Experiment 2 priming (§4.3, needs --resume and --supervised): the predictor is frozen for good
  // (no update at all, no schedule), only the readouts learn.
  bool prime = false;
  bool progress = true; // a progress bar when stderr is a terminal, plain lines otherwise
  bool quiet = false;   // no learning-curve summary at the end
};

// Runs training. Returns the process exit code: 0 when all steps ran, 130 / 143 after a clean stop on
// SIGINT / SIGTERM (a final snapshot is written first). Throws pvm::Error subclasses for bad input.
int run_train(const TrainOptions& opt);

}  // namespace pvm
