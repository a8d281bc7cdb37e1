// `pvm render`: the dashboard's panels (serve_panels.h) for every frame of a video, as an MP4 and
// optional PNG stills — for papers and headless machines.
#include <fmt/format.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <set>

#include "commands.h"
#include "pending_file.h"
#include "pvm/errors.h"
#include "pvm/stop_signals.h"
#include "pvm/frames.h"
#include "pvm/network_snapshot.h"
#include "pvm/serve_panels.h"
#include "pvm/staging_folder.h"

namespace fs = std::filesystem;

namespace pvm {

namespace {

struct RenderOptions {
  std::string snapshot, data, out;
  int settle = 0;
  int png_every = 0;
  int64_t max_frames = 0;
  int threads = 1;
  double fps = 20.0;
};

// A still of the video whose stem is `stem`, as render names them: STEM_<frame>.png, the frame in six
// digits or more ({:06d}).
fs::path still_path(const fs::path& dir, const std::string& stem, int64_t frame) {
  return dir / fmt::format("{}_{:06d}.png", stem, frame);
}
bool is_still_name(const std::string& name, const std::string& stem) {
  if (name.size() < stem.size() + 11 || name.compare(0, stem.size(), stem) != 0 || name[stem.size()] != '_' ||
      name.compare(name.size() - 4, 4, ".png") != 0)
    return false;
  const std::string frame = name.substr(stem.size() + 1, name.size() - stem.size() - 5);
  return frame.find_first_not_of("0123456789") == std::string::npos && (frame.size() == 6 || frame[0] != '0');
}

// Once an interrupted render's video and stills are in place under their `.partial` names: the `.partial`
// stills of an earlier interrupted render to the same name are removed, so that those beside the partial
// video are this run's. Only plain files named exactly as render names the stills of `stem`, never an
// input. (A complete render removes nothing: files named like its stills may be the user's, e.g. frames
// extracted as clip_%06d.png.)
void remove_earlier_stills(const fs::path& dir, const std::string& stem, const std::set<std::string>& this_run,
                           const RenderOptions& o) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir.empty() ? fs::path(".") : dir, ec)) {
    const std::string name = e.path().filename().string();
    if (!is_still_name(name, stem) || this_run.count(name) || !fs::is_regular_file(fs::symlink_status(e.path(), ec)))
      continue;
    if (fs::equivalent(e.path(), o.data, ec) || fs::equivalent(e.path(), o.snapshot, ec)) continue;
    fs::remove(e.path(), ec);
    if (ec)
      std::fprintf(stderr, "pvm render: could not remove %s of an earlier render: %s — remove it by hand\n",
                   e.path().c_str(), ec.message().c_str());
  }
}

int cmd_render(const RenderOptions& o) {
  if (o.settle < 0) throw UsageError("--settle must be >= 1 (or leave it out for the spec's settle_steps)");
  // Signals are seen between frames: a frame of billions of steps could not be stopped.
  if (o.settle > 100000) throw UsageError(fmt::format("--settle {}: at most 100000 steps per frame (the paper uses 4)", o.settle));
  if (o.png_every < 0) throw UsageError("--png-every must be a positive frame interval (0 = no stills)");
  if (!(o.fps >= 1 && o.fps <= 240)) throw UsageError("--fps must be in [1, 240] frames per second");
  if (o.threads < 0)
    throw UsageError("--threads " + std::to_string(o.threads) + ": give a number of worker threads >= 1");
  if (o.max_frames < 0)
    throw UsageError("--max-frames " + std::to_string(o.max_frames) +
                     ": give a number of frames >= 1 (0, or leaving it out, means all)");
  const fs::path out(o.out);
  // Where an interrupted render keeps what it rendered (never at --out: an earlier complete video there
  // stays), and the stem of its stills.
  const std::string stem = out.stem().string(), partial_stem = stem + ".partial";
  const fs::path partial = out.parent_path() / (partial_stem + out.extension().string());
  {
    std::error_code ec;
    for (const std::string& in : {o.data, o.snapshot}) {
      if (fs::exists(o.out, ec) && fs::exists(in, ec) && fs::equivalent(o.out, in, ec))
        throw UsageError("--out " + o.out + " is one of the inputs — choose another file for the video");
      if (fs::exists(partial, ec) && fs::exists(in, ec) && fs::equivalent(partial, in, ec))
        throw UsageError("--out " + o.out + ": an interrupted render keeps its frames in " + partial.string() +
                         ", which is one of the inputs — choose another file for the video");
    }
  }
  if (out.extension() != ".mp4" && out.extension() != ".avi")
    throw UsageError("--out " + o.out + ": give a video file name ending in .mp4 (or .avi)");
  // Refused before any rendering (they failed only once the video was to be written or put in place):
  // a symbolic link to nothing, and a name too long for the temporary names beside it. The stills'
  // are the longest: STEM_<frame>.partial.PID.N.png, "_" and a frame of up to 7 digits more.
  check_output_name(out, "--out", o.out, PendingFile::kTempNameAdded + (o.png_every > 0 ? 8 : 0),
                    o.png_every > 0 ? "render writes the video and its stills beside it first"
                                    : "render writes the video beside it first");
  // A symbolic link to a video is written through (the link stays), staged beside the file it names:
  // written in place, an interrupted or failed render had cut that video short.
  std::string target = o.out;
  {
    std::error_code ec;
    if (fs::is_symlink(fs::symlink_status(out, ec)) && fs::is_regular_file(fs::status(out, ec))) {
      const fs::path real = fs::canonical(out, ec);
      if (!ec) target = real.string();
    }
  }
  // The video and the stills go beside each other; inside a folder of input frames they would be read as
  // frames by the next run, and stills named like the frames replaced them.
  {
    std::error_code ec;
    if (fs::is_directory(o.data, ec)) {
      const fs::path d = fs::weakly_canonical(o.data, ec);
      const fs::path where = fs::weakly_canonical(fs::absolute(out, ec).parent_path(), ec);
      auto jt = where.begin();
      bool inside = true;
      for (auto it = d.begin(); it != d.end() && inside; ++it, ++jt)
        inside = !it->empty() ? (jt != where.end() && *it == *jt) : true;
      if (inside)
        throw UsageError("--out " + o.out + " is inside the --data folder " + o.data +
                         " — its video and stills would be read as frames; write them elsewhere");
    }
  }
  LoadedNetwork ln = load_network(o.snapshot, o.threads);
  Network& net = *ln.net;
  // As the tracker (§3.5): learning off, forward passes, features and the recurrent state go on.
  net.learning().frozen = true;
  const ModelSpec& spec = net.spec();
  const Topology& topo = net.topology();
  const int settle = o.settle > 0 ? o.settle : spec.settle_steps;
  const int side = topo.input_size, ch = topo.input_channels;
  auto src = open_frame_source(o.data);
  // The output's folder is made once the inputs have opened (a bad snapshot or video left it behind).
  // A failure to write is a DataError (exit 1; 2 is for bad options), as synth's.
  if (out.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(out.parent_path(), ec);
    if (ec || !fs::is_directory(out.parent_path(), ec))
      throw DataError("cannot write the video " + o.out + ": cannot create its folder " + out.parent_path().string() +
                      (ec ? ": " + ec.message() : "") + " — choose another --out");
  }
  // The video and the stills whole or not at all (pending_file.h); SIGINT/SIGTERM end the loop at a frame
  // boundary, and what was rendered is kept beside --out, as `partial`.
  PendingFile video_file(target);
  PendingFiles still_files;
  StopSignals stop;
  cv::VideoWriter vw;
  cv::Mat raw, conv, input;
  std::vector<std::vector<float>> prev;
  const int64_t trained = net.steps_done();
  int64_t i = 0, stills = 0;
  for (; stop.signal() == 0 && (o.max_frames <= 0 || i < o.max_frames) && src->read(raw); ++i) {
    if (ch == 1 && raw.channels() == 3)
      cv::cvtColor(raw, conv, cv::COLOR_BGR2GRAY);
    else if (ch == 3 && raw.channels() == 1)
      cv::cvtColor(raw, conv, cv::COLOR_GRAY2BGR);
    else
      conv = raw;
    // Training preprocessing (§3.4): a square squash with cubic interpolation.
    cv::resize(conv, input, cv::Size(side, side), 0, 0, cv::INTER_CUBIC);
    if (!input.isContinuous()) input = input.clone();
    for (int s = 0; s < settle; ++s) {
      if (s == settle - 1) copy_predictions(net, prev);
      net.step(input.data);
    }
    Capture cap = capture_network(net, input.data, &prev);
    cap.info = {spec.name, fmt::format("trained {} steps", trained), fmt::format("frame {}", i),
                fmt::format("settle {}", settle), "learning frozen"};
    cv::Mat m = render_panels(topo, spec, cap);
    if (!vw.isOpened()) {
      const int fourcc = out.extension() == ".avi" ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G')
                                                   : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
      vw.open(video_file.path(), fourcc, o.fps, m.size());
      if (!vw.isOpened())
        throw DataError("cannot write the video " + o.out + ": it cannot be created in " +
                        (out.has_parent_path() ? out.parent_path().string() : std::string("the current folder")) +
                        " — check that the folder is writable, or choose another --out");
    }
    vw.write(m);
    if (o.png_every > 0 && i % o.png_every == 0) {
      const fs::path png = still_path(out.parent_path(), stem, i);
      std::error_code ec;
      for (const fs::path& p : {png, still_path(out.parent_path(), partial_stem, i)})
        if (fs::exists(p, ec) && (fs::equivalent(p, o.data, ec) || fs::equivalent(p, o.snapshot, ec)))
          throw UsageError("the still " + p.string() + " would replace an input — choose another --out name");
      if (!cv::imwrite(still_files.add(png.string()), m))
        throw DataError("cannot write the still " + png.string() + " — check the folder and its free space");
      ++stills;
    }
  }
  const int sig = stop.signal();
  if (i == 0) {
    StopSignals::throw_if_received("before the first frame; nothing was written");
    throw DataError(o.data + ": yielded no frame");
  }
  vw.release();
  if (sig != 0) {
    // Interrupted: the frames rendered so far go beside --out, under the partial names, replacing those
    // of an earlier interrupted render; --out and the stills of a complete render stay as they were.
    video_file.commit_video_as(static_cast<long>(i), partial.string());
    std::set<std::string> partial_names;
    still_files.commit_as([&](const std::string& t) {
      const std::string name = partial_stem + fs::path(t).filename().string().substr(stem.size());  // _<frame>.png
      partial_names.insert(name);
      return (out.parent_path() / name).string();
    });
    remove_earlier_stills(out.parent_path(), partial_stem, partial_names, o);
    std::error_code ec;
    std::printf(
        "pvm render: stopped by %s after %lld frames: %s%s%s\n", sig == SIGTERM ? "SIGTERM" : "SIGINT",
        static_cast<long long>(i),
        video_file.direct() ? fmt::format("they were written to {} as they came", o.out).c_str()
                            : fmt::format("they are in {}", partial.string()).c_str(),
        stills ? fmt::format(", with {} PNG stills beside it ({}_<frame>.png)", stills, partial_stem).c_str() : "",
        !video_file.direct() && fs::exists(out, ec) ? fmt::format("; {} is as it was", o.out).c_str() : "");
    return 128 + sig;
  }
  video_file.commit_video(static_cast<long>(i));
  still_files.commit();
  std::printf("pvm render: %lld frames (%d settle steps each) -> %s%s\n", static_cast<long long>(i), settle,
              o.out.c_str(), stills ? fmt::format(", {} PNG stills beside it", stills).c_str() : "");
  // A signal while the complete render was put in place: it is in place, and the stop is reported as one.
  if (const int late = stop.signal()) {
    std::printf("pvm render: %s arrived as the complete render was put in place; %s is complete\n",
                late == SIGTERM ? "SIGTERM" : "SIGINT", o.out.c_str());
    return 128 + late;
  }
  return 0;
}

}  // namespace

void add_serve_commands(CLI::App& app, std::vector<Subcommand>& out) {
  auto o = std::make_shared<RenderOptions>();
  auto* sub = app.add_subcommand(
      "render",
      "Render the dashboard's panels (input, hidden mosaics, predictions, |error|, heatmaps, tracking) "
      "for every frame of a video into an MP4, with optional PNG stills");
  sub->add_option("--snapshot", o->snapshot, "trained snapshot (.pvm)")->required();
  sub->add_option("--data", o->data, "video file, image folder or image")->required();
  sub->add_option("--out", o->out, "output video (.mp4, or .avi for MJPG)")->required();
  add_integer_option(sub, "--settle", o->settle, "steps per frame (default: the spec's settle_steps)");
  add_integer_option(
      sub, "--png-every", o->png_every,
      "also write every K-th mosaic as OUT_STEM_<frame>.png beside the video");
  add_integer_option(sub, "--max-frames", o->max_frames, "stop after N frames (default: all)");
  add_integer_option(sub, "--threads", o->threads, "worker threads (default 1)");
  sub->add_option("--fps", o->fps, "frame rate of the video (default 20)");
  out.push_back({sub, [o] { return cmd_render(*o); }});
}

}  // namespace pvm
