// The `pvm` command line: subcommands over the library (info, train).
#include <csignal>
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "pvm/errors.h"
#include "pvm/network_snapshot.h"
#include "pvm/snapshot_file.h"
#include "pvm/spec.h"
#include "pvm/topology.h"
#include "pvm/trainer.h"
#include "topology/topology_report.h"

namespace {

int cmd_info(const std::string& path, bool json) {
  if (pvm::looks_like_snapshot(path)) {
    nlohmann::json s = pvm::snapshot_summary(path);
    if (json) {
      std::cout << s.dump(2) << "\n";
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
    if (s["run"].contains("data")) std::cout << "data          " << s["run"]["data"].dump() << "\n";
    if (s["run"].contains("frames_delivered"))
      std::cout << "frames read   " << s["run"]["frames_delivered"] << "\n";
    return 0;
  }
  pvm::ModelSpec spec = pvm::load_spec(path);
  pvm::Topology topo = pvm::build_topology(spec);
  if (json) {
    std::cout << pvm::topology_report_json(spec, topo).dump(2) << "\n";
  } else {
    std::cout << pvm::format_topology_table(spec, topo);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // A write past the file-size limit then fails with EFBIG and is reported like a full disk, instead
  // of killing the process with a core dump.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"pvm — Predictive Vision Model: build, train and inspect PVMs (Piekniewski et al. 2016)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string(PVM_VERSION) + " (" + PVM_GIT_VERSION + ")");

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
  train->add_option("--steps", topt.steps, "number of steps to run now")->required();
  train->add_option("--threads", topt.threads, "worker threads (default: all cores); results do not depend on it");
  train->add_option("--seed", topt.seed, "seed of the initial weights (default 1)");
  train->add_option("--out", topt.out_dir, "output folder for snapshots and train_log.csv (default runs/train)");
  train->add_option("--snapshot-every", topt.snapshot_every, "write a snapshot every K steps (default 100000)");
  train->add_option("--log-every", topt.log_every, "log (CSV, plain progress lines) every K steps (default 1000)");
  train->add_flag("--frozen", topt.frozen, "run with learning frozen: forward passes and features only");
  train->add_flag("--no-progress", no_progress, "no progress bar or progress lines");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (*info) return cmd_info(info_path, info_json);
    if (*train) {
      topt.progress = !no_progress;
      return pvm::run_train(topt);
    }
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
