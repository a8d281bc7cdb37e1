// `pvm experiment exp1|exp2 --config FILE`: the paper's Experiments 1 and 2 end to end — train (with
// snapshots at the listed steps), benchmark every snapshot on the test set with all trackers, report.
#include "cmd_experiment.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <xxhash.h>
#include <nlohmann/json.hpp>

#include "cmd_tracking.h"
#include "pvm/data_fingerprint.h"
#include "pvm/dataset.h"
#include "pvm/errors.h"
#include "pvm/out_lock.h"
#include "pvm/stop_signals.h"
#include "pvm/frames.h"
#include "pvm/json_limits.h"
#include "pvm/network_snapshot.h"
#include "pvm/spec.h"
#include "pvm/tracker.h"
#include "pvm/trainer.h"

namespace fs = std::filesystem;

namespace pvm {

namespace {

constexpr const char* kDefaultTrackers = "csrt,kcf,mil,tld,null,center,gt_perturbed,hs,uv";

struct Config {
  std::set<std::string> seen;  // top-level keys while parsing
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
      std::error_code ec;
      if (!out.back().empty() && out.back().rfind("camera:", 0) != 0 && !fs::exists(out.back(), ec))
        fail(key, out.back() + " does not exist");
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
  // An integer key in [lo, hi].
  int64_t integer(const std::string& key, int64_t dflt, int64_t lo, int64_t hi) const {
    if (!j.contains(key)) return dflt;
    const auto& v = j[key];
    if (!v.is_number_integer()) fail(key, "must be a whole number");
    const int64_t x = v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)
                          ? INT64_MAX
                          : v.get<int64_t>();
    if (x < lo || x > hi) fail(key, fmt::format("{} is outside {}..{}", x, lo, hi));
    return x;
  }
  // A learning rate: a finite number >= 0.
  static double rate(const Config& c, const std::string& key, const nlohmann::json& v) {
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0)
      c.fail(key, "must hold learning rates, finite numbers >= 0 (e.g. 0.0005)");
    return v.get<double>();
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
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw UsageError(path + ": " + (fs::exists(path, ec) ? "is not a file" : "does not exist") +
                     " — give the experiment config JSON (see experiments/)");
  std::ifstream in(path);
  if (!in) throw UsageError(path + ": cannot read the experiment config — check its permissions");
  Config c;
  c.path = path;
  c.base = fs::absolute(path).parent_path();
  std::string duplicate, top;
  std::set<std::string> override_keys;
  try {
    c.j = nlohmann::json::parse(in, [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
      check_json_depth(depth, event);
      if (event == nlohmann::json::parse_event_t::key && depth == 1 && parsed.is_string()) {
        top = parsed.get<std::string>();
        if (duplicate.empty() && !c.seen.insert(top).second) duplicate = top;
      }
      // The model's own keys too: the last of two would silently win.
      if (event == nlohmann::json::parse_event_t::key && depth == 2 && top == "model_overrides" &&
          parsed.is_string() && duplicate.empty() && !override_keys.insert(parsed.get<std::string>()).second)
        duplicate = "model_overrides." + parsed.get<std::string>();
      return true;
    });
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(path + ": malformed JSON (" + std::string(e.what()) + ") — fix the syntax");
  }
  if (!duplicate.empty()) throw UsageError(path + ": key '" + duplicate + "' appears more than once — keep one");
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
// Checked (parse_spec) before anything is written.
nlohmann::json experiment_model(const Config& c) {
  const auto& v = c.need("model");
  if (!v.is_string()) c.fail("model", "must be the path of a model spec JSON");
  const std::string model = c.resolve(v.get<std::string>());
  std::error_code ec;
  if (!fs::is_regular_file(model, ec)) c.fail("model", model + (fs::exists(model, ec) ? " is not a file" : " does not exist"));
  std::ifstream in(model);
  if (!in) c.fail("model", "cannot read " + model);
  std::ostringstream text;
  text << in.rdbuf();
  (void)parse_spec(text.str(), model);  // the file itself, with its own line and column on errors
  nlohmann::json m = nlohmann::json::parse(text.str());
  if (c.j.contains("model_overrides")) {
    if (!c.j["model_overrides"].is_object()) c.fail("model_overrides", "must be an object of model-spec keys");
    for (auto& [k, val] : c.j["model_overrides"].items()) m[k] = val;
  }
  if (!m.contains("name")) m["name"] = fs::path(model).stem().string();
  (void)parse_spec(m, c.path + " (model with model_overrides)");
  return m;
}

std::string write_model(const nlohmann::json& m, const fs::path& out) {
  const std::string path = (out / "model.json").string();
  std::ofstream f(path);
  f << m.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  f.close();
  if (!f) throw UsageError("cannot write " + path + " — check the folder and the free space");
  return path;
}

// Every key of the config, before the training stage (which can take hours) starts.
void check_config(const Config& c, const std::string& kind) {
  if (c.j.contains("seed") && !(c.j["seed"].is_number_unsigned() ||
                                (c.j["seed"].is_number_integer() && c.j["seed"].get<int64_t>() >= 0)))
    c.fail("seed", "must be a whole number from 0 to 18446744073709551615");
  c.integer("threads", 0, 0, 1024);
  c.integer("settle", 0, 0, 1000000);
  c.integer("jobs", 2, 1, 1024);
  c.integer("resolution", 96, 8, 4096);
  const std::string protocol = c.get<std::string>("protocol", "pvm");
  if (protocol != "pvm" && protocol != "otb") c.fail("protocol", "must be 'pvm' (the paper's) or 'otb'");
  (void)c.get<bool>("reference_baselines", false);
  (void)c.get<std::string>("description", "");
  std::vector<std::string> tracker_names;
  const std::string tracker_list = c.get<std::string>("trackers", kDefaultTrackers);
  try {
    // "" benchmarks the experiment's own snapshots only, without baselines.
    if (!tracker_list.empty()) tracker_names = split_list(tracker_list);
  } catch (const UsageError& e) {
    c.fail("trackers", e.what());
  }
  for (const std::string& name : tracker_names) {
    if (name.rfind("pvm:", 0) == 0)
      c.fail("trackers", "'" + name + "': the experiment benchmarks its own snapshots; list only the baselines here");
    try {
      (void)make_tracker(name);
    } catch (const Error& e) {
      c.fail("trackers", e.what());
    }
  }
  // Each stage's data of the kind it needs, found now rather than after hours of training.
  auto labeled = [&](const std::string& key) {
    for (const std::string& p : c.paths(key)) {
      try {
        for (const Sequence& q : load_sequences(p))
          if (!q.labeled)
            c.fail(key, q.path + " has no labels — this stage needs labeled sequences (docs/datasets.md)");
      } catch (const DataError& e) {
        c.fail(key, e.what());
      }
    }
  };
  labeled("test");
  (void)c.steps("snapshots");
  if (kind == "exp1") {
    labeled("train");
    if (c.j.contains("supervised_rate")) Config::rate(c, "supervised_rate", c.j["supervised_rate"]);
  } else {
    for (const std::string& p : c.paths("pretrain")) {
      try {
        (void)open_frame_source(p);
      } catch (const DataError& e) {
        c.fail("pretrain", std::string(e.what()) + " (pretraining reads videos, image folders or camera:N)");
      }
    }
    labeled("prime");
    if (c.j.contains("prime_rates")) {
      const auto& v = c.j["prime_rates"];
      if (!v.is_array() || v.empty()) c.fail("prime_rates", "must list at least one rate");
      std::vector<double> seen;
      for (const auto& r : v) {
        const double x = Config::rate(c, "prime_rates", r);
        if (std::find(seen.begin(), seen.end(), x) != seen.end())
          c.fail("prime_rates", fmt::format("lists {} twice — list each rate once", x));
        seen.push_back(x);
      }
    }
    c.integer("prime_steps", 100000, 1, int64_t{1} << 62);
  }
  if (c.j.contains("out") && (!c.j["out"].is_string() || c.j["out"].get<std::string>().empty()))
    c.fail("out", "must be the path of the output folder");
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

// A stage that did not finish: stopped by SIGINT/SIGTERM (130/143: the experiment exits with the same
// code and goes on when run again), or failed.
int stage_stopped(int code, const std::string& what) {
  if (code == 128 + SIGINT || code == 128 + SIGTERM) {
    std::fprintf(stderr, "pvm experiment: %s stopped by a signal — run the same command again to continue it\n",
                 what.c_str());
    return code;
  }
  throw Error(what + " stopped with exit code " + std::to_string(code));
}

// A JSON file's content, or null when it is missing or unreadable (stage records, bench summaries).
nlohmann::json read_json_or_null(const fs::path& path) {
  try {
    std::ifstream in(path);
    if (!in) return nullptr;
    return parse_json(std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()));
  } catch (const nlohmann::json::exception&) {
    return nullptr;
  }
}

// The first key of `record` that `old` lacks or has otherwise ("" when none: same keys and values).
std::string first_difference(const nlohmann::json& old, const nlohmann::json& record) {
  if (!old.is_object()) return "";
  for (auto& [k, v] : record.items())
    if (!old.contains(k) || old[k] != v) return k;
  return "";
}

// What a stage was run with (its folder's stage.json): a stage is reused or continued only for the
// same model, seed, data, snapshots, steps and rates. A stage that continues a snapshot (priming) runs
// with that snapshot's seed and model whatever `t` and `model` say: its record names those, as the
// snapshot has them (metadata "seed" and "spec"), and the snapshot's state hash. (Its record said
// seed 1 and model null, the defaults: see run_stage for those records.)
nlohmann::json stage_record(const TrainOptions& t, const nlohmann::json& model) {
  nlohmann::json r = {{"model", model},
                      {"resume", t.resume_path},
                      {"seed", t.seed},
                      {"data", t.data},
                      {"snapshot_at", t.snapshot_at},
                      {"steps", t.steps},
                      {"supervised", t.supervised},
                      {"rate", t.supervised_rate_override},
                      {"prime", t.prime}};
  if (!t.resume_path.empty()) {
    const LoadedNetwork ln = load_network(t.resume_path, 1, NetworkOptions{.inference_only = true});
    r["seed"] = ln.net->seed();
    r["model"] = ln.meta.value("spec", nlohmann::json());
    r["resume_state_hash"] = ln.meta.value("state_hash", "");
  }
  return r;
}

// Writes a stage record whole or not at all (a record cut short by a full disk made the stage "from
// another configuration").
void write_stage_record(const fs::path& rec, const nlohmann::json& record) {
  std::error_code ec;
  const fs::path tmp = rec.string() + ".partial";
  {
    std::ofstream out(tmp);
    out << record.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
    out.close();  // a short record is written only here: its errors too
    if (!out) {
      fs::remove(tmp, ec);
      throw Error("cannot write " + rec.string() + " — check the folder and the free space");
    }
  }
  fs::rename(tmp, rec, ec);
  if (ec) throw Error("cannot write " + rec.string() + ": " + ec.message() + " — check the folder");
}

int64_t snapshot_step(const std::string& path) {
  return load_network(path, 1, NetworkOptions{.inference_only = true}).net->steps_done();
}

// The learned state of the snapshot a stage continues: a stage primed from a pretraining that was
// redone since (its snapshots replaced) is another stage, though its paths are the same.
std::string snapshot_state_hash(const std::string& path) {
  return load_network(path, 1, NetworkOptions{.inference_only = true}).meta.value("state_hash", "");
}

// What changed in a stage's data since its snapshot `snap` was written ("" if nothing, or if the snapshot
// has no fingerprint): a stage continued or reused on other data (same paths) is not the stage it says.
std::string stage_data_change(const std::string& snap, const std::vector<std::string>& data) {
  const LoadedNetwork ln = load_network(snap, 1, NetworkOptions{.inference_only = true});
  if (!ln.run.contains("data_fingerprint") || !is_data_fingerprint(ln.run["data_fingerprint"])) return "";
  const nlohmann::json& before = ln.run["data_fingerprint"];
  std::vector<std::string> abs;
  for (const std::string& p : data) {
    std::error_code ec;
    const fs::path a = p.rfind("camera:", 0) == 0 ? fs::path(p) : fs::absolute(p, ec);
    abs.push_back(ec ? p : a.string());
  }
  const nlohmann::json now =
      data_fingerprint_as(before, abs, before.value("frames_per_cycle", int64_t{0}), fs::path(snap).parent_path().string());
  return data_fingerprint_change(before, now, data);
}

// Experiments are long: a stage whose final snapshot exists is reused, and one that was stopped part
// way (its final.pvm short of the last step) is continued bit-exactly, so a stopped experiment goes on
// by running the same command again. A stage folder from another configuration is refused (delete the
// folder to redo it).
int run_stage(const TrainOptions& t, const std::string& what, const nlohmann::json& model = nullptr) {
  const fs::path dir = t.out_dir;
  const fs::path fin = dir / "final.pvm", rec = dir / "stage.json";
  const nlohmann::json record = stage_record(t, model);
  std::error_code ec;
  const int64_t target = (t.resume_path.empty() ? 0 : snapshot_step(t.resume_path)) + t.steps;
  // A stage killed outright (SIGKILL, out of memory, a full disk) may have left no final.pvm but
  // periodic snapshots: it goes on from the latest (pvm train refused to start a new model there).
  fs::path from = fin;
  if (!fs::exists(fin, ec)) {
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string n = e.path().filename().string();
      if (n.rfind("snapshot_", 0) == 0 && e.path().extension() == ".pvm" &&
          (from == fin || n > from.filename().string()))
        from = e.path();
    }
  }
  std::function<void()> rewrite_record = [] {};  // after the checks below, when the stage is reused or continued
  if (fs::exists(from, ec)) {
    if (fs::exists(rec, ec)) {
      nlohmann::json old = read_json_or_null(rec);
      // Records written before the resumed snapshot's hash was kept match on the rest (that hash cannot
      // be checked for them, so it is not written into them either).
      const bool no_hash =
          old.is_object() && record.contains("resume_state_hash") && !old.contains("resume_state_hash");
      if (no_hash) old["resume_state_hash"] = record["resume_state_hash"];
      // Records of a stage that continues a snapshot written before they named its seed and model said
      // seed 1 and model null, whatever the snapshot had. The stage's own snapshot has the seed and model
      // it ran with: those are compared (a pretraining redone with another seed is another stage), and the
      // record is rewritten with them once the stage is reused or continued.
      const bool placeholders = old.is_object() && !t.resume_path.empty() && old.contains("model") &&
                                old["model"].is_null() && old.contains("seed") && old["seed"] == 1;
      if (placeholders) {
        const LoadedNetwork own = load_network(from.string(), 1, NetworkOptions{.inference_only = true});
        old["seed"] = own.net->seed();
        old["model"] = own.meta.value("spec", nlohmann::json());
      }
      if (old != record) {
        const std::string k = first_difference(old, record);
        const std::string key = k.empty() ? "the record is unreadable" : "'" + k + "' differs";
        throw UsageError(fmt::format("{} in {} was run with another configuration ({}) — delete {} to run it again, "
                                     "or give the experiment another \"out\"",
                                     what, dir.string(), key, dir.string()));
      }
      if (placeholders)
        rewrite_record = [&, no_hash] {
          nlohmann::json w = record;
          if (no_hash) w.erase("resume_state_hash");
          write_stage_record(rec, w);
          std::printf(
              "   (%s: %s, written by an earlier pvm, said seed 1 and model null; it now names the seed "
              "(%s) and model of %s, which the stage continues)\n",
              what.c_str(), rec.c_str(), record["seed"].dump().c_str(), t.resume_path.c_str());
        };
    }
    if (!fs::exists(rec, ec)) {
      // No record (deleted, or never written): the stage's own snapshot still says which seed and model it
      // ran with, and a stage of another seed or model is not reused or continued as this one (it was,
      // unchecked). The rest of a record (rates, snapshot steps) is not in the snapshot.
      const LoadedNetwork own = load_network(from.string(), 1, NetworkOptions{.inference_only = true});
      std::string k;
      if (!record["seed"].is_number_unsigned() || own.net->seed() != record["seed"].get<uint64_t>())
        k = "seed";
      else if (!record["model"].is_null() &&
               parse_spec(record["model"], "the experiment's model").to_json() != own.net->spec().to_json())
        k = "model";
      if (!k.empty())
        throw UsageError(fmt::format("{} in {} was run with another configuration ('{}' differs from its snapshot {}; "
                                     "the folder has no stage.json) — delete {} to run it again, or give the "
                                     "experiment another \"out\"",
                                     what, dir.string(), k, from.filename().string(), dir.string()));
    }
    const int64_t done = snapshot_step(from.string());
    if (const std::string change = stage_data_change(from.string(), t.data); !change.empty())
      throw UsageError(fmt::format("{} in {} was trained on its data as it was, and {} — restore the data, or "
                                   "delete {} to run the stage again on the data as it is now",
                                   what, dir.string(), change, dir.string()));
    if (done == target && from != fin) {
      // Killed after its last periodic snapshot, at the last step, before final.pvm: that snapshot is it.
      fs::copy_file(from, fin, fs::copy_options::overwrite_existing, ec);
      if (ec) throw UsageError("cannot write " + fin.string() + ": " + ec.message() + " — check the folder");
    }
    if (done == target) {
      // Finished, but a snapshot the later stages read is gone (it was reported reusable, and the next
      // stage failed on the missing file).
      for (int64_t s : t.snapshot_at) {
        const fs::path snap = dir / fmt::format("snapshot_{:010d}.pvm", s);
        if (s != target && !fs::exists(snap, ec))
          throw UsageError(fmt::format("{} in {} is finished but its snapshot {} is missing — delete {} to run it "
                                       "again",
                                       what, dir.string(), snap.filename().string(), dir.string()));
      }
      rewrite_record();
      std::printf("   (reusing %s: %s is at step %lld)\n", what.c_str(), fin.c_str(), static_cast<long long>(done));
      return 0;
    }
    if (done > target)
      throw UsageError(fmt::format("{} in {} is at step {}, past this experiment's {} — delete {} to run it again",
                                   what, dir.string(), done, target, dir.string()));
    rewrite_record();
    std::printf("   (continuing %s from step %lld of %lld: %s was written when it stopped)\n", what.c_str(),
                static_cast<long long>(done), static_cast<long long>(target), from.c_str());
    TrainOptions r = t;
    r.model_path.clear();
    r.resume_path = from.string();
    r.steps = target - done;
    return run_train(r);
  }
  fs::create_directories(dir, ec);
  write_stage_record(rec, record);
  return run_train(t);
}

// A hash of the running pvm executable: two builds of one commit with other edits ("-dirty") or
// other compilers are told apart, which the code version alone does not do.
std::string executable_hash() {
  std::ifstream in("/proc/self/exe", std::ios::binary);
  if (!in) return "unknown";
  XXH3_state_t* h = XXH3_createState();
  XXH3_64bits_reset(h);
  std::vector<char> buf(1 << 20);
  while (in.read(buf.data(), static_cast<std::streamsize>(buf.size())) || in.gcount() > 0)
    XXH3_64bits_update(h, buf.data(), static_cast<size_t>(in.gcount()));
  const uint64_t v = XXH3_64bits_digest(h);
  XXH3_freeState(h);
  return fmt::format("{:016x}", v);
}

// Whether the results in `summary` are of this benchmark (its "run" section: the snapshots by path and
// state hash, the data, the options, the number of trackers): another `pvm bench` into the folder
// replaced them, and the stage record alone still vouched for them.
bool summary_is_of(const fs::path& summary, const BenchOptions& b, const nlohmann::json& record) {
  const nlohmann::json j = read_json_or_null(summary);
  if (!j.is_object() || !j.contains("run") || !j["run"].is_object() || !j.contains("trackers")) return false;
  const nlohmann::json& run = j["run"];
  auto abs = [](const std::string& p) {
    std::error_code e;
    const fs::path a = fs::absolute(p, e);
    return e ? p : a.string();
  };
  nlohmann::json want = nlohmann::json::object(), have = nlohmann::json::object();
  for (auto& [path, hash] : record["snapshots"].items()) want[abs(path)] = hash;
  for (const auto& q : run.value("snapshots", nlohmann::json::array()))
    if (q.is_object()) have[q.value("path", "")] = q.value("state_hash", "");
  nlohmann::json data = nlohmann::json::array();
  for (const std::string& d : b.data) data.push_back(abs(d));
  std::stringstream list(b.trackers);
  size_t n = 0;
  for (std::string item; std::getline(list, item, ',');) n += !item.empty();
  return want == have && run.value("data", nlohmann::json()) == data && run.value("protocol", "") == b.protocol &&
         run.value("resolution", -1) == b.resolution && run.value("seed", uint64_t{0}) == b.seed &&
         j["trackers"].size() == n;
}

// A benchmark stage whose results were written for the same snapshots (by state hash), data (by
// fingerprint), trackers, options and pvm build (code version and executable) is reused: its folder's stage.json says so, written
// once the results are in place and removed before they are replaced, so that it never vouches for
// results it did not see through. Otherwise the stage is run (again); a rerun after a stop goes on at
// the stage that was stopped instead of redoing every benchmark before it.
int run_bench_stage(const BenchOptions& b, const std::string& what) {
  const fs::path dir = b.out_dir, rec = dir / "stage.json";
  nlohmann::json snapshots = nlohmann::json::object();
  std::stringstream list(b.trackers);
  for (std::string item; std::getline(list, item, ',');)
    if (item.rfind("pvm:", 0) == 0) snapshots[item.substr(4)] = snapshot_state_hash(item.substr(4));
  const nlohmann::json record = {{"trackers", b.trackers},
                                 {"snapshots", snapshots},
                                 {"data", b.data},
                                 {"data_fingerprint", data_fingerprint(b.data, 0)},
                                 {"protocol", b.protocol},
                                 {"resolution", b.resolution},
                                 {"settle", b.settle},
                                 {"seed", b.seed},
                                 {"reference_baselines", b.reference_baselines},
                                 {"videos", b.videos},
                                 {"code_version", std::string(PVM_VERSION) + " (" + git_version() + ")"},
                                 {"executable", executable_hash()}};
  std::error_code ec;
  if (fs::exists(rec, ec)) {
    const nlohmann::json old = read_json_or_null(rec);
    if (old == record && fs::exists(dir / "report.html", ec) && summary_is_of(dir / "summary.json", b, record)) {
      std::printf("   (reusing %s: %s holds the results of these snapshots, data and options)\n", what.c_str(),
                  (dir / "summary.json").c_str());
      return 0;
    }
    std::string why = old != record                          ? "its record is unreadable"
                      : !fs::exists(dir / "report.html", ec) ? "its report.html is gone"
                                                             : "the results there are not of these snapshots and "
                                                               "options (another pvm bench wrote them?)";
    if (const std::string k = old != record ? first_difference(old, record) : ""; !k.empty())
      why = k == "snapshots" ? "a snapshot changed" : "'" + k + "' changed";
    std::printf("   (running %s again: %s since %s)\n", what.c_str(), why.c_str(), rec.c_str());
    fs::remove(rec, ec);
    if (ec) throw UsageError("cannot remove " + rec.string() + ": " + ec.message() + " — check the folder");
  }
  const int rc = cmd_bench(b);
  if (rc != 0) return rc;
  write_stage_record(rec, record);
  return 0;
}

}  // namespace

static int run_experiment(const std::string& kind, const std::string& config_path, const std::string& out_override);

int cmd_experiment(const std::string& kind, const std::string& config_path, const std::string& out_override) {
  // SIGINT / SIGTERM: a training stage stops at a step boundary and writes its snapshot (run again to
  // continue it); a benchmark stage stops at a frame and leaves nothing (run again to redo it).
  StopSignals stop;
  try {
    return run_experiment(kind, config_path, out_override);
  } catch (const Interrupted& e) {
    std::fprintf(stderr,
                 "pvm experiment: stopped by %s — the finished stages are kept; run the same command again to "
                 "continue it\n",
                 e.signal() == SIGTERM ? "SIGTERM" : "SIGINT");
    return 128 + e.signal();
  }
}

static int run_experiment(const std::string& kind, const std::string& config_path, const std::string& out_override) {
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
  check_config(c, kind);
  const nlohmann::json model_spec = experiment_model(c);
  const fs::path out = out_override.empty()
                           ? fs::path(c.j.contains("out") ? c.resolve(c.get<std::string>("out", ""))
                                                          : "runs/" + kind + "_" + fs::path(config_path).stem().string())
                           : fs::path(out_override);
  // Before any work (they failed after the training stage, or poisoned the data for the next run):
  // an out folder inside a data folder, whose report plots and videos would be read as frames, and a
  // model without a readout, which the experiments train or prime.
  {
    std::error_code e;
    const fs::path o = fs::weakly_canonical(fs::absolute(out, e), e);
    for (const char* key : {"train", "test", "prime", "pretrain"}) {
      if (!c.j.contains(key)) continue;
      for (const std::string& p : c.paths(key)) {
        if (!fs::is_directory(p, e)) continue;
        const fs::path d = fs::weakly_canonical(p, e);
        auto di = d.begin(), oi = o.begin();
        for (; di != d.end() && oi != o.end() && *di == *oi; ++di, ++oi) {
        }
        if (!d.empty() && di == d.end())
          throw UsageError(fmt::format("the output folder {} is inside the data folder {} of key '{}': its plots "
                                       "and videos would be read as that data's frames — choose an \"out\" (or "
                                       "--out) outside it",
                                       out.string(), p, key));
      }
    }
    const Topology topo = build_topology(parse_spec(model_spec, config_path + " (key 'model')"));
    if (std::none_of(topo.layers.begin(), topo.layers.end(), [](const auto& l) { return l.readout_side > 0; }))
      c.fail("model", "the model has no readout (enable_readout is 0 on every layer), and the experiment " +
                          std::string(kind == "exp1" ? "trains" : "primes") +
                          " the readouts — enable a readout in the spec");
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out))
    throw UsageError("cannot create the output folder '" + out.string() + "'" + (ec ? ": " + ec.message() : "") +
                     " — choose another \"out\" (or --out)");
  // One experiment at a time in a folder (a second wrote its model and stage records over the first's
  // before its training stage was refused).
  OutLock out_lock(out.string(), ".pvm-experiment.lock", "pvm experiment");
  const std::vector<int64_t> snaps = c.steps("snapshots");
  const int64_t last = snaps.back();
  const std::string baselines = c.get<std::string>("trackers", kDefaultTrackers);
  const std::string model = write_model(model_spec, out);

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
    if (const int rc = run_stage(t, "training", model_spec); rc != 0) return stage_stopped(rc, "training");
    BenchOptions b = bench_options(c, out / "bench");
    b.trackers = baselines;
    for (int64_t s : snaps) b.trackers += (b.trackers.empty() ? "pvm:" : ",pvm:") + snapshot_name(s, last, out / "train");
    std::printf("\n== benchmarking %zu snapshot(s) and the baselines\n", snaps.size());
    return run_bench_stage(b, "benchmark");
  }

  // Experiment 2.
  std::printf("== Experiment 2: unsupervised pretraining of %s to %lld steps\n", model.c_str(),
              static_cast<long long>(last));
  t.model_path = model;
  t.data = c.paths("pretrain");
  t.steps = last;
  t.out_dir = (out / "pretrain").string();
  if (const int rc = run_stage(t, "pretraining", model_spec); rc != 0) return stage_stopped(rc, "pretraining");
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
      // Beyond the stage's last step, which counts on from the snapshot's: no periodic snapshot (the
      // interval prime_steps + 1 met a step of the stage, a snapshot nobody asked for) and no restart of
      // the labeled stream (compat_supervised_reset).
      p.snapshot_every = s + prime_steps + 1;
      p.log_every = t.log_every;
      p.quiet = true;
      p.out_dir = (out / fmt::format("prime_rate_{}_from_{:010d}", r, s)).string();
      std::printf("\n== priming the readout of the step-%lld snapshot at rate %g for %lld steps\n",
                  static_cast<long long>(s), r, static_cast<long long>(prime_steps));
      if (const int rc = run_stage(p, "priming"); rc != 0) return stage_stopped(rc, "priming");
      if (!b.trackers.empty()) b.trackers += ",";
      b.trackers += "pvm:";
      b.trackers += p.out_dir;
      b.trackers += "/final.pvm";
    }
    std::printf("\n== benchmarking rate %g\n", r);
    code = std::max(code, run_bench_stage(b, "benchmark"));
  }
  return code;
}

}  // namespace pvm
