// `pvm experiment exp1|exp2 --config FILE`: the paper's Experiments 1 and 2 end to end — train (with
// snapshots at the listed steps), benchmark every snapshot on the test set with all trackers, report.
#include "cmd_experiment.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cmd_tracking.h"
#include "pvm/json_limits.h"
#include "pvm/errors.h"
#include "pvm/trainer.h"

namespace fs = std::filesystem;

namespace pvm {

namespace {

struct Config {
  std::string path;
  fs::path base;  // relative paths are relative to the config file's folder
  nlohmann::json j;

  std::string resolve(const std::string& p) const {
    fs::path q(p);
    return q.is_absolute() ? q.string() : (base / q).lexically_normal().string();
  }
  [[noreturn]] void fail(const std::string& key, const std::string& why) const {
    throw UsageError(path + ": key '" + key + "': " + why + " — see docs/experiments.md");
  }
  const nlohmann::json& need(const std::string& key) const {
    if (!j.contains(key)) fail(key, "is required");
    return j[key];
  }
  std::vector<std::string> paths(const std::string& key) const {
    const auto& v = need(key);
    if (!v.is_array() || v.empty()) fail(key, "must be a non-empty list of paths");
    std::vector<std::string> out;
    for (const auto& e : v) {
      if (!e.is_string()) fail(key, "must hold strings");
      out.push_back(resolve(e.get<std::string>()));
    }
    return out;
  }
  std::vector<int64_t> steps(const std::string& key) const {
    const auto& v = need(key);
    if (!v.is_array() || v.empty()) fail(key, "must be a non-empty list of step counts");
    std::vector<int64_t> out;
    for (const auto& e : v) {
      if (!e.is_number_integer() || e.get<int64_t>() <= 0) fail(key, "must hold positive integers");
      out.push_back(e.get<int64_t>());
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  }
  template <class T>
  T get(const std::string& key, T dflt) const {
    if (!j.contains(key)) return dflt;
    try {
      return j[key].get<T>();
    } catch (const nlohmann::json::exception&) {
      fail(key, "has the wrong type");
    }
  }
};

Config load_config(const std::string& path, const std::set<std::string>& allowed) {
  std::ifstream in(path);
  if (!in) throw UsageError(path + ": cannot read the experiment config — check the path");
  Config c;
  c.path = path;
  c.base = fs::absolute(path).parent_path();
  try {
    c.j = parse_json(in);
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(path + ": malformed JSON (" + std::string(e.what()) + ") — fix the syntax");
  }
  if (!c.j.is_object()) throw UsageError(path + ": an experiment config must be a JSON object");
  for (auto& [k, v] : c.j.items()) {
    (void)v;
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw UsageError(path + ": unknown key '" + k + "' — the keys are: " + list);
    }
  }
  return c;
}

// The model spec of the experiment: the zoo file plus "model_overrides", written beside the results.
std::string write_model(const Config& c, const fs::path& out) {
  const std::string model = c.resolve(c.need("model").get<std::string>());
  std::ifstream in(model);
  if (!in) c.fail("model", "cannot read " + model);
  nlohmann::json m;
  try {
    m = parse_json(in);
  } catch (const nlohmann::json::exception& e) {
    c.fail("model", model + " is not a model spec: malformed JSON (" + std::string(e.what()) + ")");
  }
  if (c.j.contains("model_overrides")) {
    if (!c.j["model_overrides"].is_object()) c.fail("model_overrides", "must be an object of model-spec keys");
    for (auto& [k, v] : c.j["model_overrides"].items()) m[k] = v;
  }
  if (!m.contains("name")) m["name"] = fs::path(model).stem().string();
  const std::string path = (out / "model.json").string();
  std::ofstream(path) << m.dump(2) << "\n";
  return path;
}

std::string snapshot_name(int64_t step, int64_t last, const fs::path& dir) {
  return (dir / (step == last ? std::string("final.pvm") : fmt::format("snapshot_{:010d}.pvm", step))).string();
}

BenchOptions bench_options(const Config& c, const fs::path& out) {
  BenchOptions b;
  b.data = c.paths("test");
  b.out_dir = out.string();
  b.protocol = c.get<std::string>("protocol", "pvm");
  b.resolution = c.get<int>("resolution", 96);
  b.settle = c.get<int>("settle", 0);
  b.jobs = c.get<int>("jobs", 2);
  b.seed = c.get<uint64_t>("seed", 1);
  b.reference_baselines = c.get<bool>("reference_baselines", false);
  return b;
}

void check_exit(int code, const std::string& what) {
  if (code != 0) throw Error(what + " stopped with exit code " + std::to_string(code));
}

// Experiments are long: a stage whose final snapshot exists is reused, so a stopped experiment is
// continued by running the same command again (delete the stage's folder to redo it).
int run_stage(const TrainOptions& t, const std::string& what) {
  const fs::path fin = fs::path(t.out_dir) / "final.pvm";
  if (fs::exists(fin)) {
    std::printf("   (reusing %s: %s exists)\n", what.c_str(), fin.c_str());
    return 0;
  }
  return run_train(t);
}

}  // namespace

int cmd_experiment(const std::string& kind, const std::string& config_path, const std::string& out_override) {
  const std::set<std::string> common = {"model", "model_overrides", "seed", "threads", "snapshots", "test",
                                        "trackers", "settle", "protocol", "resolution", "jobs", "out",
                                        "reference_baselines", "description"};
  std::set<std::string> allowed = common;
  if (kind == "exp1") {
    allowed.insert({"train", "supervised_rate"});
  } else if (kind == "exp2") {
    allowed.insert({"pretrain", "prime", "prime_rates", "prime_steps"});
  } else {
    throw UsageError("unknown experiment '" + kind + "' — use exp1 (supervised end to end) or exp2 (unsupervised "
                     "pretraining, then readout-only priming)");
  }
  const Config c = load_config(config_path, allowed);
  const fs::path out = out_override.empty()
                           ? fs::path(c.j.contains("out") ? c.resolve(c.get<std::string>("out", ""))
                                                          : "runs/" + kind + "_" + fs::path(config_path).stem().string())
                           : fs::path(out_override);
  fs::create_directories(out);
  const std::vector<int64_t> snaps = c.steps("snapshots");
  const int64_t last = snaps.back();
  const std::string baselines = c.get<std::string>("trackers", "csrt,kcf,mil,tld,null,center,gt_perturbed,hs,uv");
  const std::string model = write_model(c, out);

  TrainOptions t;
  t.seed = c.get<uint64_t>("seed", 1);
  t.threads = c.get<int>("threads", 0);
  t.snapshot_every = last + 1;
  t.snapshot_at = snaps;
  t.log_every = std::max<int64_t>(1, std::min<int64_t>(1000, last / 20));
  t.quiet = true;

  if (kind == "exp1") {
    std::printf("== Experiment 1: supervised training of %s to %lld steps\n", model.c_str(), static_cast<long long>(last));
    t.model_path = model;
    t.data = c.paths("train");
    t.steps = last;
    t.supervised = true;
    t.supervised_rate_override = c.get<double>("supervised_rate", -1.0);
    t.out_dir = (out / "train").string();
    check_exit(run_stage(t, "training"), "training");
    BenchOptions b = bench_options(c, out / "bench");
    b.trackers = baselines;
    for (int64_t s : snaps) b.trackers += ",pvm:" + snapshot_name(s, last, out / "train");
    std::printf("\n== benchmarking %zu snapshot(s) and the baselines\n", snaps.size());
    return cmd_bench(b);
  }

  // Experiment 2.
  std::printf("== Experiment 2: unsupervised pretraining of %s to %lld steps\n", model.c_str(),
              static_cast<long long>(last));
  t.model_path = model;
  t.data = c.paths("pretrain");
  t.steps = last;
  t.out_dir = (out / "pretrain").string();
  check_exit(run_stage(t, "pretraining"), "pretraining");
  std::vector<double> rates = c.get<std::vector<double>>("prime_rates", {0.001, 0.0005, 0.0002});
  if (rates.empty()) c.fail("prime_rates", "must list at least one rate");
  const int64_t prime_steps = c.get<int64_t>("prime_steps", 100000);
  const std::vector<std::string> prime_data = c.paths("prime");
  int code = 0;
  for (size_t ri = 0; ri < rates.size(); ++ri) {
    const double r = rates[ri];
    BenchOptions b = bench_options(c, out / fmt::format("bench_rate_{}", r));
    b.trackers = ri == 0 ? baselines : "";
    for (int64_t s : snaps) {
      TrainOptions p;
      p.resume_path = snapshot_name(s, last, out / "pretrain");
      p.prime = true;
      p.supervised = true;
      p.supervised_rate_override = r;
      p.data = prime_data;
      p.steps = prime_steps;
      p.threads = t.threads;
      p.snapshot_every = prime_steps + 1;
      p.log_every = t.log_every;
      p.quiet = true;
      p.out_dir = (out / fmt::format("prime_rate_{}_from_{:010d}", r, s)).string();
      std::printf("\n== priming the readout of the step-%lld snapshot at rate %g for %lld steps\n",
                  static_cast<long long>(s), r, static_cast<long long>(prime_steps));
      check_exit(run_stage(p, "priming"), "priming");
      if (!b.trackers.empty()) b.trackers += ",";
      b.trackers += "pvm:";
      b.trackers += p.out_dir;
      b.trackers += "/final.pvm";
    }
    std::printf("\n== benchmarking rate %g\n", r);
    code = std::max(code, cmd_bench(b));
  }
  return code;
}

}  // namespace pvm
