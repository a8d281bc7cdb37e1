// `pvm synth`: labeled synthetic sequences from the virtual world, in pvm's own sequence format, with a
// manifest of what each sequence contains. Written into a hidden ".<out>.pvm-synth-partial" beside it and
// renamed: never a partial output.
#include <fmt/format.h>

#include <chrono>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "pvm/json_limits.h"
#include "pvm/dataset.h"
#include "pvm/rng.h"
#include "pvm/sim.h"
#include "pvm/sim_tools.h"
#include "pvm/out_lock.h"
#include "pvm/staging_folder.h"
#include "pvm/stop_signals.h"

namespace fs = std::filesystem;

namespace pvm::sim {

namespace {

void validate(const SynthOptions& o) {
  if (o.out.empty()) throw UsageError("--out is required: the folder to write the sequences into");
  if (o.scenes < 1 || o.scenes > 100000) {
    throw UsageError(fmt::format("--scenes {} is outside 1..100000 — give the number of sequences to make", o.scenes));
  }
  if (o.frames < 2 || o.frames > 1000000) {
    throw UsageError(
        fmt::format("--frames {} is outside 2..1000000 — give the frames per sequence, e.g. 300", o.frames));
  }
  if (o.width < 8 || o.height < 8 || o.width > 4096 || o.height > 4096) {
    throw UsageError(
        fmt::format("--size {}x{} is outside 8..4096 — use e.g. --size 96 or --size 320x240", o.width, o.height));
  }
  if (o.label != "visible" && o.label != "full") {
    throw UsageError(
        fmt::format("--label '{}' is not known — use visible (box of the visible pixels) or full (the "
                    "projected box of the whole object)",
                    o.label));
  }
  // At most one frame per physics step (2 ms).
  if (!(o.fps >= 1 && o.fps <= 500)) throw UsageError(fmt::format("--fps {} is outside 1..500", o.fps));
}

bool is_synth_output(const fs::path& p) {
  std::ifstream in(p / "manifest.json");
  if (!in) return false;
  try {
    nlohmann::json j = parse_json(in);
    return j.value("format", "") == "pvm-synth";
  } catch (const std::exception&) {
    return false;
  }
}

nlohmann::json box_json(const MaybeBox& b) {
  if (!b) return nullptr;
  return {b->x, b->y, b->w, b->h};
}

std::string csv_box(const MaybeBox& b) { return b ? fmt::format("{},{},{},{}", b->x, b->y, b->w, b->h) : ",,,"; }

// Runs of frames where `flag` holds, as [start, end) pairs.
nlohmann::json stretches(const std::vector<bool>& flag) {
  nlohmann::json out = nlohmann::json::array();
  for (size_t i = 0; i < flag.size();) {
    if (!flag[i]) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < flag.size() && flag[j]) ++j;
    out.push_back({i, j});
    i = j;
  }
  return out;
}

}  // namespace

nlohmann::json run_synth(const SynthOptions& o) {
  validate(o);
  // "runs/x/" is the folder runs/x (its staging folder must sit beside it, not inside).
  // Absolute first: "--out ." or ".." named no folder to stage beside, and the staging folder went
  // inside the output, which publishing then removed with everything in it.
  std::error_code ec;
  fs::path out = fs::absolute(fs::path(o.out), ec).lexically_normal();
  if (ec) out = fs::path(o.out).lexically_normal();
  if (!out.has_filename() && out.has_parent_path()) out = out.parent_path();
  if (!out.has_filename())
    throw UsageError(fmt::format("--out {}: is the root folder — choose a folder for the sequences", o.out));
  // Refused before any rendering (they failed only when the output was put in place): a dangling
  // symbolic link, and a name too long for the staging folder's (".NAME.pvm-synth-partial.lock").
  check_output_name(out, "--out", o.out, 24, "synth stages the output beside it");
  // An empty folder (made for it) is taken, as approach and bench take one.
  if (fs::exists(out, ec) && !is_synth_output(out) && !(fs::is_directory(out, ec) && fs::is_empty(out, ec))) {
    throw UsageError(
        fmt::format("--out {}: exists and is not a `pvm synth` output (no manifest.json of format "
                    "pvm-synth) — choose a new folder or remove it",
                    o.out));
  }
  // A sequence's frames are held in memory until it is written: refused up front when they cannot fit
  // (OpenCV ran out of memory part way, "internal error").
  {
    const double bytes = static_cast<double>(o.frames) * o.width * o.height * 3;
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
    const double ram = pages > 0 && page > 0 ? static_cast<double>(pages) * page : 0.0;
    if (ram > 0 && bytes > 0.5 * ram)
      throw UsageError(fmt::format("--frames {} at {}x{}: a sequence's frames ({:.1f} GB) are held in memory until it "
                                   "is written, more than half of this machine's {:.1f} GB — render fewer --frames "
                                   "per scene (and more --scenes), or a smaller --size",
                                   o.frames, o.width, o.height, bytes / 1e9, ram / 1e9));
  }
  if (out.has_parent_path()) {
    fs::create_directories(out.parent_path(), ec);
    if (ec) {
      throw UsageError(
          fmt::format("--out {}: cannot create its parent folder: {} — choose another --out", o.out, ec.message()));
    }
  }
  // A hidden staging folder beside it, named so that it cannot be a user's own folder; one left by
  // an earlier run that was killed is removed.
  std::string hidden = out.filename().string();
  hidden.insert(0, 1, '.');
  hidden += ".pvm-synth-partial";
  const fs::path tmp = out.parent_path() / hidden;
  // One synth at a time per --out: a second one removed the first one's staging folder, and the first
  // then published a manifest of sequences that were gone.
  OutLock lock(out.parent_path().string(), hidden + ".lock", "pvm synth (into " + o.out + ")");
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec)
    throw UsageError(
        fmt::format("--out {}: cannot create {}: {} — choose another --out", o.out, tmp.string(), ec.message()));

  nlohmann::json manifest = {{"format", "pvm-synth"},
                             {"version", 1},
                             {"created_by", std::string("pvm ") + PVM_VERSION},
                             {"seed", o.seed},
                             {"scenes", o.scenes},
                             {"frames", o.frames},
                             {"width", o.width},
                             {"height", o.height},
                             {"fps", o.fps},
                             {"object", to_string(o.target)},
                             {"camera", to_string(o.camera)},
                             {"label", o.label},
                             {"shadows", o.shadows},
                             {"sequences", nlohmann::json::array()}};
  Progress progress("synth", static_cast<long>(o.scenes) * o.frames, o.progress);
  double render_seconds = 0;
  long rendered = 0;
  try {
    GlContext gl;
    for (int k = 0; k < o.scenes; ++k) {
      SceneOptions so;
      so.seed = UnitRng(o.seed, 1000 + static_cast<uint64_t>(k)).next() >> 1;
      so.target = o.target;
      so.camera = o.camera;
      so.width = o.width;
      so.height = o.height;
      so.fps = o.fps;
      so.shadows = o.shadows;
      so.duration = o.frames / o.fps + 1;
      const Scene scene = make_scene(so);
      World world(scene);
      if (o.camera == CameraMode::kRobot) world.set_autopilot(true);
      Renderer renderer(world);
      const int cam = world.camera();
      std::vector<cv::Mat> frames;
      std::vector<MaybeBox> labels;
      std::vector<bool> absent, occluded, hidden, out_of_view;
      std::string truth =
          "frame,visible_x,visible_y,visible_w,visible_h,full_x,full_y,full_w,full_h,visible_pixels,distance_m\n";
      int present = 0;
      for (int i = 0; i < o.frames; ++i) {
        StopSignals::throw_if_received("nothing was written to --out (an earlier output there is as it was)");
        world.step_frame();
        cv::Mat bgr;
        const auto t0 = std::chrono::steady_clock::now();
        const FrameTruth t = render_frame(renderer, world, cam, bgr);
        render_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        ++rendered;
        // Fewer than 3 visible pixels is not a target anyone could track.
        const bool seen = t.visible && t.visible_pixels >= 3;
        const MaybeBox label = !seen ? std::nullopt : o.label == "full" ? t.full : t.visible;
        present += label.has_value();
        absent.push_back(!label);
        out_of_view.push_back(!t.full);
        hidden.push_back(t.full && !seen);
        occluded.push_back(seen && t.full && box_iou(*t.visible, *t.full) < 0.7);
        truth +=
            fmt::format("{},{},{},{},{:.3f}\n", i, csv_box(t.visible), csv_box(t.full), t.visible_pixels, t.distance);
        frames.push_back(std::move(bgr));
        labels.push_back(label);
        progress.update(static_cast<long>(k) * o.frames + i + 1, fmt::format("scene {}/{}", k + 1, o.scenes));
      }
      const std::string name = fmt::format("{}_{}_s{}_{:03d}", to_string(o.target), to_string(o.camera), o.seed, k);
      const fs::path dir = tmp / name;
      write_pvm_sequence(dir.string(), name, frames, labels);
      {
        std::ofstream f(dir / "truth.csv", std::ios::binary);
        f << truth;
        if (!f)
          throw DataError(fmt::format("{}: cannot be written — check free disk space", (dir / "truth.csv").string()));
      }
      nlohmann::json lights = nlohmann::json::array(), pushes = nlohmann::json::array(),
                     occluder = nlohmann::json::array(), looks = nlohmann::json::array();
      const double T = o.frames / o.fps;
      for (const auto& e : scene.events) {
        if (e.t >= T) continue;
        // In the frames the world applies them in: a push in the frame whose interval holds its time
        // (World::frame_of); lights, the occluder and look-aways from the first frame that starts at or
        // after their time, up to (not including) the first that starts at or after their end.
        const int f0 = e.kind == "push" ? world.frame_of(e.t) : world.first_frame_from(e.t);
        const int f1 = std::min(o.frames, world.first_frame_from(e.t + e.duration));
        if (e.light >= 0)
          lights.push_back({{"frame", f0}, {"end", f1}, {"light", e.light}, {"kind", e.kind}});
        else if (e.kind == "push")
          pushes.push_back(f0);
        else if (e.kind == "occluder")
          occluder.push_back({f0, f1});
        else if (e.kind == "look_away")
          looks.push_back({f0, f1});
      }
      auto count = [](const std::vector<bool>& v) { return static_cast<int>(std::count(v.begin(), v.end(), true)); };
      manifest["sequences"].push_back({{"name", name},
                                       {"dir", name},
                                       {"scene_seed", so.seed},
                                       {"frames", o.frames},
                                       {"present", present},
                                       {"absent", o.frames - present},
                                       {"absent_stretches", stretches(absent)},
                                       {"out_of_view", count(out_of_view)},
                                       {"hidden", count(hidden)},
                                       {"partly_occluded", count(occluded)},
                                       {"distractors", scene.distractors},
                                       {"lights", scene.lights},
                                       {"light_events", lights},
                                       {"pushes", pushes},
                                       {"occluder_passes", occluder},
                                       {"look_aways", looks},
                                       {"first_box", box_json(labels.front())}});
    }
    {
      // The render speed is returned (and printed), not written: the same seed gives the same files.
      std::ofstream f(tmp / "manifest.json", std::ios::binary);
      f << manifest.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
      f.close();
      if (!f)
        throw DataError(fmt::format("{}: cannot be written — check free disk space", (tmp / "manifest.json").string()));
    }
    manifest["render_frames_per_second"] = render_seconds > 0 ? rendered / render_seconds : 0.0;
    // A signal while the last sequence was written: nothing is published.
    StopSignals::throw_if_received("nothing was written to --out (an earlier output there is as it was)");
    std::error_code rec;
    if (fs::exists(out)) fs::remove_all(out, rec);
    if (!rec) fs::rename(tmp, out, rec);
    if (rec) {
      throw DataError(fmt::format("--out {}: cannot move the finished output from {} into place: {}", o.out,
                                  tmp.string(), rec.message()));
    }
  } catch (...) {
    std::error_code ec2;
    fs::remove_all(tmp, ec2);
    throw;
  }
  progress.finish(fmt::format("{} sequences in {}", o.scenes, o.out));
  return manifest;
}

}  // namespace pvm::sim
