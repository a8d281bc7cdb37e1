// Experiment 3 (paper §"Experiment 3"): the robot starts at a fixed spot, the ball lies 0.5..1.0 m
// ahead within ±40°, and each frame the tracker's box steers the robot through a PID controller;
// success = the robot bumps the ball within the time limit.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "pvm/dataset.h"
#include "pvm/frames.h"
#include "pvm/pvm_tracker.h"
#include "pvm/rng.h"
#include "pvm/scoring.h"
#include "pvm/sim_tools.h"
#include "pvm/staging_folder.h"
#include "pvm/stop_signals.h"

namespace fs = std::filesystem;

namespace pvm::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

void ApproachController::reset() {
  integral_ = prev_ = lost_ = last_area_ = 0;
  have_prev_ = false;
  last_side_ = -1;
}

WheelCommand ApproachController::update(const MaybeBox& box, int width, int height, double dt) {
  WheelCommand c;
  if (box && box->w > 0 && box->h > 0) {
    const double half = 0.5 * width;
    const double e = std::clamp((box->x + 0.5 * box->w - half) / half, -1.0, 1.0);
    integral_ = std::clamp(integral_ + e * dt, -1.0, 1.0);
    const double de = have_prev_ ? (e - prev_) / dt : 0.0;
    prev_ = e;
    have_prev_ = true;
    lost_ = 0;
    last_side_ = e > 0 ? 1 : -1;
    last_area_ = static_cast<double>(box->area()) / (static_cast<double>(width) * height);
    c.omega = std::clamp(-(g_.kp * e + g_.ki * integral_ + g_.kd * de), -3.0, 3.0);
    c.v = g_.v_max * std::clamp(1.0 - 1.5 * std::abs(e), 0.15, 1.0);
  } else {
    lost_ += dt;
    have_prev_ = false;
    integral_ = 0;
    if (last_area_ > 0.12 && lost_ < g_.coast_s) {
      // A large box that vanished: the target is right ahead, under the camera's view.
      c.v = 0.6 * g_.v_max;
      c.omega = 0;
    } else {
      c.searching = true;
      c.v = 0;
      c.omega = -last_side_ * g_.search_rate;
    }
  }
  c.left = (c.v - c.omega * World::kWheelBase / 2) / World::kWheelRadius;
  c.right = (c.v + c.omega * World::kWheelBase / 2) / World::kWheelRadius;
  return c;
}

WilsonInterval wilson_interval(int k, int n, double z) {
  if (n <= 0) return {0, 0, 1};
  const double p = static_cast<double>(k) / n, z2 = z * z;
  const double denom = 1 + z2 / n;
  const double centre = (p + z2 / (2 * n)) / denom;
  const double half = z * std::sqrt(p * (1 - p) / n + z2 / (4.0 * n * n)) / denom;
  return {p, std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

TrialSetup trial_setup(uint64_t seed, int trial) {
  UnitRng r(seed, 0xA9900000ull + static_cast<uint64_t>(trial));
  TrialSetup s;
  s.scene_seed = r.next() >> 1;
  s.distance = 0.5 + 0.5 * r.uniform();
  s.angle_deg = -40.0 + 80.0 * r.uniform();
  return s;
}

TrialResult run_approach_trial(Tracker& tracker, const ApproachOptions& opt, int trial, const std::string& video) {
  const TrialSetup setup = trial_setup(opt.seed, trial);
  SceneOptions so;
  so.seed = setup.scene_seed;
  so.width = so.height = opt.size;
  so.fps = opt.fps;
  so.camera = CameraMode::kRobot;
  so.duration = opt.time_limit + 1;
  so.target_pushes = false;
  so.occluder = false;
  so.light_events = opt.light_events;
  so.distractors = opt.distractors ? -1 : 0;
  so.clear_approach_field = true;
  const Scene scene = make_scene(so);
  World world(scene);
  world.place_robot(kApproachStart);
  const double a = setup.angle_deg * kPi / 180.0;
  world.place_target(kApproachStart.x + setup.distance * std::cos(a), kApproachStart.y + setup.distance * std::sin(a));
  Renderer renderer(world);
  const int cam = world.robot_camera();
  const int W = renderer.width(), H = renderer.height();

  Sequence seq;
  seq.name = fmt::format("approach_trial_{}", trial);
  seq.format = "sim";
  seq.width = W;
  seq.height = H;
  seq.labeled = true;
  tracker.begin_sequence(seq);
  ApproachController ctl(opt.gains);
  cv::VideoWriter vw;
  long video_frames = 0;
  const int scale = std::max(1, 384 / std::max(W, 1));

  TrialResult res;
  res.trial = trial;
  res.distance = setup.distance;
  res.angle_deg = setup.angle_deg;
  const double dt = 1.0 / opt.fps;
  const int max_frames = static_cast<int>(std::ceil(opt.time_limit * opt.fps));
  bool primed = false;
  cv::Mat bgr, big;
  for (int i = 0; i < max_frames; ++i) {
    StopSignals::throw_if_received();  // Ctrl-C: stop at a frame, the staged outputs removed
    const FrameTruth t = render_frame(renderer, world, cam, bgr);
    const MaybeBox gt = t.visible && t.visible_pixels >= 3 ? t.visible : std::nullopt;
    tracker.set_ground_truth(gt, i);
    MaybeBox box;
    if (!primed && gt) {
      // The tracker is primed on the first frame where the ball is visible (until then the robot
      // searches) and tracks that frame too: the controller only ever sees the tracker's own boxes.
      try {
        tracker.prime(bgr, *gt);
        primed = true;
      } catch (const cv::Exception&) {
        // An OpenCV tracker that cannot start on this box (too small) is primed again on the next frame.
      }
    }
    if (primed) box = tracker.track(bgr).box;
    res.frames_with_box += box.has_value();
    res.frames_with_gt += gt.has_value();
    const WheelCommand cmd = ctl.update(box, W, H, dt);
    world.set_wheel_speeds(cmd.left, cmd.right);
    if (!video.empty()) {
      cv::resize(bgr, big, cv::Size(W * scale, H * scale), 0, 0, cv::INTER_NEAREST);
      if (gt) cv::rectangle(big, cv::Rect(gt->x * scale, gt->y * scale, gt->w * scale, gt->h * scale), {0, 255, 0}, 2);
      if (box)
        cv::rectangle(big, cv::Rect(box->x * scale, box->y * scale, box->w * scale, box->h * scale), {0, 0, 255}, 2);
      cv::putText(
          big,
          fmt::format("{} trial {}  t={:.2f}s {}", tracker.name(), trial, world.time(), cmd.searching ? "search" : ""),
          {4, 14}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {255, 255, 255}, 1);
      cv::putText(big, "GT", {4, 30}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 255, 0}, 1);
      cv::putText(big, "tracker", {30, 30}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 255}, 1);
      if (!vw.isOpened()) {
        vw.open(video, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), opt.fps, big.size());
        if (!vw.isOpened())
          throw DataError("cannot write the video " + video + " — check the folder and codec support");
      }
      vw.write(big);
      ++video_frames;
    }
    world.step_frame();
    ++res.frames;
    if (world.bumped()) {
      res.success = true;
      break;
    }
  }
  res.time = res.success ? world.time() : opt.time_limit;
  // Read back before it counts (a full disk or a file-size limit cut it off, and it was kept, exit 0).
  if (vw.isOpened()) {
    vw.release();
    if (!video_reads_back(video, video_frames))
      throw DataError("cannot write the trial video " + std::filesystem::path(video).filename().string() +
                      " of --out: the file written cannot be read back whole (is the disk "
                      "full, or a file-size limit set?) — free some space, or film fewer trials (--videos)");
  }
  return res;
}

namespace {

std::unique_ptr<Tracker> build(const std::string& name, const ApproachOptions& o) {
  std::string low = name;  // tracker names and their prefixes are not case-sensitive (paths are)
  std::transform(low.begin(), low.end(), low.begin(), [](unsigned char c) { return std::tolower(c); });
  if (low == "pvm:")
    throw UsageError("--tracker " + name + " needs the snapshot's path after '" + name +
                     "' (e.g. pvm:runs/train/final.pvm)");
  if (low.rfind("pvm:", 0) == 0) return std::make_unique<PvmTracker>(name.substr(4), o.settle, 1);
  // A recorded tracker replays boxes recorded on a labeled sequence; a closed-loop trial has none.
  if (low.rfind("recorded:", 0) == 0)
    throw UsageError("--tracker " + name + ": a recorded tracker replays another tracker's boxes on a labeled "
                     "sequence, and an approach trial is a new scene steered live — use a live tracker (gt, csrt, "
                     "kcf, pvm:SNAPSHOT, ...)");
  TrackerOptions to;
  to.seed = o.seed;
  return make_tracker(name, to);
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << text;
  f.close();
  if (!f) throw DataError(fmt::format("{}: cannot be written — check free disk space and permissions", p.string()));
}

}  // namespace

std::vector<TrackerApproach> run_approach(const ApproachOptions& o) {
  if (o.trackers.empty())
    throw UsageError("--tracker needs at least one tracker, e.g. gt,csrt or pvm:runs/x/final.pvm");
  if (o.trials < 1 || o.trials > 100000) throw UsageError(fmt::format("--trials {} is outside 1..100000", o.trials));
  if (o.out.empty())
    throw UsageError("--out is required: the folder for summary.json, summary.csv, trials.csv, videos/");
  if (o.size < 16 || o.size > 1024)
    throw UsageError(fmt::format("--size {} is outside 16..1024 — use 96 (the paper's)", o.size));
  if (o.settle < 0)
    throw UsageError(fmt::format("--settle {}: give the steps per frame, >= 1 (0, or leaving it out, means the spec's)", o.settle));
  if (o.settle > 100000)  // signals are seen between frames: a frame of billions of steps could not be stopped
    throw UsageError(fmt::format("--settle {}: at most 100000 steps per frame (the paper uses 4)", o.settle));
  if (o.videos < 0)
    throw UsageError(fmt::format("--videos {} is negative — give the number of trials to film", o.videos));
  if (!(o.time_limit > 0 && o.time_limit <= 3600))
    throw UsageError(fmt::format("--time-limit {} is outside (0, 3600] (simulated seconds; the paper's is 20)",
                                 o.time_limit));
  std::vector<std::unique_ptr<Tracker>> trackers;
  // Tracker names are not case-sensitive (gt, GT); snapshot paths are.
  auto key = [](const std::string& n) {
    std::string k = n;
    std::transform(k.begin(), k.end(), k.begin(), [](unsigned char c) { return std::tolower(c); });
    return k.rfind("pvm:", 0) == 0 ? "pvm:" + n.substr(4) : k;
  };
  for (size_t a = 0; a < o.trackers.size(); ++a)
    for (size_t b = 0; b < a; ++b)
      if (key(o.trackers[a]) == key(o.trackers[b]))
        throw UsageError("--tracker lists '" + o.trackers[a] + "' twice — its videos and rows would overwrite each "
                         "other; list it once");
  // Video files are named after the trackers: two names that give one file name would overwrite each other.
  for (size_t a = 0; a < o.trackers.size(); ++a)
    for (size_t b = 0; b < a; ++b)
      if (sanitize_file_name(o.trackers[a]) == sanitize_file_name(o.trackers[b]))
        throw UsageError("--tracker '" + o.trackers[b] + "' and '" + o.trackers[a] + "' give one video file name ('" +
                         sanitize_file_name(o.trackers[a]) +
                         "_trial000.mp4') — their videos would overwrite each other; rename one snapshot");
  for (const auto& n : o.trackers) trackers.push_back(build(n, o));
  // A snapshot without any readout finds nothing: every trial would fail (it ran them all, 0 %, exit 0).
  for (size_t k = 0; k < trackers.size(); ++k)
    if (auto* p = dynamic_cast<PvmTracker*>(trackers[k].get()); p && p->has_no_readout())
      throw UsageError("--tracker " + o.trackers[k] + ": its model has no readout (enable_readout is 0 on every "
                       "layer), so it can find no ball — steer with a snapshot of a model with a readout");
  std::error_code ec;
  // Another command's results use the same file names (bench: summary.json, summary.csv).
  if (fs::exists(fs::path(o.out) / "report.html", ec) || fs::is_directory(fs::path(o.out) / "results", ec))
    throw UsageError(fmt::format("--out {} holds the results of `pvm bench` (report.html, results/), whose summary "
                                 "files this would overwrite — choose another --out",
                                 o.out));
  // Written into a staging folder inside --out that replaces the earlier outputs only once every trial
  // has run: an interrupted or failed run leaves the folder as it was (no stale or truncated videos).
  const fs::path final_out = fs::path(o.out);
  const bool out_existed = fs::exists(final_out, ec);
  // Only an earlier approach output (its trials.csv) has its videos/ and summaries replaced; a folder
  // that holds such names of its own is refused.
  if (out_existed && !fs::is_regular_file(final_out / "trials.csv", ec))
    for (const char* name : {"videos", "summary.json", "summary.csv"})
      if (fs::exists(final_out / name, ec))
        throw UsageError(fmt::format("--out {} already holds {}, which is not from an earlier `pvm approach` (it has "
                                     "no trials.csv) — choose a new or empty folder",
                                     o.out, name));
  StagingFolder stage(final_out, ".pvm-approach-partial", "--out", "pvm approach");
  fs::create_directories(stage.path() / "videos", ec);
  if (ec) throw UsageError(fmt::format("--out {}: cannot create its videos folder: {}", o.out, ec.message()));
  ApproachOptions so = o;
  so.out = stage.path().string();

  GlContext gl;
  std::vector<TrackerApproach> all;
  Progress progress("approach", static_cast<long>(o.trials) * static_cast<long>(trackers.size()), o.progress);
  long done = 0;
  for (size_t k = 0; k < trackers.size(); ++k) {
    TrackerApproach ta;
    ta.tracker = o.trackers[k];
    if (auto* p = dynamic_cast<PvmTracker*>(trackers[k].get())) ta.training_steps = p->training_steps();
    for (int t = 0; t < o.trials; ++t) {
      std::string video;
      if (t < o.videos)
        video = (fs::path(so.out) / "videos" / fmt::format("{}_trial{:03d}.mp4", sanitize_file_name(ta.tracker), t))
                    .string();
      ta.trials.push_back(run_approach_trial(*trackers[k], o, t, video));
      ta.successes += ta.trials.back().success;
      progress.update(++done, fmt::format("{} {}/{} reached", ta.tracker, ta.successes, t + 1));
    }
    ta.ci = wilson_interval(ta.successes, o.trials);
    std::vector<double> times;
    for (const auto& r : ta.trials)
      if (r.success) times.push_back(r.time);
    if (!times.empty()) {
      double s = 0;
      for (double x : times) s += x;
      ta.mean_time = s / times.size();
      std::sort(times.begin(), times.end());
      const size_t n = times.size();
      ta.median_time = n % 2 ? times[n / 2] : 0.5 * (times[n / 2 - 1] + times[n / 2]);
    }
    all.push_back(std::move(ta));
  }
  progress.finish();

  // summary.json, summary.csv, trials.csv
  nlohmann::json j = {{"experiment", "approach"},
                      {"created_by", std::string("pvm ") + PVM_VERSION},
                      {"trials", o.trials},
                      {"seed", o.seed},
                      {"size", o.size},
                      {"fps", o.fps},
                      {"time_limit_s", o.time_limit},
                      {"distractors", o.distractors},
                      {"light_events", o.light_events},
                      {"gains",
                       {{"kp", o.gains.kp},
                        {"ki", o.gains.ki},
                        {"kd", o.gains.kd},
                        {"v_max", o.gains.v_max},
                        {"search_rate", o.gains.search_rate}}},
                      {"trackers", nlohmann::json::array()}};
  std::string csv = "tracker,training_steps,trials,successes,success_rate,ci95_lo,ci95_hi,mean_time_s,median_time_s\n";
  std::string tcsv = "tracker,trial,success,time_s,distance_m,angle_deg,frames,frames_with_box,frames_with_gt\n";
  for (size_t k = 0; k < all.size(); ++k) {
    const TrackerApproach& ta = all[k];
    nlohmann::json tj = {{"tracker", ta.tracker},           {"training_steps", ta.training_steps},
                         {"successes", ta.successes},       {"success_rate", ta.ci.rate},
                         {"ci95", {ta.ci.lo, ta.ci.hi}},    {"mean_time_s", nullptr},
                         {"median_time_s", nullptr},        {"trials", nlohmann::json::array()}};
    // A snapshot's steps per frame (--settle or its spec's), its path and state hash: what steered.
    if (const auto* p = dynamic_cast<const PvmTracker*>(trackers[k].get())) {
      tj["settle"] = p->settle_steps();
      std::error_code e;
      const fs::path a = fs::absolute(p->snapshot_path(), e);
      tj["snapshot"] = e ? p->snapshot_path() : a.string();
      tj["state_hash"] = p->snapshot_state_hash();
    }
    // Times of the successful trials: none without a success (0 would read as a time).
    if (ta.successes > 0) {
      tj["mean_time_s"] = ta.mean_time;
      tj["median_time_s"] = ta.median_time;
    }
    for (const auto& r : ta.trials) {
      tj["trials"].push_back({{"trial", r.trial},
                              {"success", r.success},
                              {"time_s", r.time},
                              {"distance_m", r.distance},
                              {"angle_deg", r.angle_deg},
                              {"frames", r.frames},
                              {"frames_with_box", r.frames_with_box},
                              {"frames_with_gt", r.frames_with_gt}});
      tcsv += fmt::format("{},{},{},{:.3f},{:.3f},{:.1f},{},{},{}\n", ta.tracker, r.trial, r.success ? 1 : 0, r.time,
                          r.distance, r.angle_deg, r.frames, r.frames_with_box, r.frames_with_gt);
    }
    j["trackers"].push_back(tj);
    csv += fmt::format("{},{},{},{},{:.4f},{:.4f},{:.4f},{},{}\n", ta.tracker, ta.training_steps, o.trials,
                       ta.successes, ta.ci.rate, ta.ci.lo, ta.ci.hi,
                       ta.successes > 0 ? fmt::format("{:.3f}", ta.mean_time) : "",
                       ta.successes > 0 ? fmt::format("{:.3f}", ta.median_time) : "");
  }
  // Success against training steps (the paper's figure), for the PVM snapshots.
  std::vector<const TrackerApproach*> pvms;
  for (const auto& ta : all)
    if (ta.training_steps >= 0) pvms.push_back(&ta);
  std::sort(pvms.begin(), pvms.end(), [](auto* a, auto* b) { return a->training_steps < b->training_steps; });
  j["success_vs_training_steps"] = nlohmann::json::array();
  for (const auto* p : pvms)
    j["success_vs_training_steps"].push_back({{"training_steps", p->training_steps},
                                              {"tracker", p->tracker},
                                              {"success_rate", p->ci.rate},
                                              {"ci95", {p->ci.lo, p->ci.hi}}});
  write_text(fs::path(so.out) / "summary.json", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  write_text(fs::path(so.out) / "summary.csv", csv);
  write_text(fs::path(so.out) / "trials.csv", tcsv);
  // Publish: the earlier run's outputs out, this run's in.
  std::vector<fs::path> earlier;
  for (const char* name : {"summary.json", "summary.csv", "trials.csv", "videos"})
    if (fs::exists(final_out / name, ec)) earlier.push_back(final_out / name);
  stage.publish(earlier);
  return all;
}

}  // namespace pvm::sim
