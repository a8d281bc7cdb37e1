// What the virtual world is used for: labeled synthetic sequences (`pvm synth`) and Experiment 3's
// closed-loop target approach (`pvm approach`). See docs/virtual-world.md.
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pvm/box.h"
#include "pvm/sim.h"
#include "pvm/tracker.h"

namespace pvm::sim {

// ---- pvm synth ----

struct SynthOptions {
  int scenes = 4;
  int frames = 300;
  int width = 96, height = 96;
  uint64_t seed = 1;
  std::string out;
  TargetKind target = TargetKind::kBall;
  CameraMode camera = CameraMode::kHandheld;
  std::string label = "visible";  // "visible": box of the visible pixels; "full": the projected box
  double fps = 20;
  bool shadows = true;  // spot-light shadows (the main rendering cost)
  bool progress = true;
};

// Renders opt.scenes sequences of opt.frames frames each and writes them in pvm's sequence format
// (docs/datasets.md) as opt.out/<name>/, plus opt.out/manifest.json (per sequence: seed, camera,
// object, frames with the target present / absent, absent stretches, occluded frames, light events,
// pushes). Everything is written into "<out>.tmp" first and renamed, so a failure leaves no partial
// output; an earlier synth output at `out` is replaced, any other existing path is refused.
// Deterministic for a seed. Throws UsageError naming the option for bad options, SimError/DataError.
// Returns the manifest.
nlohmann::json run_synth(const SynthOptions& opt);

// ---- pvm approach (Experiment 3) ----

// A PID controller on the horizontal offset of the box centre (steering) with a forward speed that
// drops when the target is off-centre; spins towards the side the target was last seen on when the
// box is absent, and keeps going straight for a moment when a large box (the target right ahead, below
// the view) disappears.
struct PidGains {
  double kp = 2.2, ki = 0.3, kd = 0.15;  // rad/s per unit of offset (offset: -1 left edge .. +1 right edge)
  double v_max = 0.45;                   // m/s
  double search_rate = 1.5;              // rad/s
  double coast_s = 1.2;                  // seconds straight ahead after losing a large box
};

struct WheelCommand {
  double left = 0, right = 0;  // rad/s
  double v = 0, omega = 0;     // m/s, rad/s (positive = turn left)
  bool searching = false;
};

class ApproachController {
 public:
  explicit ApproachController(const PidGains& g = {}) : g_(g) {}
  void reset();
  WheelCommand update(const MaybeBox& box, int width, int height, double dt);

 private:
  PidGains g_;
  double integral_ = 0, prev_ = 0, lost_ = 0, last_area_ = 0;
  bool have_prev_ = false;
  int last_side_ = -1;  // -1 = left (search counter-clockwise first), +1 = right
};

struct ApproachOptions {
  std::vector<std::string> trackers;  // names for make_tracker, "pvm:SNAPSHOT", or "gt"
  int trials = 20;
  uint64_t seed = 1;
  std::string out;
  int videos = 0;  // annotated videos of the first K trials of each tracker
  int size = 96;
  double time_limit = 20;  // simulated seconds
  double fps = 20;
  bool distractors = true;
  bool light_events = true;
  int settle = 0;  // PVM settle steps (0 = the snapshot's spec)
  PidGains gains;
  bool progress = true;
};

// Where trial k puts the ball: 0.5..1.0 m from the robot's centre, within ±40° of its heading.
struct TrialSetup {
  uint64_t scene_seed = 0;
  double distance = 0, angle_deg = 0;
};
TrialSetup trial_setup(uint64_t seed, int trial);

struct TrialResult {
  int trial = 0;
  bool success = false;
  double time = 0;  // seconds to the bump (or the time limit)
  double distance = 0, angle_deg = 0;
  int frames = 0;
  int frames_with_box = 0;  // frames where the tracker gave a box
  int frames_with_gt = 0;   // frames where the target was visible
};

struct WilsonInterval {
  double rate = 0, lo = 0, hi = 0;
};
// Wilson score interval for k successes in n trials (z = 1.96: 95 %); n = 0 gives {0, 0, 1}.
WilsonInterval wilson_interval(int k, int n, double z = 1.96);

// Runs trial k with `tracker` (a fresh scene; the tracker's learned state is kept). Requires a
// current GL context (GlContext). `video` non-empty: writes an annotated MP4 there.
TrialResult run_approach_trial(Tracker& tracker, const ApproachOptions& opt, int trial, const std::string& video = "");

struct TrackerApproach {
  std::string tracker;
  long training_steps = -1;  // PVM snapshots: the snapshot's step
  std::vector<TrialResult> trials;
  int successes = 0;
  WilsonInterval ci;
  double mean_time = 0, median_time = 0;  // over successful trials
};

// Every tracker on the same trials; writes opt.out/summary.json, summary.csv, trials.csv and
// videos/*.mp4. Throws UsageError for bad options or an unknown tracker, SnapshotError for a bad
// snapshot, before any trial runs.
std::vector<TrackerApproach> run_approach(const ApproachOptions& opt);

// A progress line on stderr: a bar on a terminal, plain lines otherwise.
class Progress {
 public:
  Progress(std::string what, long total, bool enabled);
  void update(long done, const std::string& note = "");
  void finish(const std::string& note = "");

 private:
  std::string what_;
  long total_;
  bool enabled_, tty_;
  double start_, last_print_ = -1;
  int last_percent_ = -1;
};

}  // namespace pvm::sim
