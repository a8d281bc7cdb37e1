// Tracking subcommands of `pvm` (bench, track, data check).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "pvm/serve.h"

namespace pvm {

// The entries of a comma-separated list (--trackers), blanks around them trimmed; an empty entry is a
// UsageError.
std::vector<std::string> split_list(const std::string& s);

struct BenchOptions {
  std::string trackers;  // comma-separated list
  std::vector<std::string> data;
  std::string out_dir = "runs/bench";
  std::string protocol = "pvm";
  int resolution = 96;
  int settle = 0;  // 0 = each snapshot's spec default
  int jobs = 2;
  int threads_per_pvm = 1;
  bool reference_baselines = false;  // center 20% and the reference's perturbed GT
  bool videos = false;
  uint64_t seed = 1;
};
int cmd_bench(const BenchOptions& o);

struct TrackOptions {
  std::string snapshot;
  std::string data;
  std::string out_csv;
  std::string out_video;
  int settle = 0;
  int resolution = 96;
  int threads = 1;
  int64_t max_frames = 0;
};
int cmd_track(const TrackOptions& o);
// `pvm track` with --dashboard / --console (serve.h): the same loop, watched and steered.
int cmd_track_served(const TrackOptions& o, ServeOptions so);

int cmd_data_check(const std::vector<std::string>& paths);

}  // namespace pvm
