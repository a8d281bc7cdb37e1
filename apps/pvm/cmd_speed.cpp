// `pvm bench-speed`: steps per second of models against the machine's memory roofline (issue 4,
// docs/performance.md), for users to measure their own machine and models.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "pending_file.h"
#include "pvm/errors.h"
#include "pvm/snapshot_file.h"
#include "pvm/speed.h"
#include "pvm/unit_math.h"

namespace fs = std::filesystem;

namespace pvm {

namespace {

struct SpeedOptions {
  std::vector<std::string> models;
  int hidden = 0;  // override hidden_block_size (when hidden_given)
  bool hidden_given = false;
  std::vector<int> threads;
  double seconds = 0.25;
  int repeats = 12;
  std::string json_out;
  std::string kernels;
  bool no_inference = false;
  bool phases = false;
};

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("model name", 0) == 0) {
      const auto p = line.find(':');
      if (p != std::string::npos) return line.substr(p + 2);
    }
  return "unknown CPU";
}

std::string exe_dir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : self.parent_path().string();
}

}  // namespace

std::string find_zoo_model(const std::string& arg) {
  if (arg.empty() || arg.find('/') != std::string::npos) return "";
  const std::string name = arg.size() > 5 && arg.ends_with(".json") ? arg : arg + ".json";
  const std::string dir = exe_dir();
  for (const fs::path& base : {fs::path("model_zoo"), fs::path(dir) / "../model_zoo", fs::path(dir) / "../../model_zoo",
                               fs::path(dir) / "../share/pvm/model_zoo"}) {
    std::error_code ec;
    if (fs::is_regular_file(base / name, ec)) return (base / name).string();
  }
  return "";
}

namespace {

// A model argument: a spec file, or a name from model_zoo/ (beside the current folder or the binary).
std::string resolve_model(const std::string& arg) {
  if (looks_like_snapshot(arg))
    throw UsageError("--model " + arg + " is a snapshot — bench-speed builds a fresh network from a model spec; give "
                     "the spec (pvm info " + arg + " names its model)");
  if (fs::exists(arg)) return arg;
  const std::string zoo = find_zoo_model(arg);
  if (!zoo.empty()) return zoo;
  const std::string name = arg.size() > 5 && arg.ends_with(".json") ? arg : arg + ".json";
  throw UsageError("--model " + arg + ": no such spec file, and no " + name +
                   " in model_zoo/ — give a path to a model spec JSON");
}

constexpr int kMaxThreads = 1024;

int run_speed(SpeedOptions o) {
  if (!(o.seconds > 0 && o.seconds <= 60) || o.repeats < 1 || o.repeats > 1000)
    throw UsageError("--seconds must be in (0, 60] and --repeats in 1..1000");
  if (!o.kernels.empty() && !set_kernels(o.kernels)) {
    std::string av;
    for (const auto& k : available_kernels()) av += (av.empty() ? "" : ", ") + k;
    throw UsageError("--kernels " + o.kernels + ": not available on this CPU — choose one of: " + av);
  }
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const bool threads_given = !o.threads.empty();
  if (o.threads.empty()) {
    o.threads.push_back(1);
    if (cores > 1) o.threads.push_back(cores);
  }
  for (size_t i = 0; i < o.threads.size(); ++i) {
    const int t = o.threads[i];
    if (t < 1 || t > kMaxThreads)
      throw UsageError(fmt::format("--threads {}: thread counts must be in 1..{}", t, kMaxThreads));
    if (std::find(o.threads.begin(), o.threads.begin() + static_cast<std::ptrdiff_t>(i), t) !=
        o.threads.begin() + static_cast<std::ptrdiff_t>(i))
      throw UsageError(fmt::format("--threads: {} is given twice — list each thread count once", t));
  }
  if (o.models.empty()) o.models.push_back("paper_green_ball");
  std::vector<ModelSpec> specs;
  for (const auto& m : o.models) {
    const std::string path = resolve_model(m);
    std::error_code ec;
    if (!o.json_out.empty() && fs::exists(o.json_out, ec) && fs::equivalent(o.json_out, path, ec))
      throw UsageError("--json " + o.json_out + " is the model spec --model " + m +
                       " reads, which the results would replace — choose another file");
    ModelSpec s = load_spec(path);
    if (o.hidden_given) {
      s.hidden_block_size = o.hidden;
      try {
        validate(s);  // the override is checked as the key would be in the file
      } catch (const SpecError& e) {
        throw UsageError(fmt::format("--hidden {}: {}", o.hidden, e.what()));
      }
      s.name += fmt::format("_h{}", o.hidden * o.hidden);
    }
    // A step runs at most one worker per unit: a row labelled with more threads would not be that.
    const Topology topo = build_topology(s);
    const size_t units = topo.units.size();
    // A model too large for memory is refused before the streams are measured (weights and momenta).
    check_fits_in_memory(s, 2 * static_cast<size_t>(topo.predictor_params() + topo.readout_params()), false);
    for (int& t : o.threads) {
      if (static_cast<size_t>(t) <= units) continue;
      if (threads_given)
        throw UsageError(fmt::format("--threads {}: {} has {} units, and a step runs at most one thread per unit — "
                                     "give at most {}",
                                     t, s.name, units, units));
      t = static_cast<int>(units);  // the default "all cores" on a machine with more cores than units
    }
    specs.push_back(s);
  }
  std::sort(o.threads.begin(), o.threads.end());
  o.threads.erase(std::unique(o.threads.begin(), o.threads.end()), o.threads.end());

  if (!o.json_out.empty()) {
    // Checked before minutes of measuring (after the models, so that a bad --model leaves no folder): the folder the file goes in is made (as other commands make
    // their output folders) and must be writable.
    const fs::path dir = fs::path(o.json_out).parent_path().empty() ? fs::path(".") : fs::path(o.json_out).parent_path();
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (!fs::is_directory(dir, ec) || ::access(dir.c_str(), W_OK) != 0 || fs::is_directory(o.json_out, ec))
      throw UsageError("cannot write --json " + o.json_out + " — choose a writable path");
  }
  nlohmann::json J;
  J["cpu"] = cpu_model();
  J["cores"] = cores;
  J["kernels"] = kernels_name();
  std::cout << fmt::format("pvm bench-speed: {}, {} cores, kernels {}; medians of {} rounds of {:.2f} s\n\n",
                           cpu_model(), cores, kernels_name(), o.repeats, o.seconds);
  std::cout << fmt::format("{:<28}", "memory bandwidth (GB/s)");
  for (int t : o.threads) std::cout << fmt::format("{:>12}", fmt::format("{} thr", t));
  std::cout << "\n";
  std::map<std::pair<int, int>, double> bw;
  for (StreamKind k : {StreamKind::kRead, StreamKind::kTriad, StreamKind::kReadModifyWrite}) {
    std::cout << fmt::format("  {:<26}", to_string(k)) << std::flush;
    for (int t : o.threads) {
      const double g = stream_bandwidth(k, t, 5);
      bw[{static_cast<int>(k), t}] = g;
      J["bandwidth"][to_string(k)][std::to_string(t)] = g;
      std::cout << fmt::format("{:>12.1f}", g) << std::flush;
    }
    std::cout << "\n";
  }
  std::cout << "\n  learning step: 16 bytes per parameter (weight and momentum read and written), roofline = "
               "read-modify-write\n  frozen step: 4 bytes per parameter (weights read), roofline = read\n"
               "  ('roof': the median over rounds of a step run's GB/s over the mean of that stream sampled just\n"
               "  before and just after it)\n\n";
  std::cout << fmt::format("{:<26}{:>9}{:>9}{:>5}{:>11}{:>7}{:>6}{:>13}{:>7}{:>6}{:>13}{:>6}\n", "model", "params",
                           "state", "thr", "learn st/s", "GB/s", "roof", "frozen st/s", "GB/s", "roof", "infer st/s",
                           "roof");
  for (const ModelSpec& spec : specs) {
    nlohmann::json jm;
    const Topology topo = build_topology(spec);
    const double params = static_cast<double>(topo.predictor_params() + topo.readout_params());
    jm["model"] = spec.name;
    jm["params"] = params;
    std::map<int, double> learn_rate, frozen_rate, learn_frac, frozen_frac;
    int64_t full_state = 0, peak_full = 0, base_full = 0, infer_state = 0, peak_infer = 0, base_infer = 0;
    for (int t : o.threads) {
      // Memory freed by the networks before this one goes back to the system first: a network built on
      // heap pages still resident from the last one added nothing to the RSS (0.0 MB for a second model).
#ifdef __GLIBC__
      malloc_trim(0);
#endif
      base_full = current_rss_bytes();
      const bool reset = reset_peak_rss();
      PairedSpeed L, F, I;
      {
        Network net(spec, 1, t);
        full_state = state_bytes(net);
        set_speed_learning(net, true);
        measure_steps(net, 1, 0.1);  // every buffer touched; the memory figure is taken before the streams run
        if (reset) peak_full = std::max(peak_full, peak_rss_bytes() - base_full);
        // Each figure alternates step runs with samples of the stream it is compared with (measure_paired).
        {
          StreamSampler rmw(StreamKind::kReadModifyWrite, t);
          L = measure_paired(net, rmw, o.repeats, o.seconds);
        }
        set_speed_learning(net, false);
        StreamSampler read(StreamKind::kRead, t);
        F = measure_paired(net, read, o.repeats, o.seconds);
      }
      if (!o.no_inference) {
#ifdef __GLIBC__
        malloc_trim(0);
#endif
        base_infer = current_rss_bytes();
        const bool r2 = reset_peak_rss();
        Network net(spec, 1, t, NetworkOptions{.inference_only = true});
        infer_state = state_bytes(net);
        set_speed_learning(net, false);
        measure_steps(net, 1, 0.1);
        if (r2) peak_infer = std::max(peak_infer, peak_rss_bytes() - base_infer);
        StreamSampler read(StreamKind::kRead, t);
        I = measure_paired(net, read, o.repeats, o.seconds);
      }
      const double rl = L.fraction, rf = F.fraction, ri = o.no_inference ? 0.0 : I.fraction;
      learn_rate[t] = L.steps.steps_per_s;
      frozen_rate[t] = F.steps.steps_per_s;
      learn_frac[t] = rl;
      frozen_frac[t] = rf;
      std::cout << fmt::format("{:<26}{:>8.1f}M{:>7.0f}MB{:>5}{:>11.1f}{:>7.1f}{:>5.0f}%{:>13.1f}{:>7.1f}{:>5.0f}%", spec.name,
                               params * 1e-6, full_state / 1048576.0, t, L.steps.steps_per_s, L.steps.gb_per_s, 100 * rl,
                               F.steps.steps_per_s, F.steps.gb_per_s, 100 * rf);
      if (!o.no_inference) std::cout << fmt::format("{:>13.1f}{:>5.0f}%", I.steps.steps_per_s, 100 * ri);
      std::cout << "\n";
      // How much the rounds moved: the lowest and highest round of each fraction.
      auto spread = [](const PairedSpeed& p) {
        return fmt::format("{:.0f}-{:.0f} %", 100 * p.fraction_min, 100 * p.fraction_max);
      };
      std::cout << fmt::format("{:<26}rounds: learning {}, frozen {}", "", spread(L), spread(F));
      if (!o.no_inference) std::cout << fmt::format(", inference-only {}", spread(I));
      std::cout << "\n" << std::flush;
      nlohmann::json row = {{"threads", t},
                            {"rmw_gb_per_s_paired", L.stream_gb_per_s},
                            {"read_gb_per_s_paired", F.stream_gb_per_s},
                            {"learning_steps_per_s", L.steps.steps_per_s},
                            {"learning_gb_per_s", L.steps.gb_per_s},
                            {"learning_fraction_of_rmw", rl},
                            {"learning_rounds_gb_per_s", L.round_gb_per_s},
                            {"learning_rmw_samples", L.stream_samples},
                            {"frozen_steps_per_s", F.steps.steps_per_s},
                            {"frozen_gb_per_s", F.steps.gb_per_s},
                            {"frozen_fraction_of_read", rf},
                            {"frozen_rounds_gb_per_s", F.round_gb_per_s},
                            {"frozen_read_samples", F.stream_samples}};
      if (!o.no_inference) {
        row["inference_only_steps_per_s"] = I.steps.steps_per_s;
        row["inference_only_fraction_of_read"] = ri;
        row["inference_only_rounds_gb_per_s"] = I.round_gb_per_s;
        row["inference_only_read_samples"] = I.stream_samples;
      }
      jm["runs"].push_back(row);
    }
    jm["state_bytes"] = full_state;
    jm["peak_rss_added_bytes"] = peak_full;
    if (o.threads.size() > 1) {
      const int a = o.threads.front(), b = o.threads.back();
      // What the memory allows: the step rate at the roofline of b threads (its paired stream) over
      // the measured rate at a threads. A ratio below the target is the memory's when it is near this.
      const double lr = learn_rate[b] / learn_rate[a], fr = frozen_rate[b] / frozen_rate[a];
      // The same ratios from alternating short runs of one network at a and b threads (median of the
      // ratio of each consecutive pair): the host's drift, which can move the separate runs above by
      // tens of percent, cancels.
      auto alternating = [&](bool learning) {
        Network net(spec, 1, b);
        set_speed_learning(net, learning);
        measure_steps(net, 1, 0.1);
        std::vector<double> ratios;
        for (int r = 0; r < o.repeats; ++r) {
          net.set_threads(a);
          const double ra = measure_steps(net, 1, o.seconds).steps_per_s;
          net.set_threads(b);
          const double rb = measure_steps(net, 1, o.seconds).steps_per_s;
          if (ra > 0) ratios.push_back(rb / ra);
        }
        std::sort(ratios.begin(), ratios.end());
        return ratios.empty() ? 0.0 : ratios[ratios.size() / 2];
      };
      const double l_alt = alternating(true), f_alt = alternating(false);
      const double l_allowed = learn_frac[b] > 0 ? lr / learn_frac[b] : 0.0;
      const double f_allowed = frozen_frac[b] > 0 ? fr / frozen_frac[b] : 0.0;
      std::cout << fmt::format(
          "  {} vs {} threads: learning {:.2f}x (the {}-thread stream allowed {:.2f}x), frozen {:.2f}x ({:.2f}x); "
          "alternating runs: learning {:.2f}x, frozen {:.2f}x\n",
          b, a, lr, b, l_allowed, fr, f_allowed, l_alt, f_alt);
      jm["thread_scaling"] = {{"threads", {a, b}},
                              {"learning_ratio_alternating", l_alt},
                              {"frozen_ratio_alternating", f_alt},
                              {"learning_ratio", lr},
                              {"learning_ratio_roofline_allows", l_allowed},
                              {"frozen_ratio", fr},
                              {"frozen_ratio_roofline_allows", f_allowed}};
    }
    if (o.phases) {
      // Where a visit's time goes: every phase timed with the clock (about 1 % of a step), one run each.
      const int t = o.threads.front();
      Network net(spec, 1, t);
      std::cout << fmt::format("  phases of a visit ({} thr, % of the visits' time): input / readout+W1 training / "
                               "W0 pass / after W0 / publish; visits as % of the run's worker time\n", t);
      for (const bool learning : {true, false}) {
        set_speed_learning(net, learning);
        measure_steps(net, 1, 0.1);
        net.set_phase_timing(true);
        const auto start = std::chrono::steady_clock::now();
        measure_steps(net, 1, 4 * o.seconds);
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        const Network::PhaseSeconds p = net.phase_seconds();
        net.set_phase_timing(false);
        // The phases tile each visit; what is left of the workers' time is the pool and the end of the step.
        const double v = p.visits > 0 ? p.visits : 1.0;
        const double worker_seconds = t * wall;
        const double in_visits = worker_seconds > 0 ? p.visits / worker_seconds : 0.0;
        std::cout << fmt::format("    {:<9}{:>6.1f}{:>6.1f}{:>6.1f}{:>6.1f}{:>6.1f};{:>6.1f}\n",
                                 learning ? "learning" : "frozen", 100 * p.input / v, 100 * p.train_small / v,
                                 100 * p.w0 / v, 100 * p.after_w0 / v, 100 * p.publish / v, 100 * in_visits);
        jm["phases"]["threads"] = t;
        jm["phases"][learning ? "learning" : "frozen"] = {
            {"input", p.input / v},       {"readout_w1_training", p.train_small / v}, {"w0_pass", p.w0 / v},
            {"after_w0", p.after_w0 / v}, {"publish", p.publish / v},                 {"visit_seconds", p.visits},
            {"visits_of_worker_time", in_visits}};
      }
    }
    std::cout << fmt::format("  steps/s x params (learning, {} thr): {:.2f} G\n", o.threads.front(),
                             learn_rate[o.threads.front()] * params * 1e-9);
    if (peak_full > 0) {
      std::cout << fmt::format("  memory: state {:.1f} MB; peak RSS added by the network {:.1f} MB ({:.2f}x state)",
                               full_state / 1e6, peak_full / 1e6, static_cast<double>(peak_full) / full_state);
      if (!o.no_inference && peak_infer > 0)
        std::cout << fmt::format("; inference only: state {:.1f} MB, peak added {:.1f} MB", infer_state / 1e6,
                                 peak_infer / 1e6);
      std::cout << "\n";
      jm["inference_state_bytes"] = infer_state;
      jm["inference_peak_rss_added_bytes"] = peak_infer;
    }
    J["models"].push_back(jm);
  }
  // The whole process: the `pvm` executable maps OpenCV, FFmpeg and the rest of its libraries at start,
  // whatever the subcommand; bench/bench_step (the network only) measures the model's own process.
  const RssParts parts = current_rss_parts();
  std::cout << fmt::format("\nprocess peak RSS {:.1f} MB; resident now {:.1f} MB private, {:.1f} MB of the "
                           "executable and its shared libraries (bench_step's BM_Memory: a process that holds "
                           "only the network)\n",
                           peak_rss_bytes() / 1e6, parts.anon_bytes / 1e6, parts.file_bytes / 1e6);
  J["process_peak_rss_bytes"] = peak_rss_bytes();
  J["process_rss_anon_bytes"] = parts.anon_bytes;
  J["process_rss_file_bytes"] = parts.file_bytes;
  if (!o.json_out.empty()) {
    // Whole or not at all (pending_file.h).
    PendingFile file(o.json_out);
    std::ofstream f(file.path());
    f << J.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
    f.close();
    if (!f) throw UsageError("cannot write --json " + o.json_out + " — choose a writable path");
    file.commit();
  }
  return 0;
}

}  // namespace

void add_speed_commands(CLI::App& app, std::vector<Subcommand>& out) {
  auto o = std::make_shared<SpeedOptions>();
  auto* sub = app.add_subcommand("bench-speed",
                                 "Measure training and inference speed against this machine's memory roofline: "
                                 "stream bandwidths, steps/s learning / frozen / inference-only, fraction of the "
                                 "roofline, thread scaling, memory (docs/performance.md)");
  sub->add_option("--model", o->models, "model spec or model_zoo name; repeatable (default paper_green_ball)");
  auto* hidden = add_integer_option(sub, "--hidden", o->hidden,
                                    "override hidden_block_size (e.g. 10: paper_green_ball with 3.3x the parameters)");
  add_integer_option(sub, "--threads", o->threads,
                     "thread counts to measure, e.g. --threads 1 2 (default: 1 and all cores)")
      ->delimiter(',');
  sub->add_option("--seconds", o->seconds,
                  "seconds of each timed run, and of each stream sample between runs (default 0.25)");
  add_integer_option(sub, "--repeats", o->repeats,
                     "rounds per figure (a timed run between two stream samples); medians are reported (default 12)");
  sub->add_option("--kernels", o->kernels, "kernel implementation: avx512 or portable (default: the best available)");
  sub->add_flag("--no-inference", o->no_inference, "skip the inference-only (no momenta) runs");
  sub->add_flag("--phases", o->phases,
                "also time each phase of a unit's visit (input, readout/W1 training, W0 pass, after W0, publish) "
                "at the first thread count, learning and frozen");
  sub->add_option("--json", o->json_out, "also write the figures as JSON to this file");
  out.push_back({sub, [o, hidden] {
                   o->hidden_given = hidden->count() > 0;
                   return run_speed(*o);
                 }});
}

}  // namespace pvm
