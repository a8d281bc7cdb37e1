// `pvm bench`, `pvm track` and `pvm data check`: the tracking side of the command line.
#include "cmd_tracking.h"

#include "pending_file.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "pvm/dataset.h"
#include "pvm/errors.h"
#include "pvm/frames.h"
#include "pvm/json_limits.h"
#include "pvm/pvm_tracker.h"
#include "pvm/scoring.h"
#include "pvm/serve.h"
#include "pvm/spec.h"
#include "pvm/staging_folder.h"
#include "pvm/stop_signals.h"

namespace fs = std::filesystem;

namespace pvm {

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    size_t end = s.find(',', start);
    if (end == std::string::npos) end = s.size();
    std::string item = s.substr(start, end - start);
    const size_t a = item.find_first_not_of(" \t"), b = item.find_last_not_of(" \t");
    item = a == std::string::npos ? std::string() : item.substr(a, b - a + 1);
    if (item.empty())
      throw UsageError("'" + s + "' has an empty entry (two commas in a row, or one at an end) — remove the extra comma");
    out.push_back(item);
    start = end + 1;
  }
  return out;
}

namespace {

// The frame side the trackers see (--protocol pvm, pvm track) and the settle steps per frame.
constexpr int kMinResolution = 8, kMaxResolution = 4096;

void check_resolution_and_settle(int resolution, int settle) {
  if (resolution < kMinResolution || resolution > kMaxResolution)
    throw UsageError(fmt::format("--resolution {} is outside {}..{} — use 96 (the paper's)", resolution,
                                 kMinResolution, kMaxResolution));
  if (settle < 0)
    throw UsageError(fmt::format("--settle {}: give the steps per frame, >= 1 (0, or leaving it out, means the spec's)", settle));
  // Signals are seen between frames: a frame of billions of steps could not be stopped.
  if (settle > 100000)
    throw UsageError(fmt::format("--settle {}: at most 100000 steps per frame (the paper uses 4)", settle));
}

std::unique_ptr<Tracker> build_tracker(const std::string& name, const BenchOptions& o) {
  if (name == "pvm:")
    throw UsageError("--trackers pvm: needs the snapshot's path after 'pvm:' (e.g. pvm:runs/train/final.pvm)");
  if (name.rfind("pvm:", 0) == 0) return std::make_unique<PvmTracker>(name.substr(4), o.settle, o.threads_per_pvm);
  TrackerOptions to;
  to.center_size = o.reference_baselines ? 0.2 : 0.1;
  to.perturb_reference = o.reference_baselines;
  to.seed = o.seed;
  return make_tracker(name, to);
}

// Draws GT (green) and every tracker's box over each frame of a sequence.
void write_annotated_video(const std::string& path, const Sequence& seq, const std::vector<SequenceRun*>& runs,
                           int resolution, bool native) {
  SequenceFrames frames(seq);
  cv::Mat raw, img, big;
  cv::VideoWriter vw;
  const cv::Scalar colors[] = {{0, 0, 255}, {255, 0, 0}, {0, 200, 255}, {255, 0, 255}, {255, 255, 0},
                               {0, 128, 255}, {128, 0, 255}, {200, 200, 200}};
  for (int i = 0; frames.next(raw); ++i) {
    StopSignals::throw_if_received();  // Ctrl-C while the videos are written
    if (native) {
      img = raw.clone();
    } else {
      cv::resize(raw, img, cv::Size(resolution, resolution), 0, 0, cv::INTER_LINEAR);
    }
    const int scale = std::max(1, 384 / std::max(img.cols, 1));
    cv::resize(img, big, cv::Size(img.cols * scale, img.rows * scale), 0, 0, cv::INTER_NEAREST);
    // The first PVM tracker's combined heatmap under the boxes (as in `pvm track --video`).
    for (const SequenceRun* r : runs) {
      const int j = i - r->first_frame;
      if (j < 0 || j >= static_cast<int>(r->heatmaps.size()) || r->heatmaps[j].empty()) continue;
      cv::Mat heat, heat_color;
      cv::resize(r->heatmaps[j], heat, big.size(), 0, 0, cv::INTER_LINEAR);
      cv::applyColorMap(heat, heat_color, cv::COLORMAP_JET);
      cv::addWeighted(big, 0.65, heat_color, 0.35, 0.0, big);
      break;
    }
    auto draw = [&](const MaybeBox& b, const cv::Scalar& c, int thick) {
      if (b) cv::rectangle(big, cv::Rect(b->x * scale, b->y * scale, b->w * scale, b->h * scale), c, thick);
    };
    // A run's frames start at its first_frame (OTB protocol: the priming frame).
    auto frame_of = [&](const SequenceRun* r) -> const FrameResult* {
      const int j = i - r->first_frame;
      return j >= 0 && j < static_cast<int>(r->frames.size()) ? &r->frames[j] : nullptr;
    };
    if (!runs.empty())
      if (const FrameResult* f = frame_of(runs[0])) draw(f->gt, {0, 255, 0}, 3);
    for (size_t k = 0; k < runs.size(); ++k)
      if (const FrameResult* f = frame_of(runs[k])) draw(f->out, colors[k % 8], 1);
    int y = 14;
    cv::putText(big, "GT", {4, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 255, 0}, 1);
    for (size_t k = 0; k < runs.size(); ++k) {
      y += 14;
      cv::putText(big, runs[k]->tracker, {4, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, colors[k % 8], 1);
    }
    if (!vw.isOpened()) {
      vw.open(path, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 20.0, big.size());
      if (!vw.isOpened()) throw DataError("cannot write the video " + path + " — check the folder and codec support");
    }
    vw.write(big);
  }
}

}  // namespace

namespace {

constexpr const char* kBenchOwned[] = {"results",      "videos",           "report.html", "summary.csv",
                                       "summary.json", "per_sequence.csv", "success.png", "precision.png",
                                       "accuracy.png", "training.png"};

// The entries of `out` that a bench run writes (and so replaces).
std::vector<fs::path> bench_owned(const fs::path& out) {
  std::error_code ec;
  std::vector<fs::path> found;
  for (const auto& e : fs::directory_iterator(out, ec)) {
    const std::string n = e.path().filename().string();
    if (std::find(std::begin(kBenchOwned), std::end(kBenchOwned), n) != std::end(kBenchOwned) ||
        (n.rfind("presence_", 0) == 0 && e.path().extension() == ".png"))
      found.push_back(e.path());
  }
  return found;
}

// Whether `out` holds an earlier bench run (its summary.json with the metric definitions): only then
// are its results/ and videos/ folders pvm's to replace.
bool is_bench_output(const fs::path& out) {
  std::ifstream f(out / "summary.json");
  if (!f) return false;
  try {
    const nlohmann::json j = parse_json(std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>()));
    return j.is_object() && j.contains("metric_definitions") && j.contains("protocol");
  } catch (const nlohmann::json::exception&) {
    return false;
  }
}

}  // namespace

int cmd_bench(const BenchOptions& o) {
  StopSignals stop;  // SIGINT / SIGTERM: stop at the next frame, the staged outputs removed (exit 130 / 143)
  const Protocol protocol = o.protocol == "otb" ? Protocol::kOtb : Protocol::kPvm;
  if (o.protocol != "otb" && o.protocol != "pvm")
    throw UsageError("--protocol must be 'pvm' (the paper's, §6) or 'otb' (OTB one-pass evaluation)");
  const std::vector<std::string> names = split_list(o.trackers);
  if (names.empty()) throw UsageError("--trackers needs at least one tracker, e.g. csrt,kcf,null,center");
  check_resolution_and_settle(protocol == Protocol::kPvm ? o.resolution : kMinResolution, o.settle);
  if (o.jobs < 1) throw UsageError(fmt::format("--jobs {}: give the number of trackers to run at once, >= 1", o.jobs));
  {
    std::set<std::string> seen;
    for (const auto& n : names) {
      std::string low = n;
      std::transform(low.begin(), low.end(), low.begin(), [](unsigned char ch) { return std::tolower(ch); });
      if (!seen.insert(low).second)
        throw UsageError("--trackers lists '" + n + "' twice — its results would overwrite each other; list it once");
    }
  }
  {
    // Another command's results use the same file names (approach: summary.json, summary.csv).
    std::error_code ec;
    if (fs::exists(fs::path(o.out_dir) / "trials.csv", ec))
      throw UsageError("--out " + o.out_dir + " holds the results of `pvm approach` (trials.csv), whose summary "
                       "files this would overwrite — choose another --out");
  }
  std::vector<Sequence> seqs;
  for (const auto& p : o.data)
    for (auto& s : load_sequences(p)) {
      if (!s.labeled) throw DataError(s.path + ": has no labels — `pvm bench` needs labeled sequences");
      seqs.push_back(std::move(s));
    }
  if (seqs.empty()) throw UsageError("--data holds no sequence");
  // Each sequence's results go to a file named after it: two of one name would overwrite each other.
  std::map<std::string, const Sequence*> by_file;
  for (const Sequence& q : seqs) {
    const std::string file = sanitize_file_name(q.name);
    auto [it, fresh] = by_file.emplace(file, &q);
    if (fresh) continue;
    if (it->second->name == q.name)
      throw UsageError("two sequences are both named '" + q.name + "' (" + it->second->path + " and " + q.path +
                       ") — their results would overwrite each other; give each --data once, or rename one");
    throw UsageError("the sequences '" + it->second->name + "' (" + it->second->path + ") and '" + q.name + "' (" +
                     q.path + ") both give the result file name '" + file +
                     ".txt' (characters other than letters, digits, '.', '_' and '-' become '_') — rename one");
  }
  std::error_code ec;
  // Results inside a data folder would be read as data by the next run over it (the annotated videos and
  // the plots are frame sources).
  {
    const fs::path out = fs::weakly_canonical(o.out_dir, ec);
    for (const auto& p : o.data) {
      std::error_code e;
      if (!fs::is_directory(p, e)) continue;
      const fs::path d = fs::weakly_canonical(p, e);
      if (e || d.empty()) continue;
      auto di = d.begin(), oi = out.begin();
      for (; di != d.end() && oi != out.end() && *di == *oi; ++di, ++oi) {
      }
      if (di == d.end())
        throw UsageError("--out " + o.out_dir + " is inside the data folder " + p +
                         ": its videos and plots would be read as sequences by the next run over that folder — "
                         "choose an --out outside it");
    }
  }
  // Build every tracker first, so that a bad name or snapshot fails before any work.
  std::vector<std::unique_ptr<Tracker>> trackers;
  for (const auto& n : names) trackers.push_back(build_tracker(n, o));
  {
    // Reports and result folders are named after the trackers' names: two snapshots called alike
    // (a/final.pvm and b/x/final.pvm) would share them.
    std::map<std::string, size_t> by_name;
    for (size_t k = 0; k < trackers.size(); ++k) {
      std::string low = sanitize_file_name(trackers[k]->name());
      std::transform(low.begin(), low.end(), low.begin(), [](unsigned char ch) { return std::tolower(ch); });
      auto [it, fresh] = by_name.emplace(low, k);
      if (!fresh)
        throw UsageError("--trackers '" + names[it->second] + "' and '" + names[k] + "' are both named '" +
                         trackers[k]->name() +
                         "' in the report — their results would overwrite each other; give the snapshots file names "
                         "that differ (e.g. copy one to another name)");
    }
  }
  for (size_t k = 0; k < trackers.size(); ++k) {
    auto* p = dynamic_cast<PvmTracker*>(trackers[k].get());
    if (p && p->has_no_readout())
      std::fprintf(stderr,
                   "pvm bench: warning: %s has no readout (enable_readout is 0 on every layer), so it will find "
                   "nothing — benchmark a model with a readout\n",
                   names[k].c_str());
    else if (p && p->readout_untrained())
      std::fprintf(stderr,
                   "pvm bench: warning: %s was never trained with --supervised — its readout is untrained, so it "
                   "will find nothing (train it with `pvm train --supervised`, or prime it with --prime)\n",
                   names[k].c_str());
  }
  // Everything is written into a staging folder inside --out, which replaces the earlier outputs only
  // once the whole run has succeeded: a run never leaves stale or half-written results beside new ones.
  const fs::path out_final = o.out_dir;
  const bool out_existed = fs::exists(out_final, ec);
  // A folder that is not an earlier bench output (a home folder with its own videos/) keeps what it has:
  // nothing of it is replaced, so names bench would write are refused.
  if (out_existed && !is_bench_output(out_final)) {
    const std::vector<fs::path> clash = bench_owned(out_final);
    if (!clash.empty())
      throw UsageError("--out " + o.out_dir + " already holds " + clash.front().filename().string() +
                       ", which is not from an earlier `pvm bench` (that folder's summary.json would say so) — "
                       "choose a new or empty folder, or one an earlier pvm bench wrote");
  }
  StagingFolder stage(out_final, ".pvm-bench-partial", "--out", "pvm bench");
  BenchOptions so = o;
  so.out_dir = stage.path().string();
  // And every output folder, so that one blocked by a file fails before any work too.
  auto make_dir = [&](const fs::path& d) {
    fs::create_directories(d, ec);
    if (ec || !fs::is_directory(d))
      throw UsageError("cannot create the output folder '" + d.string() + "'" + (ec ? ": " + ec.message() : "") +
                       " — remove what is in the way or choose another --out");
  };
  for (const auto& tr : trackers) make_dir(fs::path(so.out_dir) / "results" / sanitize_file_name(tr->name()));
  if (o.videos) make_dir(fs::path(so.out_dir) / "videos");

  std::vector<TrackerReport> reports(trackers.size());
  std::atomic<size_t> next{0};
  std::mutex print_mu;
  std::exception_ptr error;
  auto worker = [&] {
    for (;;) {
      const size_t k = next++;
      if (k >= trackers.size()) return;
      try {
        Tracker& tr = *trackers[k];
        TrackerReport& rep = reports[k];
        rep.tracker = tr.name();
        if (auto* p = dynamic_cast<PvmTracker*>(&tr)) rep.training_steps = p->training_steps();
        const fs::path dir = fs::path(so.out_dir) / "results" / sanitize_file_name(rep.tracker);
        fs::create_directories(dir);
        for (const Sequence& seq : seqs) {
          SequenceRun run = run_sequence(tr, seq, protocol, o.resolution, o.videos);
          run.tracker = rep.tracker;
          write_sequence_result((dir / (sanitize_file_name(seq.name) + ".txt")).string(), run);
          rep.per_sequence.push_back(score_runs({run}, protocol));
          rep.runs.push_back(std::move(run));
          std::lock_guard<std::mutex> lk(print_mu);
          std::printf("  %-24s %-20s AUC %.3f\n", rep.tracker.c_str(), seq.name.c_str(), rep.per_sequence.back().auc);
          std::fflush(stdout);
        }
        rep.total = score_runs(rep.runs, protocol);
      } catch (...) {
        std::lock_guard<std::mutex> lk(print_mu);
        if (!error) error = std::current_exception();
        next = trackers.size();
      }
    }
  };
  const int jobs = std::max(1, std::min<int>(o.jobs, static_cast<int>(trackers.size())));
  std::printf("pvm bench: %zu tracker(s) on %zu sequence(s), protocol %s, %d job(s)\n", trackers.size(), seqs.size(),
              o.protocol.c_str(), jobs);
  std::vector<std::thread> pool;
  for (int j = 1; j < jobs; ++j) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);

  write_report(so.out_dir, reports, protocol, protocol == Protocol::kPvm ? o.resolution : 96);
  {
    // What was benchmarked, so that the results can be traced and redone: the build, the data, the
    // options, and each snapshot by path and state hash (tracker names drop the folders).
    const fs::path sp = fs::path(so.out_dir) / "summary.json";
    std::ifstream in(sp);
    nlohmann::json j = nlohmann::json::parse(in);
    in.close();
    nlohmann::json run = {{"code_version", std::string(PVM_VERSION) + " (" + git_version() + ")"},
                          {"protocol", o.protocol},
                          {"resolution", o.resolution},
                          {"seed", o.seed},
                          {"reference_baselines", o.reference_baselines},
                          {"data", nlohmann::json::array()},
                          {"snapshots", nlohmann::json::array()}};
    for (const std::string& d : o.data) {
      std::error_code e;
      const fs::path a = fs::absolute(d, e);
      run["data"].push_back(e ? d : a.string());
    }
    for (const auto& tr : trackers)
      if (const auto* p = dynamic_cast<const PvmTracker*>(tr.get())) {
        std::error_code e;
        const fs::path a = fs::absolute(p->snapshot_path(), e);
        run["snapshots"].push_back({{"tracker", p->name()},
                                    {"path", e ? p->snapshot_path() : a.string()},
                                    {"state_hash", p->snapshot_state_hash()},
                                    {"training_steps", p->training_steps()},
                                    {"settle", p->settle_steps()}});
      }
    j["run"] = run;
    std::ofstream out(sp, std::ios::trunc);
    out << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
    if (!out) throw UsageError("cannot write " + sp.string() + " — check the folder and its free space");
  }
  if (o.videos) {
    const fs::path vdir = fs::path(so.out_dir) / "videos";
    fs::create_directories(vdir);
    for (size_t s = 0; s < seqs.size(); ++s) {
      StopSignals::throw_if_received();
      std::vector<SequenceRun*> runs;
      for (auto& r : reports) runs.push_back(&r.runs[s]);
      write_annotated_video((vdir / (sanitize_file_name(seqs[s].name) + ".mp4")).string(), seqs[s], runs, o.resolution,
                            protocol == Protocol::kOtb);
    }
  }
  std::printf("\n%-28s %8s %8s %8s %8s %9s\n", "tracker", "AUC", "P@20", "A@1", "presence", "ms/frame");
  for (const auto& r : reports)
    std::printf("%-28s %8.3f %8.3f %8.3f %8.1f %9.2f\n", r.tracker.c_str(), r.total.auc, r.total.precision_at_20,
                r.total.accuracy_at_1, r.total.presence_score, 1000 * r.total.mean_seconds_per_frame);
  // A signal while the report or the videos were written: the earlier outputs stay as they were.
  StopSignals::throw_if_received();
  stage.publish(bench_owned(out_final));
  std::printf("\nreport: %s\n", (out_final / "report.html").c_str());
  return 0;
}

namespace {

// The outputs' folders are made, as `pvm render` makes its own, once the inputs have opened (a bad
// snapshot or video left them behind).
static void make_output_folders(const TrackOptions& o) {
  for (const auto& [opt, path] : {std::pair<const char*, std::string>{"--out", o.out_csv}, {"--video", o.out_video}}) {
    const fs::path p(path);
    if (path.empty() || !p.has_parent_path()) continue;
    std::error_code ec;
    fs::create_directories(p.parent_path(), ec);
    if (ec || !fs::is_directory(p.parent_path()))
      throw UsageError(std::string(opt) + " " + path + ": cannot create its folder " + p.parent_path().string() +
                       (ec ? ": " + ec.message() : "") + " — choose another path");
  }
}

// The tracking loop; `hook` (the dashboard's Controller, for `--dashboard`) sees each frame's
// boundary and the frame as the network got it.
int track_loop(const TrackOptions& o, PvmTracker& tracker, TrainHook* hook) {
  auto source = open_frame_source(o.data);
  make_output_folders(o);
  const Network& net = tracker.network();
  const int in_side = net.topology().input_size;
  cv::Mat seen;
  // Written whole or not at all (pending_file.h); SIGINT/SIGTERM (a camera runs until stopped) end the
  // loop at a frame boundary, and what was tracked is kept.
  StopSignals stop;
  PendingFile csv_file(o.out_csv), video_file(o.out_video);
  std::ofstream csv;
  if (!o.out_csv.empty()) {
    csv.open(csv_file.path());
    if (!csv) throw UsageError("cannot write " + o.out_csv + " — choose a writable --out");
    csv << "frame,x,y,w,h,score\n";
  }
  cv::VideoWriter vw;
  cv::Size video_size;
  cv::Mat raw, img;
  int64_t i = 0, found = 0, video_frames = 0;
  bool finished = false;
  for (; stop.signal() == 0 && source->read(raw) && (o.max_frames <= 0 || i < o.max_frames); ++i) {
    if (hook && !hook->at_boundary(net.steps_done())) {
      finished = true;
      break;
    }
    cv::resize(raw, img, cv::Size(o.resolution, o.resolution), 0, 0, cv::INTER_LINEAR);
    TrackResult r = tracker.track(img);
    if (hook) {
      // What the network saw, at its input size (the tracker's own resize).
      cv::Mat src = img;
      if (net.topology().input_channels == 1 && img.channels() == 3) cv::cvtColor(img, src, cv::COLOR_BGR2GRAY);
      if (net.topology().input_channels == 3 && img.channels() == 1) cv::cvtColor(img, src, cv::COLOR_GRAY2BGR);
      cv::resize(src, seen, cv::Size(in_side, in_side), 0, 0, cv::INTER_LINEAR);
      if (!seen.isContinuous()) seen = seen.clone();
      hook->after_step(seen.data);
    }
    MaybeBox native;
    if (r.box) {
      ++found;
      const double fx = static_cast<double>(raw.cols) / o.resolution, fy = static_cast<double>(raw.rows) / o.resolution;
      native = Box{static_cast<int>(r.box->x * fx), static_cast<int>(r.box->y * fy), static_cast<int>(r.box->w * fx),
                   static_cast<int>(r.box->h * fy)};
    }
    if (csv.is_open()) {
      if (native) {
        csv << i << "," << native->x << "," << native->y << "," << native->w << "," << native->h << ","
            << fmt::format("{:.4f}", r.score) << "\n";
      } else {
        csv << i << ",,,,," << fmt::format("{:.4f}", r.score) << "\n";
      }
    }
    if (!o.out_video.empty()) {
      cv::Mat heat, heat_color, overlay;
      cv::resize(tracker.last_heatmap(), heat, raw.size(), 0, 0, cv::INTER_LINEAR);
      cv::applyColorMap(heat, heat_color, cv::COLORMAP_JET);
      cv::Mat base = raw.channels() == 3 ? raw : cv::Mat();
      if (base.empty()) cv::cvtColor(raw, base, cv::COLOR_GRAY2BGR);
      cv::addWeighted(base, 0.65, heat_color, 0.35, 0.0, overlay);
      if (native) cv::rectangle(overlay, cv::Rect(native->x, native->y, native->w, native->h), {0, 255, 0}, 2);
      if (!vw.isOpened()) {
        const bool avi = fs::path(o.out_video).extension() == ".avi";
        vw.open(video_file.path(),
                avi ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G') : cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 20.0,
                overlay.size());
        if (!vw.isOpened())
          throw UsageError(fmt::format("cannot write the video {}: the encoder refused {}x{} frames at that path — "
                                       "check that the folder is writable (frames under 2x2 pixels cannot be "
                                       "encoded)",
                                       o.out_video, overlay.cols, overlay.rows));
        video_size = overlay.size();
      }
      // One size for the whole video (a frame of another size would be dropped by the writer): the
      // boxes file keeps every frame's own coordinates.
      if (overlay.size() != video_size) cv::resize(overlay, overlay, video_size, 0, 0, cv::INTER_AREA);
      vw.write(overlay);
      ++video_frames;
    }
  }
  if (hook) hook->on_end(net.steps_done(), "", finished);
  if (i == 0 && !finished) throw DataError(o.data + ": yielded no frame");
  // Both outputs checked before either replaces its target (a video cut short once failed after the
  // boxes had already replaced the earlier file).
  if (csv.is_open()) {
    csv.close();
    if (!csv) throw UsageError("cannot write " + o.out_csv + " — check the free space");
  }
  if (vw.isOpened()) {
    vw.release();
    video_file.check_video(static_cast<long>(video_frames));
  }
  if (!o.out_csv.empty()) csv_file.commit();
  if (!o.out_video.empty() && video_frames > 0) video_file.commit();
  std::printf("pvm track: %lld frames, target found in %lld; %s%s\n", static_cast<long long>(i),
              static_cast<long long>(found), o.out_csv.empty() ? "" : ("boxes: " + o.out_csv + " ").c_str(),
              o.out_video.empty() ? "" : ("video: " + o.out_video).c_str());
  if (const int sig = stop.signal()) {
    std::printf("pvm track: stopped by signal %d after %lld frames\n", sig, static_cast<long long>(i));
    return 128 + sig;
  }
  return 0;
}

}  // namespace

// An output that is one of the inputs (the video, the snapshot) would be overwritten by it.
static void check_not_an_input(const std::string& out, const std::string& option,
                               std::initializer_list<std::string> inputs) {
  std::error_code ec;
  if (out.empty() || !fs::exists(out, ec)) return;
  for (const auto& in : inputs)
    if (!in.empty() && fs::exists(in, ec) && fs::equivalent(out, in, ec))
      throw UsageError(option + " " + out + " is one of the inputs — choose another file for the output");
}

// The name the datasets give a video's or an image folder's label file (docs/datasets.md): boxes written
// there would be read as the data's labels, which track's columns (a score) are not, and pvm data
// check, bench and --supervised then fail on that data.
static void check_not_a_label_file(const TrackOptions& o) {
  if (o.out_csv.empty()) return;
  std::error_code ec;
  const fs::path out = fs::weakly_canonical(o.out_csv, ec);
  if (ec) return;
  for (const std::string& n : label_files_for(o.data))
    if (out == fs::path(n))
      throw UsageError("--out " + o.out_csv + " is where the labels of " + o.data +
                       " go (docs/datasets.md), so pvm data check, bench and --supervised would read the boxes as its "
                       "labels — choose another name, e.g. " + (fs::path(n).stem().string() + ".track.csv"));
}

static void check_track_options(const TrackOptions& o) {
  check_not_a_label_file(o);
  if (!o.out_csv.empty() && !o.out_video.empty()) {
    std::error_code ec;
    const bool same = fs::weakly_canonical(o.out_csv, ec) == fs::weakly_canonical(o.out_video, ec) ||
                      (fs::exists(o.out_csv, ec) && fs::equivalent(o.out_csv, o.out_video, ec));
    if (same) throw UsageError("--out and --video name the same file " + o.out_video + " — give each its own");
  }
  check_not_an_input(o.out_csv, "--out", {o.data, o.snapshot});
  check_not_an_input(o.out_video, "--video", {o.data, o.snapshot});
  if (!o.out_video.empty()) {
    const fs::path v(o.out_video);
    std::error_code ec;
    const bool special = fs::exists(v, ec) && !fs::is_regular_file(v, ec);  // /dev/stdout, a FIFO
    if (!special && v.extension() != ".mp4" && v.extension() != ".avi")
      throw UsageError("--video " + o.out_video + ": give a video file name ending in .mp4 (or .avi)");
  }
  check_resolution_and_settle(o.resolution, o.settle);
  if (o.max_frames < 0)
    throw UsageError("--max-frames " + std::to_string(o.max_frames) +
                     ": give a number of frames >= 1 (0, or leaving it out, means all)");
}

// As pvm bench warns: a readout never taught finds "the target" in every frame, at one place.
static void warn_if_readout_untrained(const PvmTracker& tracker, const std::string& snapshot) {
  if (tracker.has_no_readout())
    std::fprintf(stderr,
                 "pvm track: warning: %s has no readout (enable_readout is 0 on every layer), so its boxes mean "
                 "nothing — track with a model that has one\n",
                 snapshot.c_str());
  else if (tracker.readout_untrained())
    std::fprintf(stderr,
                 "pvm track: warning: %s was never trained with --supervised — its readout is untrained, so its "
                 "boxes mean nothing (train it with `pvm train --supervised`, or prime it with --prime)\n",
                 snapshot.c_str());
}

int cmd_track(const TrackOptions& o) {
  check_track_options(o);
  PvmTracker tracker(o.snapshot, o.settle, o.threads);
  warn_if_readout_untrained(tracker, o.snapshot);
  return track_loop(o, tracker, nullptr);
}

// `pvm track --dashboard/--console`: the same loop with the run control in front (learning and input
// commands are refused: the tracker's network is frozen and its frames come from the video).
int cmd_track_served(const TrackOptions& o, ServeOptions so) {
  check_track_options(o);
  const bool generated = prepare_serve_options(so);
  PvmTracker tracker(o.snapshot, o.settle, o.threads);
  warn_if_readout_untrained(tracker, o.snapshot);
  Controller ctl;
  ctl.set_tracking(true);
  std::unique_ptr<ConsoleServer> console;
  std::unique_ptr<DashboardServer> dashboard;
  if (so.console_port >= 0) {
    console = std::make_unique<ConsoleServer>(ctl, so.listen, so.console_port, so.token);
    std::printf("console: nc %s %d%s\n", so.listen.c_str(), console->port(),
                so.token.empty() ? "" : "  (first line: token TOKEN)");
  }
  if (so.dashboard_port >= 0) {
    dashboard = std::make_unique<DashboardServer>(ctl, so.listen, so.dashboard_port, so.token);
    std::printf("dashboard: http://%s:%d/%s\n", so.listen.c_str(), dashboard->port(),
                so.token.empty() ? "" : ("?token=" + so.token).c_str());
  }
  if (!so.token.empty())
    std::printf("token: %s%s\n", so.token.c_str(), generated ? " (generated: --listen is not a local address)" : "");
  std::fflush(stdout);
  TrainSession session;
  // The controller only reads this network in tracking mode (learning commands are refused).
  session.net = const_cast<Network*>(&tracker.network());
  session.first_step = tracker.network().steps_done();
  session.last_step = o.max_frames > 0 ? session.first_step + o.max_frames * tracker.settle_steps() : 0;
  session.data_description = o.data;
  session.steps_per_boundary = tracker.settle_steps();
  // A paused run waits in the controller: SIGINT / SIGTERM (caught by track_loop) must end the wait.
  session.stop_requested = [] { return StopSignals::received() != 0; };
  ctl.on_start(session);
  const int rc = track_loop(o, tracker, &ctl);
  if (console) console->stop();
  if (dashboard) dashboard->stop();
  return rc;
}

int cmd_data_check(const std::vector<std::string>& paths) {
  int errors = 0, warnings = 0;
  for (const auto& p : paths) {
    for (const DataIssue& d : check_sequences(p)) {
      if (d.line > 0) {
        std::printf("%s:%d: %s: %s\n", d.file.c_str(), d.line, d.error ? "error" : "warning", d.message.c_str());
      } else {
        std::printf("%s: %s: %s\n", d.file.c_str(), d.error ? "error" : "warning", d.message.c_str());
      }
      (d.error ? errors : warnings)++;
    }
  }
  if (errors == 0) {
    size_t n = 0, frames = 0, labeled = 0;
    for (const auto& p : paths)
      for (const auto& s : load_sequences(p)) {
        ++n;
        frames += s.frame_count;
        labeled += s.labeled ? 1 : 0;
      }
    std::printf("ok: %zu sequence(s), %zu frames, %zu labeled; %d warning(s)\n", n, frames, labeled, warnings);
    return 0;
  }
  std::printf("%d error(s), %d warning(s)\n", errors, warnings);
  return 1;
}

}  // namespace pvm
