// The `pvm` command line: subcommands over the library (info, train, bench, track, data, experiment; the
// others are added by the cmd_*.cpp files through commands.h).
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "pvm/errors.h"
#include "pvm/network_snapshot.h"
#include "pvm/serve.h"
#include "pvm/snapshot_file.h"
#include "pvm/spec.h"
#include "pvm/topology.h"
#include "pvm/trainer.h"
#include "topology/topology_report.h"
#include "cmd_experiment.h"
#include "commands.h"
#include "cmd_tracking.h"

namespace {

int cmd_info(const std::string& path, bool json) {
  // By content, or by name: a missing or truncated .pvm is reported as a snapshot, not as a model spec.
  if (pvm::looks_like_snapshot(path) || std::filesystem::path(path).extension() == ".pvm") {
    nlohmann::json s = pvm::snapshot_summary(path);
    if (json) {
      std::cout << s.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
      return 0;
    }
    std::cout << "snapshot      " << path << "\n"
              << "model         " << s["model"].get<std::string>() << " (" << s["preset"].get<std::string>()
              << " preset), " << s["units"] << " units, " << s["predictor_params"] << " predictor + "
              << s["readout_params"] << " readout parameters\n"
              << "step          " << s["step"] << "\n"
              << "seed          " << s["seed"] << "\n"
              << "learning      " << s["learning"].dump() << "\n"
              << "state hash    " << s["state_hash"].get<std::string>() << "  (weights+momenta "
              << s["params_hash"].get<std::string>() << ")\n"
              << "written by    pvm " << s["code_version"].get<std::string>() << "\n";
    if (s["run"].contains("data")) std::cout << "data          " << s["run"]["data"].dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
    if (s["run"].contains("frames_delivered"))
      std::cout << "frames read   " << s["run"]["frames_delivered"] << "\n";
    // The runs it continues (resumed snapshots): up to which step, on what data, by which build.
    if (s["run"].contains("history") && s["run"]["history"].is_array())
      for (const auto& h : s["run"]["history"])
        if (h.is_object())
          std::cout << "earlier run   to step " << h.value("until_step", int64_t{0}) << " on "
                    << h.value("data", nlohmann::json::array()).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                    << (h.value("supervised", false) ? " (supervised)" : "")
                    << (h.value("prime", false) ? " (priming)" : "") << ", pvm " << h.value("code_version", std::string("?"))
                    << "\n";
    return 0;
  }
  pvm::ModelSpec spec = pvm::load_spec(path);
  pvm::Topology topo = pvm::build_topology(spec);
  if (json) {
    std::cout << pvm::topology_report_json(spec, topo).dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  } else {
    std::cout << pvm::format_topology_table(spec, topo);
  }
  return 0;
}

}  // namespace

// A TCP port: 0 (any free one) .. 65535 (a negative one meant "no server", silently).
const CLI::Validator kPortCheck(
    [](std::string& v) {
      int p = -1;
      bool out_of_range = false;
      if (v.empty()) return std::string();  // named as an empty value after parsing
      if (!pvm::parse_whole_number(v, p, out_of_range) || p < 0 || p > 65535)
        return v + " is not a port — give 0 (any free port) or 1..65535";
      v = std::to_string(p);  // in plain digits: CLI11 read "010" as 8
      return std::string();
    },
    "PORT", pvm::kWholeNumberCheck);

namespace pvm {

std::string unchecked_integer_option(CLI::App& app) {
  for (CLI::Option* o : app.get_options()) {
    const std::string type = o->get_type_name();
    const std::string base = type.substr(0, type.find(':'));
    if (base != "INT" && base != "UINT") continue;
    bool checked = false;
    try {
      checked = o->get_validator(kWholeNumberCheck)->get_modifying();  // ->check would keep "010" for CLI11
    } catch (const CLI::OptionNotFound&) {
    }
    if (!checked) return (app.get_parent() ? app.get_name() + " " : std::string()) + o->get_name();
  }
  for (CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; }))
    if (std::string u = unchecked_integer_option(*s); !u.empty())
      return (app.get_parent() ? app.get_name() + " " : std::string()) + u;
  return "";
}

}  // namespace pvm

int main(int argc, char** argv) {
  // A write past the file-size limit then fails with EFBIG and is reported like a full disk, instead
  // of killing the process with a core dump.
  std::signal(SIGXFSZ, SIG_IGN);
  // pvm reports every failure in one line of its own; OpenCV's log lines (a camera that does not open,
  // a writer that fails) only came before it. PVM_OPENCV_LOG=1 brings them back.
  // FFmpeg's own lines ("moov atom not found", "Invalid NAL unit size") likewise: OpenCV's FFmpeg
  // backend sets FFmpeg's log level from OPENCV_FFMPEG_LOGLEVEL when it first opens a file.
  if (!std::getenv("PVM_OPENCV_LOG")) {
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    ::setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", 0);  // AV_LOG_QUIET, unless the user set a level
  }
  CLI::App app{"pvm — Predictive Vision Model: build, train and inspect PVMs (Piekniewski et al. 2016)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string(PVM_VERSION) + " (" + pvm::git_version() + ")");

  std::string info_path;
  bool info_json = false;
  auto* info = app.add_subcommand("info", "Describe a model spec (per-layer table of units, sizes, parameters, "
                                          "bytes, multiply-adds) or a snapshot (metadata and state hash)");
  info->add_option("PATH", info_path, "model spec (.json) or snapshot (.pvm)")->required();
  info->add_flag("--json", info_json, "print the same as JSON");

  pvm::TrainOptions topt;
  bool no_progress = false;
  auto* train = app.add_subcommand("train", "Train a PVM online, unsupervised, on video (prediction of the next frame)");
  train->add_option("--model", topt.model_path, "model spec JSON for a new model (see model_zoo/)");
  train->add_option("--resume", topt.resume_path, "snapshot to continue from, bit-exactly");
  train->add_option("--data", topt.data,
                    "frame source: video file, image folder, image, or camera:N; repeat for a list played in order "
                    "and cycled (default with --resume: the snapshot's list)");
  pvm::add_integer_option(train, "--steps", topt.steps, "number of steps to run now")->required();
  pvm::add_integer_option(train, "--threads", topt.threads,
                          "worker threads (default: all cores); results do not depend on it");
  auto* train_seed =
      train->add_option("--seed", topt.seed, "seed of the initial weights (default 1)")->transform(pvm::kSeedCheck);
  train->add_option("--out", topt.out_dir, "output folder for snapshots and train_log.csv (default runs/train)");
  auto* snapshot_every =
      pvm::add_integer_option(train, "--snapshot-every", topt.snapshot_every,
                              "write a snapshot every K steps (default 100000; a resumed run keeps its snapshot's)");
  auto* log_every = pvm::add_integer_option(train, "--log-every", topt.log_every,
                                            "log (CSV, plain progress lines) every K steps (default 1000; a resumed "
                                            "run keeps its snapshot's)");
  train->add_flag("--frozen", topt.frozen, "run with learning frozen: forward passes and features only");
  auto* supervised_flag = train->add_flag("--supervised,!--no-supervised", topt.supervised,
                  "train the readouts too, on labeled sequences (--data: OTB, VOT, TLD, zip export, CSV or pvm "
                  "format): Experiment 1 with a new model, the predictor learning as its schedule says (a resumed run "
                  "goes on as its snapshot's did: --no-supervised trains a supervised one on without the labels)");
  auto* supervised_rate = train->add_option("--supervised-rate", topt.supervised_rate_override,
                                            "readout learning rate (default: the spec's supervised_rate)");
  train->add_flag("--prime", topt.prime,
                  "with --resume and --supervised: Experiment 2 priming, the predictor frozen for good and only the "
                  "readouts learning");
  train->add_flag("--no-progress", no_progress, "no progress bar or progress lines");
  pvm::ServeOptions sopt;
  train->add_option("--console", sopt.console_port,
                    "open a line-based TCP console on PORT (nc/telnet; `help` lists the commands; 0 = any free port)")
      ->transform(kPortCheck);
  train->add_option("--dashboard", sopt.dashboard_port,
                    "serve a live web dashboard on PORT (panels, error curves, command buttons; 0 = any free port)")
      ->transform(kPortCheck);
  auto* train_listen = train->add_option("--listen", sopt.listen,
                    "address the console and dashboard listen on (default 127.0.0.1; another address needs a token)");
  auto* train_token = train->add_option("--token", sopt.token,
                    "token required on every console connection and dashboard request (generated and printed for a "
                    "non-local --listen when not given)");

  pvm::BenchOptions bopt;
  auto* bench = app.add_subcommand("bench", "Benchmark trackers on labeled sequences (PVM_SPEC.md §6): per-sequence "
                                            "results, summary CSV/JSON, HTML report with plots, PNGs");
  bench->add_option("--trackers", bopt.trackers,
                    "comma-separated: pvm:SNAPSHOT, csrt, kcf, mil, tld, medianflow, mosse, boosting, null, center, "
                    "gt_perturbed, gt, hs, uv, recorded:NAME (NAME.txt beside each sequence)")
      ->required();
  bench->add_option("--data", bopt.data, "labeled sequence or dataset folder (OTB, VOT, TLD, zip, CSV, pvm); repeatable")
      ->required();
  bench->add_option("--out", bopt.out_dir, "output folder (default runs/bench)");
  bench->add_option("--protocol", bopt.protocol, "pvm (the paper's: 96x96, presence counts) or otb (one-pass evaluation)");
  pvm::add_integer_option(bench, "--resolution", bopt.resolution,
                          "benchmark resolution for --protocol pvm (default 96)");
  pvm::add_integer_option(bench, "--settle", bopt.settle,
                          "PVM settle steps per frame (default: the snapshot's spec: paper 4, reference 1)");
  pvm::add_integer_option(bench, "--jobs", bopt.jobs, "trackers run in parallel (default 2)");
  bench->add_flag("--reference-baselines", bopt.reference_baselines,
                  "center tracker 20% and the reference's perturbed GT instead of the paper's 10% / ±40%");
  bench->add_flag("--videos", bopt.videos, "also write an annotated video per sequence (GT and every tracker's box)");
  bench->add_option("--seed", bopt.seed, "seed of randomized baselines (default 1)")->transform(pvm::kSeedCheck);

  pvm::TrackOptions kopt;
  auto* track = app.add_subcommand("track", "Track with a trained PVM on any video or camera");
  track->add_option("--snapshot", kopt.snapshot, "trained snapshot (.pvm)")->required();
  track->add_option("--data", kopt.data, "video file, image folder or camera:N")->required();
  track->add_option("--out", kopt.out_csv, "write boxes (native pixels) as CSV: frame,x,y,w,h,score");
  track->add_option("--video", kopt.out_video, "write an MP4 with the heatmap overlay and the box");
  pvm::add_integer_option(track, "--settle", kopt.settle, "settle steps per frame (default: the spec's)");
  pvm::add_integer_option(track, "--resolution", kopt.resolution, "tracking resolution (default 96)");
  pvm::add_integer_option(track, "--max-frames", kopt.max_frames,
                          "stop after N frames (default: all; a camera runs until stopped)");
  pvm::ServeOptions ksopt;
  track->add_option("--dashboard", ksopt.dashboard_port,
                    "serve the live dashboard on PORT (panels, heatmaps, tracking box; pause/step/finish; 0 = any free port)")
      ->transform(kPortCheck);
  track->add_option("--console", ksopt.console_port, "open the TCP console on PORT (run control and `get`; 0 = any free port)")
      ->transform(kPortCheck);
  auto* track_listen = track->add_option("--listen", ksopt.listen, "address for --dashboard/--console (default 127.0.0.1; another needs a token)");
  auto* track_token = track->add_option("--token", ksopt.token, "token for --dashboard/--console (generated for a non-local --listen)");

  std::vector<std::string> check_paths;
  auto* data = app.add_subcommand("data", "Dataset tools");
  data->require_subcommand(1);
  auto* check = data->add_subcommand("check", "Validate labeled sequences: frame count vs labels, boxes outside the "
                                              "image, empty or inverted boxes, unreadable frames");
  check->add_option("PATH", check_paths, "sequence or dataset folders")->required();

  std::string exp_kind, exp_config, exp_out;
  auto* experiment = app.add_subcommand(
      "experiment", "Run Experiment 1 (supervised end to end) or 2 (unsupervised pretraining, then readout-only "
                    "priming): train with snapshots at the listed steps, benchmark every snapshot with all trackers, "
                    "write the report (docs/experiments.md)");
  experiment->add_option("KIND", exp_kind, "exp1 or exp2")->required();
  experiment->add_option("--config", exp_config, "experiment config JSON (see experiments/)")->required();
  experiment->add_option("--out", exp_out, "output folder (default: the config's \"out\", or runs/KIND_CONFIG)");

  std::vector<pvm::Subcommand> more;
  pvm::add_sim_commands(app, more);
  pvm::add_serve_commands(app, more);
  pvm::add_speed_commands(app, more);
  // An integer option without whole_number_check would be clamped or wrapped round by CLI11 again.
  if (const std::string o = pvm::unchecked_integer_option(app); !o.empty()) {
    std::fprintf(stderr,
                 "pvm: internal error: pvm %s reads an integer without the transform pvm::whole_number_check — "
                 "please report it\n",
                 o.c_str());
    return 3;
  }

  // An unknown word where a subcommand is expected is named (CLI11 would only say that one is required).
  std::string path = "pvm";  // the subcommand given ("pvm synth"), for the help hint of a parse error
  {
    CLI::App* cur = &app;
    for (int i = 1; i < argc && argv[i][0] != '-'; ++i) {
      const auto subs = cur->get_subcommands([](const CLI::App*) { return true; });
      if (subs.empty()) break;
      CLI::App* next = nullptr;
      std::string names;
      for (CLI::App* s : subs) {
        if (s->get_name() == argv[i]) next = s;
        names += (names.empty() ? "" : ", ") + s->get_name();
      }
      if (!next) {
        std::fprintf(stderr, "%s: '%s' is not a subcommand — give one of %s (%s --help says what each does)\n",
                     path.c_str(), argv[i], names.c_str(), path.c_str());
        return 2;
      }
      cur = next;
      path += " " + next->get_name();
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version: CLI11 prints them. Any other parse error is one line in pvm's own form
    // ("pvm: ..."), as every other usage error, and exits 2.
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "pvm: %s — %s --help lists the options\n", e.what(), path.c_str());
    return 2;
  }
  // An option given an empty value ("--out ''", often an unset shell variable) names nothing: refused
  // rather than read as "not given".
  for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; })) {
    std::vector<const CLI::App*> apps = {s};
    for (const CLI::App* sub : s->get_subcommands([](const CLI::App*) { return true; })) apps.push_back(sub);
    for (const CLI::App* a : apps) {
      if (!a->parsed()) continue;
      const std::string name = a == s ? s->get_name() : s->get_name() + " " + a->get_name();
      for (const CLI::Option* o : a->get_options()) {
        if (o->count() == 0 || o->get_items_expected_max() == 0) continue;
        for (const std::string& v : o->results()) {
          if (v.empty()) {
            std::fprintf(stderr, "pvm %s: %s was given an empty value — give a value, or leave the option out\n",
                         name.c_str(), o->get_name().c_str());
            return 2;
          }
        }
      }
    }
  }
  try {
    // --listen and --token only say how the console and dashboard listen: alone they did nothing.
    auto serve_options_need_a_server = [](CLI::Option* listen, CLI::Option* token, const pvm::ServeOptions& s) {
      if (s.console_port >= 0 || s.dashboard_port >= 0) return;
      if (listen->count() > 0 || token->count() > 0)
        throw pvm::UsageError(std::string(listen->count() > 0 ? "--listen" : "--token") +
                              " sets how the console and the dashboard listen, and neither is open: add --console PORT "
                              "or --dashboard PORT, or drop it");
    };
    if (*train) serve_options_need_a_server(train_listen, train_token, sopt);
    if (*track) serve_options_need_a_server(track_listen, track_token, ksopt);
    // A model-zoo name for a spec that is not a file (pvm info paper_green_ball), as bench-speed takes.
    auto zoo_or_path = [](const std::string& arg) {
      std::error_code ec;
      if (arg.empty() || std::filesystem::exists(arg, ec)) return arg;
      const std::string zoo = pvm::find_zoo_model(arg);
      return zoo.empty() ? arg : zoo;
    };
    if (*info) return cmd_info(zoo_or_path(info_path), info_json);
    if (*bench) return pvm::cmd_bench(bopt);
    if (*experiment) return pvm::cmd_experiment(exp_kind, exp_config, exp_out);
    if (*track)
      return ksopt.dashboard_port >= 0 || ksopt.console_port >= 0 ? pvm::cmd_track_served(kopt, ksopt)
                                                                   : pvm::cmd_track(kopt);
    if (*check) return pvm::cmd_data_check(check_paths);
    for (const auto& c : more)
      if (*c.sub) return c.run();
    if (*train) {
      if (train_seed->count() > 0 && !topt.resume_path.empty())
        throw pvm::UsageError("--seed sets the initial weights of a new model; a resumed one keeps its own (pvm info "
                              "SNAPSHOT shows it): drop --seed");
      if (supervised_rate->count() > 0 && !topt.supervised)
        throw pvm::UsageError("--supervised-rate sets the readout learning rate of --supervised training: add "
                              "--supervised (and labeled --data), or drop --supervised-rate");
      if (topt.frozen && topt.supervised)
        throw pvm::UsageError("--frozen turns all learning off, so --supervised would teach nothing: drop one of them");
      if (supervised_rate->count() > 0 &&
          !(std::isfinite(topt.supervised_rate_override) && topt.supervised_rate_override >= 0))
        throw pvm::UsageError(fmt::format("--supervised-rate {}: give a learning rate >= 0, e.g. 0.00001",
                                          topt.supervised_rate_override));
      if (topt.threads < 0)
        throw pvm::UsageError("--threads " + std::to_string(topt.threads) +
                              ": give a number of worker threads >= 1 (0, or leave it out, for all cores)");
      topt.progress = !no_progress;
      topt.snapshot_every_given = snapshot_every->count() > 0;
      topt.log_every_given = log_every->count() > 0;
      topt.supervised_given = supervised_flag->count() > 0;
      topt.model_path = zoo_or_path(topt.model_path);
      return pvm::run_train_served(topt, sopt);
    }
  } catch (const pvm::Interrupted& e) {
    std::fprintf(stderr, "pvm: %s\n", e.what());
    return 128 + e.signal();
  } catch (const pvm::UsageError& e) {
    std::fprintf(stderr, "pvm: %s\n", e.what());
    return 2;
  } catch (const pvm::Error& e) {
    std::fprintf(stderr, "pvm: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pvm: internal error: %s — please report it\n", e.what());
    return 3;
  }
  return 0;
}
