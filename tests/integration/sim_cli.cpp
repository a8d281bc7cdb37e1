// End-to-end tests of the virtual world's commands: `pvm synth` (readable by load_sequences, `pvm
// bench` and `pvm train --supervised`; deterministic; bad input refused with no output) and `pvm
// approach` (summary files, videos, bad input).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pvm/dataset.h"
#include "test_support.h"

namespace fs = std::filesystem;
using pvm::test::run_command;
using pvm::test::source_path;
using pvm::test::temp_dir;

namespace {

struct Result {
  int code;
  std::string out;
};

Result pvm_cmd(const std::string& args) {
  Result r;
  r.code = run_command(std::string(PVM_EXE) + " " + args, r.out);
  return r;
}

Result pvm_cmd_env(const std::string& env, const std::string& args) {
  Result r;
  r.code = run_command("env " + env + " " + std::string(PVM_EXE) + " " + args, r.out);
  return r;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// A whole synth output as one string (every file's name and bytes), for comparisons.
std::string tree_bytes(const fs::path& root) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file() && e.path().filename() != "manifest.json" && e.path().filename() != "sequence.json")
      files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::string all;
  for (const auto& f : files) all += fs::relative(f, root).string() + "\n" + slurp(f);
  return all;
}

TEST(SimCli, SynthWritesLabeledSequencesThatLoadAndAreDeterministic) {
  const std::string dir = temp_dir("synth");
  const std::string a = dir + "/a", b = dir + "/b", c = dir + "/c";
  Result r = pvm_cmd("synth --scenes 2 --frames 15 --size 48 --seed 3 --out " + a + " --no-progress");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("wrote 2 sequences"), std::string::npos) << r.out;
  const auto seqs = pvm::load_sequences(a);
  ASSERT_EQ(seqs.size(), 2u);
  const nlohmann::json m = read_json(fs::path(a) / "manifest.json");
  ASSERT_EQ(m["format"], "pvm-synth");
  ASSERT_EQ(m["sequences"].size(), 2u);
  for (size_t k = 0; k < seqs.size(); ++k) {
    const auto& s = seqs[k];
    EXPECT_EQ(s.format, "pvm");
    EXPECT_TRUE(s.labeled);
    EXPECT_EQ(s.frame_count, 15);
    EXPECT_EQ(s.width, 48);
    EXPECT_EQ(s.height, 48);
    ASSERT_EQ(s.boxes.size(), 15u);
    int present = 0;
    for (const auto& bx : s.boxes) {
      if (!bx) continue;
      ++present;
      EXPECT_GE(bx->x, 0);
      EXPECT_GE(bx->y, 0);
      EXPECT_LE(bx->x + bx->w, 48);
      EXPECT_LE(bx->y + bx->h, 48);
    }
    const auto& ms = m["sequences"][k];
    EXPECT_EQ(ms["name"], s.name);
    EXPECT_EQ(ms["present"].get<int>(), present);
    EXPECT_EQ(ms["absent"].get<int>(), 15 - present);
    EXPECT_TRUE(fs::exists(fs::path(a) / ms["dir"].get<std::string>() / "truth.csv"));
  }
  EXPECT_FALSE(fs::exists(dir + "/.a.pvm-synth-partial"));
  // Same seed: the same bytes; another seed: other frames.
  ASSERT_EQ(pvm_cmd("synth --scenes 2 --frames 15 --size 48 --seed 3 --out " + b + " --no-progress").code, 0);
  ASSERT_EQ(pvm_cmd("synth --scenes 2 --frames 15 --size 48 --seed 4 --out " + c + " --no-progress").code, 0);
  EXPECT_EQ(tree_bytes(a), tree_bytes(b));
  // With SOURCE_DATE_EPOCH every file is the same, the manifest and sequence.json included (they held
  // the render speed and the time of writing).
  ASSERT_EQ(pvm_cmd_env("SOURCE_DATE_EPOCH=1700000000", "synth --scenes 1 --frames 5 --size 32 --seed 3 --out " + dir +
                                                            "/e1 --no-progress")
                .code,
            0);
  ASSERT_EQ(pvm_cmd_env("SOURCE_DATE_EPOCH=1700000000", "synth --scenes 1 --frames 5 --size 32 --seed 3 --out " + dir +
                                                            "/e2 --no-progress")
                .code,
            0);
  EXPECT_EQ(slurp(dir + "/e1/manifest.json"), slurp(dir + "/e2/manifest.json"));
  const std::string sname = pvm::load_sequences(dir + "/e1")[0].name;
  EXPECT_EQ(slurp(dir + "/e1/" + sname + "/sequence.json"), slurp(dir + "/e2/" + sname + "/sequence.json"));
  EXPECT_NE(slurp(dir + "/e1/" + sname + "/sequence.json").find("2023-11-14T22:13:20Z"), std::string::npos);
  EXPECT_NE(slurp(fs::path(a) / seqs[0].name / "frames/000005.png"),
            slurp(fs::path(c) / pvm::load_sequences(c)[0].name / "frames/000005.png"));
  // A second run replaces an earlier synth output.
  r = pvm_cmd("synth --scenes 1 --frames 4 --size 32 --seed 3 --out " + a + " --no-progress --camera robot");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(pvm::load_sequences(a).size(), 1u);
  // An empty folder made for it is taken (it was refused as "not a synth output").
  fs::create_directories(dir + "/empty");
  ASSERT_EQ(pvm_cmd("synth --scenes 1 --frames 3 --size 16 --out " + dir + "/empty --no-progress").code, 0);
  EXPECT_EQ(pvm::load_sequences(dir + "/empty").size(), 1u);
  // From inside it, as "--out .": its staging folder went inside the output, which publishing removed
  // with everything in it (exit 1, the folder empty).
  std::string out;
  ASSERT_EQ(run_command("cd " + a + " && " + std::string(PVM_EXE) +
                            " synth --scenes 2 --frames 4 --size 32 --seed 5 --out . --no-progress",
                        out),
            0)
      << out;
  EXPECT_EQ(pvm::load_sequences(a).size(), 2u);
  EXPECT_FALSE(fs::exists(dir + "/.a.pvm-synth-partial"));
  EXPECT_FALSE(fs::exists(a + "/..pvm-synth-partial"));
}

TEST(SimCli, SynthOutputFeedsBenchAndSupervisedTraining) {
  const std::string dir = temp_dir("synth_use");
  const std::string data = dir + "/data";
  ASSERT_EQ(pvm_cmd("synth --scenes 1 --frames 20 --size 48 --seed 5 --out " + data + " --no-progress").code, 0);
  Result r = pvm_cmd("bench --trackers gt,null --data " + data + " --out " + dir + "/bench");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json s = read_json(fs::path(dir) / "bench/summary.json");
  EXPECT_NE(s.dump().find("\"gt\""), std::string::npos);
  r = pvm_cmd("train --model " + source_path("model_zoo/tiny.json") + " --supervised --data " + data +
              " --steps 30 --log-every 10 --no-progress --out " + dir + "/train");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(fs::path(dir) / "train/final.pvm"));
  // The trained snapshot steers a trial; the summary says what steered (its settle, path and hash).
  r = pvm_cmd("approach --tracker pvm:" + dir + "/train/final.pvm --trials 1 --time-limit 1 --settle 2 --no-progress "
              "--out " + dir + "/approach");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json a = read_json(fs::path(dir) / "approach/summary.json");
  EXPECT_EQ(a["trackers"][0]["settle"], 2);
  EXPECT_EQ(a["trackers"][0]["snapshot"], dir + "/train/final.pvm");
  EXPECT_EQ(a["trackers"][0]["state_hash"].get<std::string>().size(), 16u);
}

TEST(SimCli, SynthRefusesBadArgumentsWithoutOutput) {
  const std::string dir = temp_dir("synth_bad");
  const std::string out = dir + "/never";
  const std::string staging = dir + "/.never.pvm-synth-partial";
  struct Case {
    std::string args, needle;
  };
  const Case cases[] = {
      {"--scenes 0 --frames 10", "--scenes"},
      {"--scenes 1 --frames 1", "--frames"},
      {"--scenes 1 --frames 10 --size 3x", "--size"},
      {"--scenes 1 --frames 10 --size 4", "--size"},
      {"--scenes 1 --frames 10 --object banana", "--object"},
      {"--scenes 1 --frames 1000000 --size 1024", "are held in memory until it is written"},
      {"--scenes 1 --frames 10 --fps 501", "--fps 501 is outside 1..500"},
      {"--scenes 1 --frames 10 --camera drone", "--camera"},
      {"--scenes 1 --frames 10 --label most", "--label"},
  };
  for (const auto& c : cases) {
    Result r = pvm_cmd("synth " + c.args + " --out " + out + " --no-progress");
    EXPECT_NE(r.code, 0) << c.args;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find("pvm: "), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(out)) << c.args;
    EXPECT_FALSE(fs::exists(staging)) << c.args;
  }
  // Refused before rendering (they failed once the output was to be put in place): a name too long for
  // the staging folder beside it, and a symbolic link to nothing.
  {
    Result r = pvm_cmd("synth --scenes 1 --frames 3 --size 16 --no-progress --out " + dir + "/" + std::string(240, 'n'));
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("at most 231 bytes (a file system's limit: 255) — choose a shorter name"), std::string::npos) << r.out;
    fs::create_symlink(dir + "/nowhere", dir + "/dangling");
    r = pvm_cmd("synth --scenes 1 --frames 3 --size 16 --no-progress --out " + dir + "/dangling");
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("is a symbolic link to nothing"), std::string::npos) << r.out;
  }
  // An existing folder that is not a synth output is never touched.
  fs::create_directories(dir + "/mine");
  std::ofstream(dir + "/mine/keep.txt") << "x";
  Result r = pvm_cmd("synth --scenes 1 --frames 3 --size 32 --out " + dir + "/mine --no-progress");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("not a `pvm synth` output"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/mine/keep.txt"));
  // A user's own DIR.tmp beside the output is not touched (it was removed as the staging folder), and a
  // trailing slash names the same folder (its staging folder was once made inside it and lost).
  fs::create_directories(dir + "/b.tmp");
  std::ofstream(dir + "/b.tmp/precious.txt") << "x";
  r = pvm_cmd("synth --scenes 1 --frames 2 --size 16 --out " + dir + "/b/ --no-progress");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/b.tmp/precious.txt"));
  EXPECT_TRUE(fs::exists(dir + "/b/manifest.json"));
  EXPECT_FALSE(fs::exists(dir + "/.b.pvm-synth-partial"));
}

// OSMesa is opened at the first GL context, not linked (docs/performance.md, memory): a library that
// cannot be opened is a clear error, with no output; commands that never render do not load it.
TEST(SimCli, UnloadableOsMesaIsAClearErrorAndNonRenderingCommandsNeverLoadIt) {
  const std::string dir = temp_dir("synth_osmesa");
  const std::string out = dir + "/never";
  Result r = pvm_cmd_env("PVM_OSMESA_LIBRARY=" + dir + "/libOSMesa-missing.so",
                         "synth --scenes 1 --frames 3 --size 32 --out " + out + " --no-progress");
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("PVM_OSMESA_LIBRARY"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("libOSMesa-missing.so"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("Segmentation"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir + "/.never.pvm-synth-partial"));
  // A command that needs no rendering runs with the variable set to a missing library...
  r = pvm_cmd_env("PVM_OSMESA_LIBRARY=" + dir + "/libOSMesa-missing.so",
                  "info " + source_path("model_zoo/tiny.json"));
  EXPECT_EQ(r.code, 0) << r.out;
  // ... and with LD_DEBUG the loader shows no libOSMesa or LLVM being opened.
  r = pvm_cmd_env("LD_DEBUG=libs", "info " + source_path("model_zoo/tiny.json"));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("libmujoco"), std::string::npos) << "LD_DEBUG output not seen: " << r.out.substr(0, 400);
  EXPECT_EQ(r.out.find("libOSMesa"), std::string::npos);
  EXPECT_EQ(r.out.find("libLLVM"), std::string::npos);
}

TEST(SimCli, ApproachWithGroundTruthWritesSummaryAndVideo) {
  const std::string out = temp_dir("approach") + "/gt";
  Result r = pvm_cmd("approach --tracker gt --trials 3 --size 48 --seed 2 --videos 1 --out " + out + " --no-progress");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json s = read_json(fs::path(out) / "summary.json");
  ASSERT_EQ(s["trackers"].size(), 1u);
  EXPECT_EQ(s["trackers"][0]["tracker"], "gt");
  EXPECT_EQ(s["trackers"][0]["successes"].get<int>(), 3);
  EXPECT_GT(s["trackers"][0]["mean_time_s"].get<double>(), 0.2);
  EXPECT_LT(s["trackers"][0]["mean_time_s"].get<double>(), 10.0);
  const std::string trials = slurp(fs::path(out) / "trials.csv");
  EXPECT_EQ(std::count(trials.begin(), trials.end(), '\n'), 4);
  EXPECT_TRUE(fs::exists(fs::path(out) / "summary.csv"));
  EXPECT_GT(fs::file_size(fs::path(out) / "videos/gt_trial000.mp4"), 1000u);
  EXPECT_FALSE(fs::exists(fs::path(out) / "videos/gt_trial001.mp4"));
  // A second run into the folder replaces the first one's outputs whole (its videos once stayed).
  r = pvm_cmd("approach --tracker center --trials 1 --size 48 --seed 2 --out " + out + " --no-progress");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(fs::path(out) / "videos/gt_trial000.mp4"));
  EXPECT_FALSE(fs::exists(fs::path(out) / ".pvm-approach-partial"));
  const nlohmann::json s2 = read_json(fs::path(out) / "summary.json");
  ASSERT_EQ(s2["trackers"].size(), 1u);
  EXPECT_EQ(s2["trackers"][0]["tracker"], "center");
  if (s2["trackers"][0]["successes"].get<int>() == 0) {
    EXPECT_TRUE(s2["trackers"][0]["mean_time_s"].is_null());
  }
}

TEST(SimCli, ApproachRefusesBadArguments) {
  const std::string out = temp_dir("approach_bad") + "/x";
  Result r = pvm_cmd("approach --tracker bogus --trials 2 --out " + out);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("unknown tracker 'bogus'"), std::string::npos) << r.out;
  r = pvm_cmd("approach --tracker gt --trials 0 --out " + out);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("--trials"), std::string::npos) << r.out;
  r = pvm_cmd("approach --tracker pvm:/nonexistent/x.pvm --trials 1 --out " + out);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("x.pvm"), std::string::npos) << r.out;
  // A snapshot of a model without any readout can find no ball: refused before any trial (it ran them
  // all, 0 %, exit 0).
  {
    const std::string d = temp_dir("approach_noro");
    nlohmann::json tiny = read_json(pvm::test::source_path("model_zoo/tiny.json"));
    tiny["enable_readout"] = {0, 0};
    std::ofstream(d + "/noro.json") << tiny.dump();
    ASSERT_EQ(pvm_cmd("synth --scenes 1 --frames 4 --size 32 --out " + d + "/seq --no-progress").code, 0);
    Result t = pvm_cmd("train --model " + d + "/noro.json --data " + d + "/seq/ball_handheld_s1_000/frames --steps 2 --out " + d + "/t");
    ASSERT_EQ(t.code, 0) << t.out;
    r = pvm_cmd("approach --tracker pvm:" + d + "/t/final.pvm --trials 1 --out " + out);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("its model has no readout"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(out));
  }
  r = pvm_cmd("approach --tracker gt,gt --trials 1 --out " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("lists 'gt' twice"), std::string::npos) << r.out;
  r = pvm_cmd("approach --tracker Recorded:TLD1.0 --trials 1 --out " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("use a live tracker"), std::string::npos) << r.out;
  r = pvm_cmd("approach --tracker pvm: --trials 1 --out " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("needs the snapshot's path after 'pvm:'"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));
  r = pvm_cmd("approach --tracker gt,GT --trials 1 --out " + out);  // one tracker: names are not case-sensitive
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("lists 'GT' twice"), std::string::npos) << r.out;
  // A folder with its own videos/ (not an approach output) is refused and left alone.
  const std::string home = temp_dir("approach_bad") + "/home";
  fs::create_directories(home + "/videos");
  std::ofstream(home + "/videos/holiday.mp4") << "mine";
  r = pvm_cmd("approach --tracker gt --trials 1 --out " + home);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("already holds videos, which is not from an earlier `pvm approach`"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(home + "/videos/holiday.mp4"));
  r = pvm_cmd("approach --tracker pvm:r/x_y/final.pvm,pvm:r/x/y/final.pvm --trials 1 --out " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("give one video file name"), std::string::npos) << r.out;
  r = pvm_cmd("approach --tracker gt --trials 1 --settle -2 --out " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--settle -2"), std::string::npos) << r.out;
  for (const char* limit : {"1e8", "inf", "nan", "0"}) {  // 1e8 and inf once ran without end
    r = pvm_cmd(std::string("approach --tracker gt --trials 1 --time-limit ") + limit + " --out " + out);
    EXPECT_EQ(r.code, 2) << limit << ": " << r.out;
    EXPECT_NE(r.out.find("--time-limit"), std::string::npos) << r.out;
  }
  EXPECT_FALSE(fs::exists(out));
  // approach and bench write summary.json and summary.csv: neither overwrites the other's folder.
  const std::string bench_out = temp_dir("approach_bad") + "/bench";
  fs::create_directories(bench_out + "/results");
  std::ofstream(bench_out + "/report.html") << "<html></html>";
  r = pvm_cmd("approach --tracker gt --trials 1 --out " + bench_out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds the results of `pvm bench`"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(bench_out + "/summary.json"));
  const std::string approach_out = temp_dir("approach_bad") + "/appr";
  fs::create_directories(approach_out);
  std::ofstream(approach_out + "/trials.csv") << "tracker,trial\n";
  r = pvm_cmd("bench --trackers center --data " + approach_out + " --out " + approach_out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds the results of `pvm approach`"), std::string::npos) << r.out;
}

}  // namespace

// SIGINT or SIGTERM (Ctrl-C) stops synth and approach at a frame with 130 / 143, and nothing of the run
// is left: synth's hidden staging folder is removed (it once stayed until the next run), and an
// earlier approach output in --out is as it was.
TEST(SimCli, SynthAndApproachStoppedBySignalLeaveNothing) {
  const std::string dir = temp_dir("sim_signal");
  std::string log;
  int code = pvm::test::run_and_signal({PVM_EXE, "synth", "--scenes", "3", "--frames", "400", "--size", "48", "--out",
                                        dir + "/syn", "--no-progress"},
                                       dir + "/.syn.pvm-synth-partial", SIGTERM, log);
  EXPECT_EQ(code, 143) << log;
  EXPECT_NE(log.find("stopped by SIGTERM: nothing was written to --out"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir + "/.syn.pvm-synth-partial"));
  EXPECT_FALSE(fs::exists(dir + "/syn"));

  const std::string out = dir + "/approach";
  Result r = pvm_cmd("approach --tracker center --trials 1 --size 48 --seed 2 --out " + out + " --no-progress");
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string before = slurp(fs::path(out) / "trials.csv");
  code = pvm::test::run_and_signal({PVM_EXE, "approach", "--tracker", "gt", "--trials", "40", "--size", "48",
                                    "--videos", "40", "--out", out, "--no-progress"},
                                   out + "/.pvm-approach-partial", SIGINT, log);
  EXPECT_EQ(code, 130) << log;
  EXPECT_NE(log.find("stopped by SIGINT"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out + "/.pvm-approach-partial"));
  EXPECT_EQ(slurp(fs::path(out) / "trials.csv"), before);
}

namespace {

// A file-size limit (or a full disk) cuts the outputs off: synth's PNG frames and approach's videos
// were kept, exit 0; now the run fails, names the file, and leaves nothing.
TEST(SimCli, ShortWritesFailAndLeaveNothing) {
  const std::string dir = temp_dir("sim_short");
  Result r;
  r.code = run_command("bash -c 'ulimit -f 4; exec " + std::string(PVM_EXE) + " synth --scenes 1 --frames 6 --size 64 " +
                           "--out " + dir + "/s --no-progress'",
                       r.out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(".png: cannot be written"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/s"));
  r.code = run_command("bash -c 'ulimit -f 100; exec " + std::string(PVM_EXE) + " approach --tracker gt --trials 1 " +
                           "--size 96 --time-limit 3 --videos 1 --no-progress --out " + dir + "/a'",
                       r.out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("cannot write the trial video gt_trial000.mp4"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/a"));
}

}  // namespace
