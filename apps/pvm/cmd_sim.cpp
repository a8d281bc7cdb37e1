// `pvm synth` and `pvm approach`: the virtual world's subcommands (see commands.h, docs/virtual-world.md).
#include <fmt/format.h>

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "pvm/errors.h"
#include "pvm/stop_signals.h"
#include "pvm/sim_tools.h"

namespace pvm {

namespace {

// "96" -> 96x96, "320x240" -> 320x240.
void parse_size(const std::string& s, int& w, int& h) {
  auto bad = [&] {
    return UsageError(fmt::format("--size '{}' is not a size — use N (square, e.g. 96) or WxH (e.g. 320x240)", s));
  };
  const size_t x = s.find_first_of("xX");
  try {
    size_t used = 0;
    if (x == std::string::npos) {
      w = h = std::stoi(s, &used);
      if (used != s.size()) throw bad();
    } else {
      w = std::stoi(s.substr(0, x), &used);
      if (used != x) throw bad();
      const std::string hs = s.substr(x + 1);
      h = std::stoi(hs, &used);
      if (used != hs.size()) throw bad();
    }
  } catch (const std::logic_error&) {
    throw bad();
  }
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    size_t end = s.find(',', start);
    if (end == std::string::npos) end = s.size();
    if (end > start) out.push_back(s.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

}  // namespace

void add_sim_commands(CLI::App& app, std::vector<Subcommand>& out) {
  // ---- synth ----
  struct SynthArgs {
    sim::SynthOptions o;
    std::string size = "96", object = "ball", camera = "handheld";
    bool no_progress = false, no_shadows = false;
  };
  auto sa = std::make_shared<SynthArgs>();
  auto* synth = app.add_subcommand("synth",
                                   "Render labeled synthetic sequences in the virtual world (MuJoCo room, "
                                   "green ball, distractors, changing lights) in pvm's sequence format, "
                                   "with a manifest");
  add_integer_option(synth, "--scenes", sa->o.scenes, "number of sequences (one seeded scene each)")->required();
  add_integer_option(synth, "--frames", sa->o.frames, "frames per sequence")->required();
  synth->add_option("--size", sa->size, "frame size: N (square) or WxH (default 96)");
  synth->add_option("--seed", sa->o.seed, "seed: the same seed gives the same frames (default 1)")
      ->transform(pvm::kSeedCheck);
  synth->add_option("--out", sa->o.out, "output folder (replaced if it holds an earlier synth output)")->required();
  synth->add_option("--object", sa->object, "target object: ball (the green ball, default), box or cylinder");
  synth->add_option("--camera", sa->camera, "handheld (wandering, shaking; default) or robot (the robot's camera)");
  synth->add_option("--label", sa->o.label, "visible (box of the visible pixels, default) or full (projected box)");
  synth->add_option("--fps", sa->o.fps, "frames per simulated second (default 20)");
  synth->add_flag("--no-shadows", sa->no_shadows, "no spot-light shadows (faster rendering)");
  synth->add_flag("--no-progress", sa->no_progress, "no progress display");
  out.push_back({synth, [sa]() {
                   sim::SynthOptions o = sa->o;
                   parse_size(sa->size, o.width, o.height);
                   o.target = sim::parse_target(sa->object, "--object");
                   o.camera = sim::parse_camera(sa->camera, "--camera");
                   o.progress = !sa->no_progress;
                   o.shadows = !sa->no_shadows;
                   StopSignals stop;  // SIGINT / SIGTERM: stop at a frame, nothing written (exit 130 / 143)
                   const nlohmann::json m = sim::run_synth(o);
                   int present = 0, total = 0;
                   for (const auto& s : m["sequences"]) {
                     present += s["present"].get<int>();
                     total += s["frames"].get<int>();
                   }
                   std::printf(
                       "wrote %d sequences (%d frames, target present in %d) to %s; manifest %s/manifest.json; "
                       "%.0f frames/s rendered\n",
                       o.scenes, total, present, o.out.c_str(), o.out.c_str(),
                       m["render_frames_per_second"].get<double>());
                   return 0;
                 }});

  // ---- approach ----
  struct ApproachArgs {
    sim::ApproachOptions o;
    std::string trackers;
    bool no_distractors = false, no_lights = false, no_progress = false;
  };
  auto aa = std::make_shared<ApproachArgs>();
  auto* ap = app.add_subcommand("approach",
                                "Experiment 3: the robot approaches the green ball steered by a tracker's "
                                "box (PID); success = bump within the time limit; success rate with a "
                                "95% Wilson interval, time to reach, videos");
  ap->add_option("--tracker", aa->trackers,
                 "comma-separated trackers: gt (ground truth), csrt, kcf, hs, ..., pvm:SNAPSHOT (several snapshots of "
                 "one run give success against training steps)")
      ->required();
  add_integer_option(ap, "--trials", aa->o.trials, "trials per tracker (default 20)");
  ap->add_option("--seed", aa->o.seed, "seed of the trial layouts (default 1)")->transform(pvm::kSeedCheck);
  ap->add_option("--out", aa->o.out, "output folder: summary.json, summary.csv, trials.csv, videos/")->required();
  add_integer_option(ap, "--videos", aa->o.videos, "annotated MP4s of the first K trials of each tracker (default 0)");
  add_integer_option(ap, "--size", aa->o.size, "robot camera resolution, square (default 96)");
  ap->add_option("--time-limit", aa->o.time_limit, "simulated seconds per trial (default 20, the paper's)");
  add_integer_option(ap, "--settle", aa->o.settle, "PVM settle steps per frame (default: the snapshot's spec)");
  ap->add_flag("--no-distractors", aa->no_distractors, "no distractor objects in the room");
  ap->add_flag("--no-light-events", aa->no_lights, "lights stay as they are");
  ap->add_flag("--no-progress", aa->no_progress, "no progress display");
  out.push_back({ap, [aa]() {
                   sim::ApproachOptions o = aa->o;
                   o.trackers = split_commas(aa->trackers);
                   o.distractors = !aa->no_distractors;
                   o.light_events = !aa->no_lights;
                   o.progress = !aa->no_progress;
                   StopSignals stop;  // SIGINT / SIGTERM: stop at a frame, nothing written (exit 130 / 143)
                   const auto res = sim::run_approach(o);
                   std::printf("%-40s %8s %9s %7s %17s %10s\n", "tracker", "steps", "reached", "rate",
                               "95% CI (Wilson)", "mean time");
                   for (const auto& r : res) {
                     std::printf("%-40s %8s %4d/%-4d %6.1f%% %7.1f%%..%5.1f%% %10s\n", r.tracker.c_str(),
                                 r.training_steps >= 0 ? std::to_string(r.training_steps).c_str() : "-", r.successes,
                                 static_cast<int>(r.trials.size()), 100 * r.ci.rate, 100 * r.ci.lo, 100 * r.ci.hi,
                                 r.successes > 0 ? fmt::format("{:.2f}s", r.mean_time).c_str() : "–");
                   }
                   std::printf("summary: %s/summary.json, %s/summary.csv, %s/trials.csv\n", o.out.c_str(),
                               o.out.c_str(), o.out.c_str());
                   return 0;
                 }});
}

}  // namespace pvm
