// The training loop of `pvm train` (see trainer.h).
#include "pvm/trainer.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "pvm/data_fingerprint.h"
#include "pvm/errors.h"
#include "pvm/frames.h"
#include "pvm/network_snapshot.h"
#include "pvm/schedule.h"
#include "pvm/out_lock.h"
#include "pvm/snapshot_file.h"
#include "pvm/stop_signals.h"
#include "train/feeds.h"

namespace fs = std::filesystem;

namespace pvm {

namespace {

void ensure_writable_dir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw UsageError("cannot create the output folder '" + dir + "': " + (ec ? ec.message() : "not a folder") +
                     " — choose a writable --out");
  const std::string probe = (fs::path(dir) / ".pvm_write_test").string();
  int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0)
    throw UsageError("cannot write to the output folder '" + dir + "': " + std::strerror(errno) +
                     " — choose a writable --out");
  ::close(fd);
  ::unlink(probe.c_str());
}

std::string fmt_duration(double s) {
  if (!(s >= 0) || s > 1e8) return "--";
  long t = static_cast<long>(s + 0.5);
  if (t >= 3600) return fmt::format("{}h{:02d}m", t / 3600, static_cast<int>((t % 3600) / 60));
  if (t >= 60) return fmt::format("{}m{:02d}s", t / 60, static_cast<int>(t % 60));
  return fmt::format("{}s", t);
}

bool is_utf8(const std::string& s) {
  try {
    (void)nlohmann::json(s).dump();
    return true;
  } catch (const nlohmann::json::exception&) {
    return false;
  }
}

std::string to_hex(const std::string& s) {
  static const char* const kDigits = "0123456789abcdef";
  std::string out;
  for (unsigned char c : s) {
    out += kDigits[c >> 4];
    out += kDigits[c & 15];
  }
  return out;
}

// The run's data paths from "data_hex" (validated by load_network: strings of hex digit pairs).
nlohmann::json decode_data_hex(const nlohmann::json& hex) {
  nlohmann::json out = nlohmann::json::array();
  auto digit = [](char c) { return c <= '9' ? c - '0' : c - 'a' + 10; };
  for (const auto& h : hex) {
    const std::string x = h.get<std::string>();
    std::string p;
    for (size_t i = 0; i + 1 < x.size(); i += 2) p += static_cast<char>(digit(x[i]) * 16 + digit(x[i + 1]));
    out.push_back(p);
  }
  return out;
}

// A snapshot asked for by a command (console, dashboard) must not replace anything but a snapshot: not
// the run's data, not its log, not a device, not another kind of file.
void check_snapshot_target(const std::string& p, const std::vector<std::string>& data, const std::string& log) {
  const fs::path path(p);
  if (path.extension() != ".pvm")
    throw UsageError("snapshot " + p + ": a snapshot's file name ends in .pvm — e.g. snapshot before_change.pvm");
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(path, ec))) return;
  if (!fs::is_regular_file(fs::symlink_status(path, ec)))
    throw UsageError("snapshot " + p + ": exists and is not a regular file — choose another name");
  for (const std::string& in : data)
    if (fs::equivalent(path, in, ec)) throw UsageError("snapshot " + p + ": is the run's data — choose another name");
  if (fs::equivalent(path, log, ec)) throw UsageError("snapshot " + p + ": is the run's log — choose another name");
  char head[8] = {};
  std::ifstream f(p, std::ios::binary);
  f.read(head, sizeof head);
  if (f.gcount() != 8 || std::memcmp(head, "PVMSNAP", 8) != 0)
    throw UsageError("snapshot " + p + ": exists and is not a pvm snapshot, so it is not replaced — choose another name");
}

struct LogRow {
  int64_t step;
  double steps_per_s;
  std::vector<double> pred, pers;
};

}  // namespace

int run_train(const TrainOptions& given) {
  TrainOptions opt = given;  // a resumed run's own settings fill in what was not given (below)
  if (opt.model_path.empty() == opt.resume_path.empty())
    throw UsageError("give exactly one of --model MODEL.json (a new model) or --resume SNAPSHOT (continue one)");
  if (opt.steps <= 0) throw UsageError("--steps must be a positive number of steps to run");
  // A snapshot's step is at most 2^62 (load_network), so the last step stays inside an int64.
  if (opt.steps > (int64_t{1} << 62))
    throw UsageError("--steps " + std::to_string(opt.steps) + ": at most 4611686018427387904 (2^62) steps");
  if (opt.snapshot_every <= 0) throw UsageError("--snapshot-every must be positive");
  if (opt.log_every <= 0) throw UsageError("--log-every must be positive");

  std::unique_ptr<Network> net;
  nlohmann::json run = nlohmann::json::object();
  // Resuming: the runs the snapshot's continued, and the snapshot's own run (run_meta records it among
  // them when this run is another: other data, supervision, priming or build).
  nlohmann::json earlier_runs = nlohmann::json::array(), earlier_segment;
  // Data paths are kept absolute in snapshots, so that a run resumes from any folder (camera:N as given).
  std::vector<std::string> data;
  bool moved_data = false;  // the snapshot's data found by its paths as typed (below)
  for (const std::string& p : opt.data) {
    std::error_code ec;
    const fs::path abs = p.rfind("camera:", 0) == 0 ? fs::path(p) : fs::absolute(p, ec);
    data.push_back(ec ? p : abs.string());  // not lexically normalised: ".." after a symlink is not its parent
  }
  if (!opt.resume_path.empty()) {
    LoadedNetwork ln = load_network(opt.resume_path, opt.threads);
    net = std::move(ln.net);
    run = ln.run;
    // A supervised run goes on supervised unless --no-supervised says otherwise (it went on without its
    // labels, and its readouts stopped learning, without a word).
    if (!opt.supervised_given && run.value("supervised", false) && !opt.supervised) {
      opt.supervised = true;
      std::fprintf(stderr, "pvm train: %s is from a supervised run, which goes on supervised (--no-supervised: "
                   "without the labels)\n", opt.resume_path.c_str());
    }
    // And logs at its own interval unless --log-every is given.
    if (!opt.log_every_given && run.contains("log_every") && run["log_every"].is_number_integer() &&
        run["log_every"].get<int64_t>() > 0)
      opt.log_every = run["log_every"].get<int64_t>();
    // Paths that are not UTF-8 are stored as JSON with U+FFFD in "data", and byte for byte in "data_hex".
    if (run.contains("data_hex")) run["data"] = decode_data_hex(run["data_hex"]);
    // The runs this one continues, oldest first: a resumed snapshot recorded only its last run's data
    // and settings (steps trained on other data, or by another build, were recorded nowhere).
    nlohmann::json history = run.value("history", nlohmann::json::array());
    if (!history.is_array()) history = nlohmann::json::array();
    nlohmann::json segment = {{"until_step", net->steps_done()},
                              {"code_version", ln.meta.value("code_version", "")},
                              {"supervised", run.value("supervised", false)},
                              {"prime", run.value("prime", false)}};
    for (const char* k : {"data", "data_hex", "data_fingerprint", "frames_delivered"})
      if (run.contains(k)) segment[k] = run[k];
    earlier_runs = history;
    earlier_segment = segment;
    // A priming run (predictor frozen for good) resumed goes on priming, and says so in its snapshots.
    if (run.value("prime", false)) opt.prime = true;
    if (data.empty() && run.contains("data")) {
      data = run["data"].get<std::vector<std::string>>();
      // A project folder moved or mounted elsewhere: a recorded absolute path that is gone, whose path as
      // typed (relative to where the run started) is here, is that data (its fingerprint still checks it).
      const nlohmann::json given = run.value("data_as_given", nlohmann::json());
      if (given.is_array() && given.size() == data.size())
        for (size_t i = 0; i < data.size(); ++i) {
          std::error_code ec;
          if (!given[i].is_string() || data[i].rfind("camera:", 0) == 0 || fs::exists(data[i], ec)) continue;
          const std::string g = given[i].get<std::string>();
          if (fs::path(g).is_relative() && fs::exists(g, ec)) {
            data[i] = fs::absolute(g, ec).string();
            moved_data = true;
          }
        }
    }
  } else {
    if (looks_like_snapshot(opt.model_path))
      throw UsageError("--model " + opt.model_path + " is a snapshot, not a model spec — continue it with "
                       "--resume " + opt.model_path + ", or give a model spec to start a new model");
    ModelSpec spec = load_spec(opt.model_path);
    net = std::make_unique<Network>(spec, opt.seed, opt.threads);
  }
  if (data.empty()) throw UsageError("no --data given: name at least one video, image folder or camera:N");
  if (opt.supervised) {
    bool any = false;
    for (const auto& L : net->topology().layers) any = any || L.readout_side > 0;
    if (!any)
      throw UsageError(net->spec().source +
                       ": --supervised teaches the readouts, and this model has none (enable_readout is 0 on every "
                       "layer) — enable a readout in the spec, or train without --supervised");
  }
  // SIGINT / SIGTERM: while the data is read, nothing is kept (Interrupted, and the output folder is
  // removed if this run made it); once training runs, it stops at a step boundary with final.pvm.
  StopSignals stop;
  std::error_code exists_ec;
  const bool out_existed = fs::exists(opt.out_dir, exists_ec);
  ensure_writable_dir(opt.out_dir);
  OutLock out_lock(opt.out_dir, ".pvm-train.lock", "pvm train");
  // A new model into a folder that holds an earlier run's snapshots: its final.pvm and some of its
  // periodic snapshots were replaced, the others stayed beside the new run's (a benchmark of the folder
  // mixed two runs), and its log was cut.
  // Likewise a snapshot resumed into a folder of another run (its log rows and snapshots were mixed
  // with, or replaced by, this run's). A snapshot resumed in its own folder is that folder's run.
  bool resumed_in_out = false;
  {
    std::error_code ec;
    if (!opt.resume_path.empty())
      resumed_in_out = fs::equivalent(fs::absolute(opt.resume_path, ec).parent_path(), opt.out_dir, ec);
    std::string earlier;  // final.pvm, else the latest periodic snapshot
    for (const auto& e : fs::directory_iterator(opt.out_dir, ec)) {
      const std::string n = e.path().filename().string();
      const bool periodic = n.rfind("snapshot_", 0) == 0 && e.path().extension() == ".pvm";
      if (n == "final.pvm" || (periodic && earlier != "final.pvm" && n > earlier)) earlier = n;
    }
    if (!earlier.empty() && !resumed_in_out) {
      out_lock.release();
      if (opt.resume_path.empty())
        throw UsageError("--out " + opt.out_dir + " holds an earlier run (" + earlier + ") — continue it with --resume " +
                         (fs::path(opt.out_dir) / earlier).string() +
                         ", choose another --out for the new model, or delete that folder first");
      throw UsageError("--out " + opt.out_dir + " holds another run (" + earlier + "), which this one would mix with "
                       "— resume " + opt.resume_path + " into another --out (an empty one, or its own folder)");
    }
  }

  const ModelSpec& spec = net->spec();
  std::unique_ptr<Feed> feed;
  nlohmann::json fingerprint;
  // Where the snapshot's run stopped in its data: continued only on the same list of the same data.
  // (Snapshots before absolute paths hold the paths as typed.)
  bool continue_position = !opt.resume_path.empty() && run.contains("frames_delivered") &&
                           (moved_data || run.value("data", nlohmann::json()) == nlohmann::json(data) ||
                            (!opt.data.empty() && (run.value("data", nlohmann::json()) == nlohmann::json(opt.data) ||
                                                   run.value("data_as_given", nlohmann::json()) ==
                                                       nlohmann::json(opt.data))));
  // (Priming reads other data than the pretraining by design: nothing to say.)
  if (!opt.resume_path.empty() && !continue_position && run.contains("frames_delivered") && !opt.data.empty() &&
      !opt.prime)
    std::fprintf(stderr, "pvm train: --data differs from the snapshot's data list; its frames start from the first\n");
  try {
    if (opt.prime && !given.prime && !opt.supervised)
      throw UsageError(opt.resume_path + " is from a priming run (only the readouts learn, from labels; the predictor "
                       "frozen for good), which goes on with its labels — resume it without --no-supervised");
    if (opt.prime && (opt.resume_path.empty() || !opt.supervised))
      throw UsageError("--prime needs --resume SNAPSHOT and --supervised: it trains only the readouts of a trained model");
    try {
      feed = opt.supervised ? make_labeled_feed(data, spec, net->topology()) : make_video_feed(data, spec);
    } catch (const DataError& e) {
      // A supervised run resumed with --no-supervised reads its data as frames only.
      if (!opt.supervised && run.value("supervised", false))
        throw DataError(std::string(e.what()) + " (the snapshot's run was supervised: without --no-supervised it "
                        "goes on with its labels)");
      if (opt.data.empty())
        throw DataError(std::string(e.what()) + " (a data path recorded in " + opt.resume_path +
                        ": give --data to say where the data is now)");
      throw;
    }
    fingerprint = data_fingerprint(data, feed->frames_per_cycle(), opt.out_dir);
    if (continue_position && run.contains("data_fingerprint")) {
      // Compared by the rules the snapshot's was made with (recorded by the current ones).
      const nlohmann::json now =
          data_fingerprint_as(run["data_fingerprint"], data, feed->frames_per_cycle(), opt.out_dir);
      const std::string change = data_fingerprint_change(run["data_fingerprint"], now, data);
      if (!change.empty() && opt.data.empty())
        throw DataError(fmt::format(
            "{}: the snapshot's run stopped at frame {} of its data, and {} — continuing it there is the same "
            "run only on the same data: restore the data, or give --data to train on it as it is now, from its "
            "first frame",
            opt.resume_path, run["frames_delivered"].get<int64_t>(), change));
      if (!change.empty()) {
        std::fprintf(stderr, "pvm train: %s; the frames start from the first\n", change.c_str());
        continue_position = false;
      }
    }
  } catch (...) {
    // The output folder was made (and checked) first, so that a bad --out fails before the data is read;
    // bad data then leaves nothing behind.
    std::error_code ec;
    out_lock.release();
    if (!out_existed && fs::is_empty(opt.out_dir, ec)) fs::remove(opt.out_dir, ec);
    throw;
  }
  Feed& frames = *feed;
  const bool resuming = !opt.resume_path.empty();
  if (opt.supervised) {
    // A supervised run resumed goes on at its own readout rate (as it may have been set by
    // --supervised-rate or the console); a new one, or one that was not supervised, starts at the spec's.
    double rate = spec.supervised_rate;
    if (opt.supervised_rate_override >= 0)
      rate = opt.supervised_rate_override;
    else if (resuming && run.value("supervised", false))
      rate = net->learning().readout_lr;
    net->learning().readout_lr = rate;
  } else if (!resuming) {
    net->learning().readout_lr = 0.0;
  }
  // The snapshot interval: a resumed run keeps its own unless --snapshot-every is given.
  int64_t snapshot_every = opt.snapshot_every;
  if (resuming && !opt.snapshot_every_given && run.contains("snapshot_every") &&
      run["snapshot_every"].is_number_integer() && run["snapshot_every"].get<int64_t>() > 0)
    snapshot_every = run["snapshot_every"].get<int64_t>();
  if (resuming && opt.snapshot_every_given && opt.supervised && spec.compat_supervised_reset &&
      run.contains("snapshot_every") && run["snapshot_every"] != snapshot_every)
    std::fprintf(stderr,
                 "pvm train: --snapshot-every %lld differs from the snapshot's %s, and compat_supervised_reset "
                 "restarts the labeled stream at every snapshot: this is not the run it continues\n",
                 static_cast<long long>(snapshot_every), run["snapshot_every"].dump().c_str());
  // Learning frozen in the snapshot (--frozen, or the console's freeze_learning) stays frozen, except
  // for --supervised / --prime, which ask for the readouts to learn.
  if (resuming && net->learning().frozen && !opt.frozen) {
    // Only when asked on this command line (a supervised run resumed as it was stays frozen).
    if ((given.supervised && given.supervised_given) || given.prime) {
      net->learning().frozen = false;
      std::fprintf(stderr, "pvm train: %s was saved with learning frozen; --supervised / --prime turn learning on again\n",
                   opt.resume_path.c_str());
    } else {
      std::fprintf(stderr,
                   "pvm train: %s was saved with learning frozen (--frozen or the console's freeze_learning): "
                   "the run goes on frozen (the console's unfreeze_learning turns learning on)\n",
                   opt.resume_path.c_str());
    }
  }
  if (opt.prime) net->learning().predictor_frozen = true;
  int64_t delivered = 0;
  bool repeat_next = false;
  if (continue_position) {
    delivered = run["frames_delivered"].get<int64_t>();
    if (run.value("repeat_next_frame", false) && delivered > 0) --delivered;  // show that frame again
    frames.skip_to(delivered);
  }
  if (opt.frozen) net->learning().frozen = true;

  const int nl = static_cast<int>(net->topology().layers.size());
  const fs::path csv_path = fs::path(opt.out_dir) / "train_log.csv";
  std::string header = "step,steps_per_s";
  for (int l = 0; l < nl; ++l) header += ",lr_L" + std::to_string(l);
  header += ",readout_lr";
  for (int l = 0; l < nl; ++l) header += ",pred_err_L" + std::to_string(l);
  for (int l = 0; l < nl; ++l) header += ",persist_err_L" + std::to_string(l);
  for (int l = 0; l < nl; ++l) header += ",readout_err_L" + std::to_string(l);
  // An empty log (a run killed before its first row) is started afresh.
  std::error_code size_ec;
  const bool append = !opt.resume_path.empty() && fs::exists(csv_path) && fs::file_size(csv_path, size_ec) > 0;
  if (append) {
    // A resumed run's rows go on its own log: one with other columns is another model's.
    std::ifstream in(csv_path);
    std::string first;
    std::getline(in, first);
    if (first != header)
      throw UsageError(csv_path.string() + " is the log of another model (its columns are not this run's) — resume "
                       "into another --out, or move that log away");
    // Rows past the resumed snapshot's step (the run went on after it, e.g. a periodic snapshot resumed
    // after a crash, or a stage killed before its first snapshot) describe steps this run does again:
    // they are dropped, so that the log has each step once, in order (a folder of another run's
    // snapshots was refused above). The log is rewritten whole (a temporary file renamed over it).
    const int64_t from = net->steps_done();
    std::vector<std::string> keep;
    size_t dropped = 0;
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      char* end = nullptr;
      const long long step = std::strtoll(line.c_str(), &end, 10);
      if (end != line.c_str() && step > from) {
        ++dropped;
        continue;
      }
      keep.push_back(line);
    }
    in.close();
    if (dropped > 0) {
      const fs::path tmp = fs::path(opt.out_dir) / ".train_log.csv.rewind";
      {
        std::ofstream out(tmp, std::ios::trunc);
        out << header << "\n";
        for (const std::string& l : keep) out << l << "\n";
        if (!out) {
          std::error_code ec;
          fs::remove(tmp, ec);
          throw UsageError("cannot rewrite " + csv_path.string() + " — check the folder and the free space");
        }
      }
      std::error_code ec;
      fs::rename(tmp, csv_path, ec);
      if (ec) throw UsageError("cannot rewrite " + csv_path.string() + ": " + ec.message());
      std::fprintf(stderr, "pvm train: %s had %zu row(s) past step %lld, where %s was written; they are dropped (this "
                   "run does those steps again)\n", csv_path.c_str(), dropped, static_cast<long long>(from),
                   opt.resume_path.c_str());
      // The periodic snapshots of the steps after it are of the run before this resume until this one
      // reaches them (and writes its own).
      ec.clear();
      int later = 0, beyond = 0;
      const int64_t end_step = from + opt.steps;
      for (const auto& e : fs::directory_iterator(opt.out_dir, ec)) {
        const std::string n = e.path().filename().string();
        if (n.rfind("snapshot_", 0) != 0 || e.path().extension() != ".pvm") continue;
        const long long at = std::strtoll(n.c_str() + 9, nullptr, 10);
        if (at > from) ++later;
        if (at > end_step) ++beyond;
      }
      if (later > 0)
        std::fprintf(stderr, "pvm train: %d periodic snapshot(s) in %s are past step %lld, of the run before this "
                     "resume: this run replaces those it reaches (up to step %lld)%s\n", later, opt.out_dir.c_str(),
                     static_cast<long long>(from), static_cast<long long>(end_step),
                     beyond ? fmt::format("; {} beyond it stay as they are", beyond).c_str() : "");
    }
  }
  std::ofstream csv(csv_path, append ? std::ios::app : std::ios::trunc);
  if (!csv) throw UsageError("cannot write " + csv_path.string() + " — choose a writable --out");
  if (!append) csv << header << "\n" << std::flush;

  // The log's running means since its last row: kept in snapshots, so that a resumed run's first row
  // averages the same steps as a run never stopped (it averaged only the steps since the resume).
  std::vector<double> sum_pred(nl, 0.0), sum_pers(nl, 0.0), sum_ro(nl, 0.0);
  int64_t window = 0, window_timed = 0;  // steps in the row's means; of those, steps run (and timed) here
  if (resuming && run.contains("log_window") && run["log_window"].is_object()) {
    const nlohmann::json& w = run["log_window"];
    auto fits = [&](const char* k) {
      return w.contains(k) && w[k].is_array() && w[k].size() == static_cast<size_t>(nl) &&
             std::all_of(w[k].begin(), w[k].end(), [](const nlohmann::json& v) { return v.is_number(); });
    };
    const int64_t n = w.value("steps", int64_t{0});
    if (fits("pred") && fits("pers") && fits("readout") && n > 0 && n < opt.log_every &&
        net->steps_done() % opt.log_every == n) {
      window = n;
      for (int l = 0; l < nl; ++l) {
        sum_pred[l] = w["pred"][l].get<double>();
        sum_pers[l] = w["pers"][l].get<double>();
        sum_ro[l] = w["readout"][l].get<double>();
      }
    }
  }
  auto run_meta = [&] {
    nlohmann::json r = run;
    r["data"] = data;
    if (!opt.data.empty()) r["data_as_given"] = opt.data;  // else the snapshot's own, kept
    if (std::any_of(data.begin(), data.end(), [](const std::string& p) { return !is_utf8(p); })) {
      r["data_hex"] = nlohmann::json::array();
      for (const std::string& p : data) r["data_hex"].push_back(to_hex(p));
    } else {
      r.erase("data_hex");
    }
    r["frames_delivered"] = delivered;
    r["repeat_next_frame"] = repeat_next;
    r["data_fingerprint"] = fingerprint;
    r["supervised"] = opt.supervised;
    r["prime"] = opt.prime;
    nlohmann::json history = earlier_runs;
    if (earlier_segment.is_object()) {
      const std::string build = std::string(PVM_VERSION) + " (" + git_version() + ")";
      const bool another = earlier_segment.value("data", nlohmann::json()) != nlohmann::json(data) ||
                           earlier_segment.value("supervised", false) != opt.supervised ||
                           earlier_segment.value("prime", false) != opt.prime ||
                           earlier_segment.value("code_version", "") != build;
      if (another) history.push_back(earlier_segment);
    }
    if (history.empty()) r.erase("history"); else r["history"] = history;
    if (window > 0)
      r["log_window"] = {{"steps", window}, {"pred", sum_pred}, {"pers", sum_pers}, {"readout", sum_ro}};
    else
      r.erase("log_window");
    r["snapshot_every"] = snapshot_every;
    r["log_every"] = opt.log_every;
    // Whether the readouts were ever taught (this run or one it continues): an untrained readout
    // tracks nothing, which `pvm bench` warns about.
    r["readout_trained"] = run.value("readout_trained", false) || opt.supervised;
    return r;
  };
  bool wrote_snapshot = false;
  auto snapshot = [&](const std::string& name) {
    const std::string path = (fs::path(opt.out_dir) / name).string();
    save_network(path, *net, run_meta());
    wrote_snapshot = true;
    return path;
  };

  const bool tty = opt.progress && ::isatty(STDERR_FILENO);
  std::vector<LogRow> rows;
  const auto t_start = std::chrono::steady_clock::now();
  auto t_window = t_start, t_draw = t_start;
  const int64_t first = net->steps_done();
  const int64_t last = first + opt.steps;
  std::string last_snapshot;

  std::printf("pvm train: %s (%s preset), %zu units, %d thread(s), steps %lld..%lld, data: %s\n", spec.name.c_str(),
              to_string(spec.preset), net->topology().units.size(), net->threads(), static_cast<long long>(first),
              static_cast<long long>(last), frames.describe().c_str());
  std::fflush(stdout);

  TrainHook* hook = opt.hook;
  bool finished = false;
  if (hook) {
    TrainSession session;
    session.net = net.get();
    session.out_dir = opt.out_dir;
    session.data_description = frames.describe();
    session.first_step = first;
    session.last_step = last;
    session.save_snapshot = [&](const std::string& path) {
      // Relative to the run's output folder (the console's user need not know the process's folder).
      const std::string p = fs::path(path).is_absolute() ? path : (fs::path(opt.out_dir) / path).string();
      check_snapshot_target(p, data, csv_path.string());
      save_network(p, *net, run_meta());
      return p;
    };
    session.stop_requested = [&stop] { return stop.signal() != 0; };
    hook->on_start(session);
  }

  const uint8_t* frame = nullptr;
  while (net->steps_done() < last && stop.signal() == 0) {
    const int64_t n = net->steps_done();
    // Priming (Experiment 2) keeps the predictor rates at zero for good: no schedule event applies.
    if (!net->learning().predictor_frozen) apply_schedule(spec, n, net->learning());
    // Commands (console, dashboard) apply after the schedule, so that they win at their step.
    if (hook && !hook->at_boundary(n)) {
      finished = true;
      break;
    }
    if (stop.signal() != 0) break;
    // The reference presents frame 0 in steps 0 and 1 (QUIRK, §3.4): compat_first_frame_duplicate.
    if (!(repeat_next && frame)) {
      try {
        frame = frames.next();
      } catch (const DataError& e) {
        // A frame that cannot be read part way (frames streamed from disk are decoded as they are
        // played, so a damaged one is found hours in; a video moved away): the run so far is kept.
        if (tty) std::fprintf(stderr, "\n");
        const std::string kept = snapshot("final.pvm");
        throw DataError(fmt::format("{} — training stopped at step {}, which {} holds: fix or replace the data, "
                                    "then continue with --resume {} --data ... (its frames then start from the "
                                    "first)",
                                    e.what(), static_cast<long long>(n), kept, kept));
      }
      ++delivered;
    }
    repeat_next = n == 0 && spec.compat_first_frame_duplicate;
    const uint8_t* input = hook ? hook->input_frame(frame, n) : frame;
    net->step(input, frames.teach());
    if (hook) hook->after_step(input);
    const LayerStats& st = net->last_stats();
    for (int l = 0; l < nl; ++l) {
      sum_pred[l] += st.prediction_error[l];
      sum_pers[l] += st.persistence_error[l];
      sum_ro[l] += st.readout_error[l];
    }
    ++window;
    ++window_timed;
    const int64_t done = net->steps_done();
    // The reference restarts the labeled stream at every periodic snapshot (QUIRK, §3.4); the frame
    // count restarts with it, so a resumed run continues from the same place.
    if (opt.supervised && spec.compat_supervised_reset && done % snapshot_every == 0) {
      frames.skip_to(0);
      delivered = 0;
    }
    if (done % opt.log_every == 0 || done == last) {
      const auto now = std::chrono::steady_clock::now();
      const double secs = std::chrono::duration<double>(now - t_window).count();
      LogRow row{done, secs > 0 ? window_timed / secs : 0.0, {}, {}};
      csv << done << "," << fmt::format("{:.2f}", row.steps_per_s);
      for (int l = 0; l < nl; ++l) csv << "," << net->learning().effective_lr(l);
      csv << "," << net->learning().effective_readout_lr();
      for (int l = 0; l < nl; ++l) row.pred.push_back(sum_pred[l] / window);
      for (int l = 0; l < nl; ++l) row.pers.push_back(sum_pers[l] / window);
      for (double v : row.pred) csv << "," << fmt::format("{:.6f}", v);
      for (double v : row.pers) csv << "," << fmt::format("{:.6f}", v);
      for (int l = 0; l < nl; ++l) csv << "," << fmt::format("{:.6f}", sum_ro[l] / window);
      csv << "\n";
      csv.flush();
      if (!tty && opt.progress) {
        std::string errs;
        for (int l = 0; l < nl; ++l) errs += fmt::format(" L{} {:.4f}/{:.4f}", l, row.pred[l], row.pers[l]);
        std::printf("step %lld  %.1f steps/s  err/persistence%s\n", static_cast<long long>(done), row.steps_per_s,
                    errs.c_str());
        std::fflush(stdout);
      }
      rows.push_back(std::move(row));
      std::fill(sum_pred.begin(), sum_pred.end(), 0.0);
      std::fill(sum_pers.begin(), sum_pers.end(), 0.0);
      std::fill(sum_ro.begin(), sum_ro.end(), 0.0);
      window = 0;
      window_timed = 0;
      t_window = now;
    }
    if (tty) {
      const auto now = std::chrono::steady_clock::now();
      if (std::chrono::duration<double>(now - t_draw).count() > 0.25 || done == last) {
        t_draw = now;
        const double el = std::chrono::duration<double>(now - t_start).count();
        const double rate = el > 0 ? (done - first) / el : 0.0;
        const double frac = static_cast<double>(done - first) / static_cast<double>(opt.steps);
        const int width = 24, filled = static_cast<int>(frac * width);
        std::string bar(filled, '#');
        bar += std::string(width - filled, '.');
        std::string errs;
        for (int l = 0; l < std::min(nl, 3); ++l) errs += fmt::format(" L{} {:.4f}", l, st.prediction_error[l]);
        std::fprintf(stderr, "\r[%s] %5.1f%% %lld/%lld  %.1f steps/s  ETA %s  err%s   ", bar.c_str(), 100 * frac,
                     static_cast<long long>(done - first), static_cast<long long>(opt.steps), rate,
                     fmt_duration(rate > 0 ? (last - done) / rate : -1).c_str(), errs.c_str());
        std::fflush(stderr);
      }
    }
    const bool listed = std::find(opt.snapshot_at.begin(), opt.snapshot_at.end(), done) != opt.snapshot_at.end();
    if ((done % snapshot_every == 0 || listed) && done != last) {
      snapshot(fmt::format("snapshot_{:010d}.pvm", done));
    }
  }
  if (tty) std::fprintf(stderr, "\n");
  const int sig = stop.signal();
  try {
    last_snapshot = snapshot("final.pvm");
    // A run that ends on a periodic step writes that snapshot too (a later resume replaces final.pvm,
    // and a run in chunks of the interval kept no periodic snapshot at all).
    const int64_t at = net->steps_done();
    if (at == last && at > first && at % snapshot_every == 0)
      snapshot(fmt::format("snapshot_{:010d}.pvm", at));
  } catch (const Error&) {
    // No snapshot of this run at all (a full disk): its new log describes nothing that can be resumed,
    // so it goes too, and the output folder if this run made it.
    if (!wrote_snapshot && !append) {
      csv.close();
      std::error_code ec;
      fs::remove(csv_path, ec);
      out_lock.release();
      if (!out_existed && fs::is_empty(opt.out_dir, ec)) fs::remove(opt.out_dir, ec);
    }
    throw;
  }
  if (hook) hook->on_end(net->steps_done(), last_snapshot, finished);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  // Learning curve summary: at most ~12 evenly spaced rows of the log.
  if (!rows.empty() && !opt.quiet) {
    std::printf("\nlearning curve (mean |prediction error| per layer; persistence baseline 'next = current' in "
                "brackets)\n");
    std::printf("%10s", "step");
    for (int l = 0; l < nl; ++l) std::printf("  %17s", fmt::format("L{}", l).c_str());
    std::printf("\n");
    const size_t stride = std::max<size_t>(1, rows.size() / 12);
    for (size_t i = 0; i < rows.size(); ++i) {
      if (i % stride != 0 && i + 1 != rows.size()) continue;
      std::printf("%10lld", static_cast<long long>(rows[i].step));
      for (int l = 0; l < nl; ++l) std::printf("  %7.4f [%7.4f]", rows[i].pred[l], rows[i].pers[l]);
      std::printf("\n");
    }
  }
  std::printf("%lld steps in %.1f s (%.1f steps/s); snapshot: %s; log: %s\n",
              static_cast<long long>(net->steps_done() - first), total,
              total > 0 ? (net->steps_done() - first) / total : 0.0, last_snapshot.c_str(), csv_path.c_str());
  if (finished)
    std::printf("pvm train: finished by command at step %lld — continue with --resume %s\n",
                static_cast<long long>(net->steps_done()), last_snapshot.c_str());
  if (sig != 0) {
    std::fprintf(stderr, "pvm train: stopped by %s at step %lld after writing %s — continue with --resume %s\n",
                 sig == SIGINT ? "SIGINT" : "SIGTERM", static_cast<long long>(net->steps_done()), last_snapshot.c_str(),
                 last_snapshot.c_str());
    return 128 + sig;
  }
  return 0;
}

}  // namespace pvm
