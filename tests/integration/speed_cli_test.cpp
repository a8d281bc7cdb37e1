// `pvm bench-speed`: a short real measurement on the tiny model (figures consistent with each other
// and with the byte formula) and its bad-input cases.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <tuple>

#include <nlohmann/json.hpp>

#include "test_support.h"

using pvm::test::run_command;
using pvm::test::source_path;
using pvm::test::temp_dir;
namespace fs = std::filesystem;

namespace {

int pvm(const std::string& args, std::string& out) { return run_command(std::string(PVM_EXE) + " " + args, out); }

TEST(SpeedCli, MeasuresTinyAgainstTheRoofline) {
  const std::string dir = temp_dir("speed_cli");
  std::string out;
  ASSERT_EQ(pvm("bench-speed --model " + source_path("model_zoo/tiny.json") +
                    " --threads 1,2 --seconds 0.05 --repeats 2 --json " + dir + "/s.json",
                out),
            0)
      << out;
  EXPECT_NE(out.find("read-modify-write"), std::string::npos) << out;
  EXPECT_NE(out.find("tiny"), std::string::npos) << out;
  std::ifstream f(dir + "/s.json");
  const nlohmann::json j = nlohmann::json::parse(f);
  for (const char* k : {"read", "triad", "read-modify-write"})
    for (const char* t : {"1", "2"}) EXPECT_GT(j["bandwidth"][k][t].get<double>(), 0.1) << k << " " << t;
  const auto& m = j["models"][0];
  EXPECT_EQ(m["model"], "tiny");
  const double params = m["params"];
  EXPECT_EQ(params, 12230);
  ASSERT_EQ(m["runs"].size(), 2u);
  for (const auto& r : m["runs"]) {
    const int t = r["threads"];
    const double learn = r["learning_steps_per_s"], frozen = r["frozen_steps_per_s"];
    EXPECT_GT(learn, 100.0);
    EXPECT_GT(frozen, 100.0);
    EXPECT_GT(r["inference_only_steps_per_s"].get<double>(), 100.0);
    // GB/s = 16 (learning) or 4 (frozen) bytes per parameter per step; fractions against the streams.
    EXPECT_NEAR(r["learning_gb_per_s"].get<double>(), learn * params * 16e-9, 1e-9 * learn * params);
    EXPECT_NEAR(r["frozen_gb_per_s"].get<double>(), frozen * params * 4e-9, 1e-9 * frozen * params);
    const double rmw = r["rmw_gb_per_s_paired"];
    EXPECT_GT(rmw, 0.1) << t;
    // Each fraction is the median over rounds of the round's GB/s over its two stream samples.
    for (const auto& [frac, rounds, samples] :
         {std::tuple{"learning_fraction_of_rmw", "learning_rounds_gb_per_s", "learning_rmw_samples"},
          std::tuple{"frozen_fraction_of_read", "frozen_rounds_gb_per_s", "frozen_read_samples"},
          std::tuple{"inference_only_fraction_of_read", "inference_only_rounds_gb_per_s", "inference_only_read_samples"}}) {
      const auto& g = r[rounds];
      const auto& b = r[samples];
      ASSERT_EQ(g.size(), 2u) << rounds;
      ASSERT_EQ(b.size(), 3u) << samples;
      const double r0 = g[0].get<double>() / (0.5 * (b[0].get<double>() + b[1].get<double>()));
      const double r1 = g[1].get<double>() / (0.5 * (b[1].get<double>() + b[2].get<double>()));
      EXPECT_NEAR(r[frac].get<double>(), 0.5 * (r0 + r1), 1e-9 * r0) << frac;
    }
  }
  // The network's state: params (weights + momenta) + unit state + published vectors, in bytes.
  EXPECT_GT(m["state_bytes"].get<double>(), params * 8);
  // The whole process: its peak holds at least what is resident at the end, private and file pages
  // (the pvm executable maps its shared libraries: several MB of file pages).
  const double peak = j["process_peak_rss_bytes"], anon = j["process_rss_anon_bytes"],
               file = j["process_rss_file_bytes"];
  EXPECT_GT(anon, 1e6);
  EXPECT_GT(file, 1e6);
  EXPECT_GE(peak + 1e6, anon + file);
  EXPECT_NE(out.find("of the executable and its shared libraries"), std::string::npos) << out;
  // Thread scaling, and what the 2-thread stream allowed: ratio / fraction of the 2-thread roofline.
  const auto& ts = m["thread_scaling"];
  const double lr = m["runs"][1]["learning_steps_per_s"].get<double>() / m["runs"][0]["learning_steps_per_s"].get<double>();
  EXPECT_NEAR(ts["learning_ratio"].get<double>(), lr, 1e-9 * lr);
  EXPECT_NEAR(ts["learning_ratio_roofline_allows"].get<double>(),
              lr / m["runs"][1]["learning_fraction_of_rmw"].get<double>(), 1e-6 * lr);
  EXPECT_GT(ts["frozen_ratio_roofline_allows"].get<double>(), 0.0);
  // (tiny's steps are a few microseconds: a second thread costs more than it brings, so only the
  // range is checked)
  for (const char* k : {"learning_ratio_alternating", "frozen_ratio_alternating"}) {
    EXPECT_GT(ts[k].get<double>(), 0.0) << k;
    EXPECT_LT(ts[k].get<double>(), 2.5) << k;
  }
  EXPECT_NE(out.find("alternating runs"), std::string::npos) << out;
  EXPECT_NE(out.find("2-thread stream allowed"), std::string::npos) << out;
  // Each row is followed by the spread of its rounds.
  EXPECT_NE(out.find("rounds: learning"), std::string::npos) << out;
  EXPECT_NE(out.find("inference-only"), std::string::npos) << out;
}

// --phases: the phases of a visit tile it (their shares sum to 1), each is a share of the visits'
// time, the W0 pass takes time in both modes, and the visits fit in the run's worker time.
TEST(SpeedCli, PhasesOfAVisitTileIt) {
  const std::string dir = temp_dir("speed_phases");
  std::string out;
  ASSERT_EQ(pvm("bench-speed --model " + source_path("model_zoo/tiny.json") +
                    " --threads 1 --seconds 0.1 --repeats 1 --no-inference --phases --json " + dir + "/p.json",
                out),
            0)
      << out;
  EXPECT_NE(out.find("phases of a visit"), std::string::npos) << out;
  std::ifstream f(dir + "/p.json");
  const nlohmann::json j = nlohmann::json::parse(f);
  const auto& ph = j["models"][0]["phases"];
  EXPECT_EQ(ph["threads"], 1);
  for (const char* mode : {"learning", "frozen"}) {
    const auto& p = ph[mode];
    double sum = 0.0;
    for (const char* k : {"input", "readout_w1_training", "w0_pass", "after_w0", "publish"}) {
      const double v = p[k];
      EXPECT_GE(v, 0.0) << mode << " " << k;
      EXPECT_LE(v, 1.0) << mode << " " << k;
      sum += v;
    }
    EXPECT_NEAR(sum, 1.0, 1e-6) << mode;
    EXPECT_GT(p["w0_pass"].get<double>(), 0.0) << mode;
    EXPECT_GT(p["visit_seconds"].get<double>(), 0.0) << mode;
    const double in_visits = p["visits_of_worker_time"];
    EXPECT_GT(in_visits, 0.0) << mode;
    EXPECT_LE(in_visits, 1.0 + 1e-6) << mode;
  }
}

// Every model's memory figure is its own: the second of two models once reused the first one's freed
// heap pages and was said to add 0.0 MB (0.25x its state).
TEST(SpeedCli, EveryModelsPeakRssCoversItsState) {
  const std::string dir = temp_dir("speed_cli_two");
  std::string out;
  ASSERT_EQ(pvm("bench-speed --model small --model tiny --model tiny --threads 1 --seconds 0.02 --repeats 1 "
                "--no-inference --json " + dir + "/s.json", out), 0) << out;
  std::ifstream f(dir + "/s.json");
  const nlohmann::json j = nlohmann::json::parse(f);
  ASSERT_EQ(j["models"].size(), 3u);
  for (const auto& m : j["models"]) {
    const double ratio = m["peak_rss_added_bytes"].get<double>() / m["state_bytes"].get<double>();
    EXPECT_GT(ratio, 0.9) << m["model"] << ": " << out;
    EXPECT_LT(ratio, 1.5) << m["model"] << ": " << out;
  }
}

TEST(SpeedCli, BadInputIsAOneLineError) {
  std::string out;
  EXPECT_NE(pvm("bench-speed --model no_such_model_xyz", out), 0);
  EXPECT_NE(out.find("no_such_model_xyz"), std::string::npos) << out;
  // A snapshot is not a model spec (it was read as malformed JSON).
  const std::string snapdir = temp_dir("speed_cli_snap");
  { std::ofstream(snapdir + "/s.pvm") << std::string("PVMSNAP\0", 8) << "rest"; }
  EXPECT_EQ(pvm("bench-speed --model " + snapdir + "/s.pvm", out), 2);
  EXPECT_NE(out.find("is a snapshot"), std::string::npos) << out;
  EXPECT_NE(pvm("bench-speed --model tiny --kernels sse9", out), 0);
  EXPECT_NE(out.find("--kernels sse9"), std::string::npos) << out;
  EXPECT_NE(out.find("portable"), std::string::npos) << out;
  EXPECT_NE(pvm("bench-speed --model tiny --threads 0", out), 0);
  EXPECT_NE(out.find("--threads"), std::string::npos) << out;
  EXPECT_NE(pvm("bench-speed --model tiny --seconds 0", out), 0);
  EXPECT_NE(out.find("--seconds"), std::string::npos) << out;
  // Once a hang (inf), a silent run (nan) and an abort from std::thread (100000 threads).
  // And rows labelled with thread counts that did not run: twice the same, more than tiny's 5 units.
  for (const char* bad : {"--seconds inf", "--seconds nan", "--threads 100000", "--repeats 100000", "--threads 1,1",
                          "--threads 8"}) {
    EXPECT_EQ(pvm(std::string("bench-speed --model tiny ") + bad, out), 2) << bad << ": " << out;
    EXPECT_NE(out.find(std::string(bad).substr(0, std::string(bad).find(' '))), std::string::npos) << out;
  }
  // --hidden is checked as the key in the file would be (0 once meant "no override", 100000 an
  // internal error from a vector larger than max_size()).
  EXPECT_EQ(pvm("bench-speed --model tiny --hidden 0", out), 2);
  EXPECT_NE(out.find("--hidden 0: "), std::string::npos) << out;
  EXPECT_NE(out.find("hidden_block_size = 0 — the hidden side must be at least 1"), std::string::npos) << out;
  EXPECT_EQ(pvm("bench-speed --model tiny --hidden 100000", out), 2);
  EXPECT_NE(out.find("hidden size of 10000000000 values, larger than the layer-0 signal"), std::string::npos) << out;
  EXPECT_EQ(out.find("internal error"), std::string::npos) << out;
  // A model too large for memory is refused before the streams are measured (it took their minutes).
  {
    std::ifstream in(source_path("model_zoo/tiny.json"));
    nlohmann::json big = nlohmann::json::parse(in);
    big["layer_shapes"] = {64, 32};
    big["input_block_size"] = 8;
    big["hidden_block_size"] = 8;
    const std::string big_dir = temp_dir("speed_cli_big");
    std::ofstream(big_dir + "/big.json") << big.dump();
    EXPECT_EQ(pvm("bench-speed --model " + big_dir + "/big.json --threads 1", out), 1) << out;
    EXPECT_NE(out.find("more than this machine's"), std::string::npos) << out;
    EXPECT_EQ(out.find("memory bandwidth"), std::string::npos) << out;
  }
  // A --json that is the --model spec would replace it with the results.
  const std::string own = temp_dir("speed_cli_own");
  fs::copy_file(source_path("model_zoo/tiny.json"), own + "/mine.json");
  EXPECT_EQ(pvm("bench-speed --model " + own + "/mine.json --json " + own + "/mine.json", out), 2);
  EXPECT_NE(out.find("is the model spec --model"), std::string::npos) << out;
  std::ifstream spec(own + "/mine.json");
  EXPECT_EQ(nlohmann::json::parse(spec).value("preset", ""), "paper");
  // An unwritable --json fails before the measurement, and leaves nothing behind.
  const std::string dir = temp_dir("speed_cli_bad_json");
  { std::ofstream(dir + "/file") << "x"; }
  EXPECT_EQ(pvm("bench-speed --model tiny --json " + dir + "/file/s.json", out), 2);
  EXPECT_NE(out.find("cannot write --json"), std::string::npos) << out;
  EXPECT_EQ(out.find("memory bandwidth"), std::string::npos) << out;  // nothing measured
  EXPECT_EQ(pvm("bench-speed --model tiny --json " + dir, out), 2);
  EXPECT_NE(out.find("cannot write --json"), std::string::npos) << out;
}

}  // namespace
