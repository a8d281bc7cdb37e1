// End-to-end tests of the `pvm` command: help, info, train, resume identity, thread invariance on
// real video, and every bad-input case of the issue (one-line message, non-zero exit, no core dump,
// no partial file).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "test_support.h"

namespace fs = std::filesystem;
using pvm::test::run_command;
using pvm::test::source_path;
using pvm::test::temp_dir;

namespace {

const std::string kPvm = PVM_EXE;

struct Result {
  int code;
  std::string out;
};

Result pvm(const std::string& args) {
  Result r;
  r.code = run_command(kPvm + " " + args, r.out);
  return r;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A folder of PNG frames with a moving square: real decoding, made by the test.
std::string make_frames(const std::string& tag, int n = 40) {
  std::string dir = temp_dir(tag);
  for (int i = 0; i < n; ++i) {
    cv::Mat img(48, 64, CV_8UC3, cv::Scalar(40, 60, 80));
    cv::rectangle(img, cv::Rect((i * 3) % 50, (i * 2) % 34, 14, 14), cv::Scalar(30, 220, 90), -1);
    char name[32];
    std::snprintf(name, sizeof name, "/f%04d.png", i);
    cv::imwrite(dir + name, img);
  }
  return dir;
}

std::string state_hash(const std::string& snap) {
  Result r = pvm("info " + snap + " --json");
  EXPECT_EQ(r.code, 0) << r.out;
  return nlohmann::json::parse(r.out).at("state_hash").get<std::string>();
}

// Writes a spec derived from a zoo file with some keys replaced.
std::string derived_spec(const std::string& zoo, const nlohmann::json& changes, const std::string& dir) {
  std::ifstream in(source_path("model_zoo/" + zoo + ".json"));
  nlohmann::json j = nlohmann::json::parse(in);
  for (auto& [k, v] : changes.items()) j[k] = v;
  std::string path = dir + "/" + zoo + "_derived.json";
  std::ofstream(path) << j.dump(2);
  return path;
}

void expect_clean_failure(const Result& r, const std::string& needle) {
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_LT(r.code, 128) << "killed by a signal: " << r.out;
  EXPECT_NE(r.out.find(needle), std::string::npos) << "message lacks '" << needle << "': " << r.out;
  EXPECT_EQ(r.out.find("terminate called"), std::string::npos) << r.out;
}

TEST(Cli, HelpDocumentsSubcommandsAndFlags) {
  Result r = pvm("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("info"), std::string::npos);
  EXPECT_NE(r.out.find("train"), std::string::npos);
  r = pvm("train --help");
  EXPECT_EQ(r.code, 0);
  for (const char* flag : {"--model", "--resume", "--data", "--steps", "--threads", "--seed", "--out", "--snapshot-every",
                           "--log-every"})
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
}

// The code version that --version prints and every snapshot records is the tree's when pvm was built,
// not when the build folder was configured (it was stale after every later commit).
TEST(Cli, VersionIsTheSourceTreesAtBuildTime) {
  std::string described;
  if (run_command("git -C '" + source_path("") + "' describe --always --dirty --tags 2>/dev/null", described) != 0 ||
      described.empty())
    GTEST_SKIP() << "not a git checkout";
  while (!described.empty() && (described.back() == '\n' || described.back() == '\r')) described.pop_back();
  Result r = pvm("--version");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("(" + described + ")"), std::string::npos)
      << "pvm --version says " << r.out << " but the tree is " << described << " (rebuild after editing)";
}

TEST(Cli, InfoReferenceGreenBall) {
  Result r = pvm("info " + source_path("model_zoo/reference_experiment1_green_ball.json"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("350"), std::string::npos);
  EXPECT_NE(r.out.find("20,372,477"), std::string::npos);
  EXPECT_NE(r.out.find("1,873,796"), std::string::npos);
  r = pvm("info --json " + source_path("model_zoo/reference_experiment1_green_ball.json"));
  ASSERT_EQ(r.code, 0) << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["units"], 350);
  EXPECT_EQ(j["totals"]["predictor_params"], 20372477);
  EXPECT_EQ(j["totals"]["readout_params"], 1873796);
  // A model-zoo name, as bench-speed takes one (pvm info and train --model said "does not exist"),
  // from any folder (found beside the binary).
  r = pvm("info reference_experiment1_green_ball");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("20,372,477"), std::string::npos);
  const std::string dir = temp_dir("zoo_name");
  std::string out;
  EXPECT_EQ(run_command("cd " + dir + " && " + kPvm + " train --model tiny --data " + make_frames("zoo_frames", 4) +
                            " --steps 2 --out " + dir + "/r",
                        out),
            0)
      << out;
  EXPECT_EQ(pvm("info nosuch_model_xyz").code, 1);
}

TEST(Cli, TrainWritesLogAndSnapshotAndResumesBitIdentically) {
  std::string frames = make_frames("resume_frames");
  std::string a = temp_dir("resume_a"), b = temp_dir("resume_b");
  std::string spec = source_path("model_zoo/tiny.json");
  Result r = pvm("train --model " + spec + " --data " + frames + " --steps 600 --threads 2 --out " + a);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(a + "/final.pvm"));
  std::ifstream csv(a + "/train_log.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find("pred_err_L0"), std::string::npos);
  EXPECT_NE(header.find("persist_err_L0"), std::string::npos);
  r = pvm("train --model " + spec + " --data " + frames + " --steps 300 --threads 1 --out " + b);
  ASSERT_EQ(r.code, 0) << r.out;
  r = pvm("train --resume " + b + "/final.pvm --steps 300 --threads 3 --out " + b + "/cont");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(state_hash(a + "/final.pvm"), state_hash(b + "/cont/final.pvm"));
  // And the snapshot metadata says where it is.
  auto j = nlohmann::json::parse(pvm("info --json " + b + "/cont/final.pvm").out);
  EXPECT_EQ(j["step"], 600);
}

// A resume continues at the frame its snapshot reached, which is the same run only on the same data:
// a frame folder that changed since is refused with what changed, unless --data names the data again
// (then its frames start from the first, said on stderr).
TEST(Cli, ResumeRefusesDataThatChangedSinceTheSnapshot) {
  std::string frames = make_frames("changed_frames", 12);
  std::string dir = temp_dir("changed");
  std::string spec = source_path("model_zoo/tiny.json");
  ASSERT_EQ(pvm("train --model " + spec + " --data " + frames + " --steps 30 --out " + dir + "/a").code, 0);
  auto run = nlohmann::json::parse(pvm("info --json " + dir + "/a/final.pvm").out)["run"];
  EXPECT_EQ(run["data_fingerprint"]["frames_per_cycle"], 12);
  EXPECT_EQ(run["data_fingerprint"]["entries"][0]["files"], 12);

  fs::copy_file(frames + "/f0003.png", frames + "/f0100.png");
  Result r = pvm("train --resume " + dir + "/a/final.pvm --steps 5 --out " + dir + "/b");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("stopped at frame 30 of its data, and '" + frames +
                       "' holds 13 frame, video and label files now, 12 when the snapshot was written"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("give --data to train on it as it is now"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/b"));

  r = pvm("train --resume " + dir + "/a/final.pvm --data " + frames + " --steps 5 --out " + dir + "/c");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("holds 13 frame, video and label files now, 12 when the snapshot was written; the frames "
                       "start from the first"),
            std::string::npos)
      << r.out;
  // That run's snapshot records the data as it is now, so it resumes without complaint.
  EXPECT_EQ(pvm("train --resume " + dir + "/c/final.pvm --steps 5 --out " + dir + "/d").code, 0);

  // Restored: the first snapshot resumes again.
  fs::remove(frames + "/f0100.png");
  EXPECT_EQ(pvm("train --resume " + dir + "/a/final.pvm --steps 5 --out " + dir + "/e").code, 0);
}

TEST(Cli, ResumeAcrossTheQuirkFirstFrameDuplicate) {
  std::string frames = make_frames("quirk_frames");
  std::string dir = temp_dir("quirk");
  std::string spec = derived_spec("tiny", {{"compat_first_frame_duplicate", 1}}, dir);
  ASSERT_EQ(pvm("train --model " + spec + " --data " + frames + " --steps 50 --out " + dir + "/a").code, 0);
  ASSERT_EQ(pvm("train --model " + spec + " --data " + frames + " --steps 1 --out " + dir + "/b").code, 0);
  ASSERT_EQ(pvm("train --resume " + dir + "/b/final.pvm --steps 49 --out " + dir + "/c").code, 0);
  EXPECT_EQ(state_hash(dir + "/a/final.pvm"), state_hash(dir + "/c/final.pvm"));
}

// Bit-identical results for 1, 2 and 3 threads on real video, tiny and a real-sized model with all
// layers learning and all context on within the run.
TEST(Cli, SameStateHashForOneTwoThreeThreadsOnRealVideo) {
  PVM_REQUIRE_SHARED_DATA(data);
  std::string video = data + "/unlabeled/opencv_doc/vtest.avi";
  std::string dir = temp_dir("threads");
  std::string big = derived_spec("paper_green_ball",
                                 {{"delay_each_layer_learning", 20},
                                  {"delay_final_learning_rate", 40},
                                  {"final_learning_rate_at", 150},
                                  {"enable_lateral_at", 60},
                                  {"enable_feedback_at", 90}},
                                 dir);
  for (const std::string& spec : {source_path("model_zoo/tiny.json"), big}) {
    const int steps = spec == big ? 200 : 400;
    std::string hashes[3];
    for (int t = 1; t <= 3; ++t) {
      std::string out = dir + (spec == big ? "/big" : "/tiny") + std::to_string(t);
      Result r = pvm("train --model " + spec + " --data " + video + " --steps " + std::to_string(steps) +
                     " --threads " + std::to_string(t) + " --out " + out);
      ASSERT_EQ(r.code, 0) << r.out;
      hashes[t - 1] = state_hash(out + "/final.pvm");
    }
    EXPECT_EQ(hashes[0], hashes[1]) << spec;
    EXPECT_EQ(hashes[0], hashes[2]) << spec;
  }
}

// ---- bad input ----

TEST(CliBadInput, MalformedJsonNamesLineAndColumn) {
  std::string dir = temp_dir("bad_json");
  std::ofstream(dir + "/m.json") << "{\n  \"layer_shapes\": [4, 2\n  \"hidden_block_size\": 3\n}\n";
  Result r = pvm("train --model " + dir + "/m.json --data x --steps 1 --out " + dir);
  expect_clean_failure(r, "m.json:3:");
}

TEST(CliBadInput, UnknownKeySuggestsTheRightOne) {
  std::string dir = temp_dir("bad_key");
  std::string spec = derived_spec("tiny", {{"lateral_radus", 1}}, dir);
  Result r = pvm("info " + spec);
  expect_clean_failure(r, "did you mean 'lateral_radius'");
}

TEST(CliBadInput, WrongTypeAndImpossibleValue) {
  std::string dir = temp_dir("bad_type");
  Result r = pvm("info " + derived_spec("tiny", {{"hidden_block_size", "three"}}, dir));
  expect_clean_failure(r, "hidden_block_size");
  r = pvm("info " + derived_spec("tiny", {{"layer_shapes", {2, 4}}, {"readout_block_size", {2, 1}}}, dir));
  expect_clean_failure(r, "layer_shapes");
  r = pvm("info " + derived_spec("tiny", {{"readout_block_size", {2}}}, dir));
  expect_clean_failure(r, "readout_block_size");
}

// Specs too large for an int, for the topology or for the machine: a clean one-line failure each (once
// a degenerate model, an internal error, a hang and the out-of-memory killer), and nothing written.
TEST(CliBadInput, ModelsTooLargeFailCleanly) {
  std::string dir = temp_dir("too_large");
  Result r = pvm("info " + derived_spec("tiny", {{"hidden_block_size", 65536}}, dir));
  expect_clean_failure(r, "hidden size of 4294967296 values");
  r = pvm("info " + derived_spec("tiny", {{"layer_shapes", {2000, 1}}, {"readout_block_size", {1, 1}}}, dir));
  expect_clean_failure(r, "layer_shapes[0] = 2000");
  // A radius past the grid is the whole grid, at once.
  r = pvm("info " + derived_spec("tiny", {{"lateral_radius", 1e9}}, dir));
  EXPECT_EQ(r.code, 0) << r.out;
  const std::string huge = derived_spec("tiny",
                                        {{"layer_shapes", {64, 32, 16, 8, 4, 2, 1}},
                                         {"readout_block_size", {1, 1, 1, 1, 1, 1, 1}},
                                         {"enable_readout", {1, 1, 1, 1, 1, 1, 1}},
                                         {"input_block_size", 40},
                                         {"hidden_block_size", 60},
                                         {"lateral_radius", 2}},
                                        dir);
  r = pvm("train --model " + huge + " --data " + make_frames("too_large_frames", 3) + " --steps 1 --out " + dir + "/o");
  expect_clean_failure(r, "GB of memory — choose a smaller model");
  EXPECT_FALSE(fs::exists(dir + "/o/final.pvm"));
  r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data x --steps 1 --threads -2 --out " + dir +
          "/o2");
  expect_clean_failure(r, "--threads -2");
}

// Every usage error exits 2, those CLI11 finds while parsing too (they had CLI11's own codes, 104-114).
TEST(CliBadInput, ParseErrorsExitTwo) {
  for (const char* args : {"train --steps abc", "train --bogus", "nosuchcmd", "info", "train --steps 1 --steps 2",
                           "train --seed -1", "bench --seed -3", "synth --seed -1", "train --seed 18446744073709551616",
                           "train --console -1", "train --dashboard -5", "track --console -1"}) {
    Result r = pvm(args);
    EXPECT_EQ(r.code, 2) << args << ": " << r.out;
    // One line in pvm's form (CLI11's were two, without "pvm:").
    EXPECT_EQ(r.out.rfind("pvm", 0), 0u) << args << ": " << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << args << ": " << r.out;
  }
  Result conv = pvm("synth --scenes abc");
  EXPECT_NE(conv.out.find("pvm: --scenes: 'abc' is not a whole number — give one in decimal digits — pvm synth --help "
                          "lists the options"),
            std::string::npos)
      << conv.out;
  EXPECT_EQ(pvm("--help").code, 0);
  EXPECT_EQ(pvm("train --help").code, 0);
  // Options that contradict each other, or mean nothing without another.
  const std::string tiny = source_path("model_zoo/tiny.json");
  Result c = pvm("train --model " + tiny + " --data x --steps 1 --supervised-rate 0.1");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("add --supervised"), std::string::npos) << c.out;
  c = pvm("train --model " + tiny + " --data x --steps 1 --supervised --frozen");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("--frozen turns all learning off"), std::string::npos) << c.out;
  c = pvm("train --model " + tiny + " --data x --steps 1 --listen 0.0.0.0");  // once ignored without a word
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("--listen sets how the console and the dashboard listen, and neither is open"),
            std::string::npos) << c.out;
  c = pvm("track --snapshot x.pvm --data y --token abcdefghij");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("--token sets how"), std::string::npos) << c.out;
  c = pvm("train --resume x.pvm --steps 1 --seed 5");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("a resumed one keeps its own"), std::string::npos) << c.out;
  // A .pvm that is missing or too short is named as a snapshot, not as a model spec.
  const std::string dir = temp_dir("info_pvm");
  c = pvm("info " + dir + "/none.pvm");
  EXPECT_EQ(c.code, 1) << c.out;
  EXPECT_EQ(c.out.find("model spec"), std::string::npos) << c.out;
  ASSERT_EQ(mkfifo((dir + "/fifo.pvm").c_str(), 0644), 0);  // once blocked the open for good
  c = pvm("info " + dir + "/fifo.pvm");
  EXPECT_EQ(c.code, 1) << c.out;
  EXPECT_NE(c.out.find("not a regular file"), std::string::npos) << c.out;
  std::ofstream(dir + "/short.pvm") << "PVM";
  c = pvm("info " + dir + "/short.pvm");
  EXPECT_EQ(c.code, 1) << c.out;
  EXPECT_EQ(c.out.find("malformed JSON"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("short.pvm"), std::string::npos) << c.out;
  // Steps past 2^62 (a resumed step counter would overflow).
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data x --steps 9223372036854775807");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("at most 4611686018427387904"), std::string::npos) << r.out;
  // An unknown subcommand, at either level, is named with the ones there are.
  c = pvm("nosuchcmd --x 1");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("pvm: 'nosuchcmd' is not a subcommand — give one of info, train, bench"), std::string::npos)
      << c.out;
  c = pvm("data chek x");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("pvm data: 'chek' is not a subcommand — give one of check"), std::string::npos) << c.out;
  // An empty value (an unset shell variable) is refused, not taken for "not given".
  for (const char* args : {"track --snapshot s.pvm --data v.avi --out ''", "train --model m.json --data '' --steps 1",
                           "bench-speed --json ''", "data check ''"}) {
    c = pvm(args);
    EXPECT_EQ(c.code, 2) << args << ": " << c.out;
    EXPECT_NE(c.out.find("was given an empty value"), std::string::npos) << args << ": " << c.out;
  }
  // Tracker lists: an empty entry is refused (once dropped silently); blanks around names are trimmed.
  c = pvm("bench --trackers 'center,,null' --data x --out " + dir + "/b");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("'center,,null' has an empty entry"), std::string::npos) << c.out;
  const std::string seq = dir + "/seq";
  fs::create_directories(seq);
  for (int i = 0; i < 3; ++i) cv::imwrite(seq + "/" + std::to_string(i) + ".png", cv::Mat(24, 32, CV_8UC3, cv::Scalar(50, 90, 20)));
  std::ofstream(seq + "/boxes.csv") << "1,1,5,5\n1,1,5,5\n1,1,5,5\n";
  c = pvm("bench --trackers 'center, nosuch' --data " + seq + " --out " + dir + "/b");
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("unknown tracker 'nosuch'"), std::string::npos) << c.out;
  // A FIFO given as data is not "missing".
  ASSERT_EQ(mkfifo((dir + "/fifo_data").c_str(), 0644), 0);
  c = pvm("data check " + dir + "/fifo_data");
  EXPECT_EQ(c.code, 1) << c.out;
  EXPECT_NE(c.out.find("is neither a file nor a folder"), std::string::npos) << c.out;
}

// Integer options past their type's range: CLI11 read --steps and --max-frames 99999999999999999999 as
// 9223372036854775807 (train said so, render rendered every frame), and an int one failed as "Could not
// convert"; "0x10" was 16. Now a one-line error naming the option, the value and the range, exit 2, for
// every integer option of every subcommand, before anything is read or written.
TEST(CliBadInput, IntegerOptionsOutsideTheirRangeAreOneLineErrors) {
  const std::string dir = temp_dir("int_range");
  const std::string tiny = source_path("model_zoo/tiny.json");
  const std::string big = "99999999999999999999";
  // An option with only its type's range is told too large or too small (its command checks its own
  // limits after parsing); a seed or a port is given its range.
  const std::string int64_max = "is too large — give a whole number in decimal digits that is at most 9223372036854775807";
  const std::string int_max = "is too large — give a whole number in decimal digits that is at most 2147483647";
  struct Case {
    std::string args, needle;
  };
  const Case cases[] = {
      {"train --model " + tiny + " --data x --steps " + big,
       "--steps: " + big + " " + int64_max},
      {"train --model " + tiny + " --data x --steps 1 --snapshot-every " + big,
       "--snapshot-every: " + big + " is too large"},
      {"train --model " + tiny + " --data x --steps 1 --log-every -" + big,
       "--log-every: -" + big +
           " is too small — give a whole number in decimal digits that is at least -9223372036854775808"},
      {"train --model " + tiny + " --data x --steps 1 --threads 2147483648",
       "--threads: 2147483648 " + int_max},
      {"train --model " + tiny + " --data x --steps 1 --seed -1",
       "--seed: -1 is out of range — give a whole number from 0 to 18446744073709551615"},
      {"train --model " + tiny + " --data x --steps 1 --seed 18446744073709551616",
       "--seed: 18446744073709551616 is out of range"},
      {"train --model " + tiny + " --data x --steps 0x10",
       "--steps: '0x10' is not a whole number — give one in decimal digits —"},
      {"train --model " + tiny + " --data x --steps 1e3", "--steps: '1e3' is not a whole number"},
      // A control character is shown escaped, so the message stays one line (a newline split it in two).
      {"train --model " + tiny + " --data x --steps '1\n2'", "--steps: '1\\n2' is not a whole number"},
      {"train --model " + tiny + " --data x --steps 1 --seed '7\x01'", "--seed: '7\\x01' is not a whole number"},
      {"train --model " + tiny + " --data x --steps 1 --console 99999999999999999999",
       "--console: " + big + " is not a port"},
      {"render --snapshot s.pvm --data x --out " + dir + "/r.mp4 --max-frames " + big,
       "--max-frames: " + big + " " + int64_max},
      {"render --snapshot s.pvm --data x --out " + dir + "/r.mp4 --png-every " + big,
       "--png-every: " + big + " " + int_max},
      {"track --snapshot s.pvm --data x --max-frames " + big, "--max-frames: " + big + " is too large"},
      {"synth --scenes 1 --frames " + big + " --out " + dir + "/s",
       "--frames: " + big + " " + int_max},
      {"synth --scenes 3000000000 --frames 10 --out " + dir + "/s", "--scenes: 3000000000 is too large"},
      {"bench --trackers null --data x --out " + dir + "/b --jobs " + big, "--jobs: " + big + " is too large"},
      {"approach --tracker gt --out " + dir + "/a --trials 1e3", "--trials: '1e3' is not a whole number"},
      {"bench-speed --model tiny --threads 1,99999999999", "--threads: 99999999999 is too large"},
  };
  for (const auto& c : cases) {
    Result r = pvm(c.args);
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.out;
    EXPECT_EQ(r.out.rfind("pvm: ", 0), 0u) << c.args << ": " << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find("--help lists the options"), std::string::npos) << c.args << ": " << r.out;
  }
  EXPECT_TRUE(fs::is_empty(dir));
  // Values in range keep their own checks, after parsing.
  Result r = pvm("render --snapshot s.pvm --data x --out " + dir + "/r.mp4 --max-frames -1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--max-frames -1: give a number of frames >= 1"), std::string::npos) << r.out;
  r = pvm("train --model " + tiny + " --data x --steps 9223372036854775807");
  EXPECT_NE(r.out.find("--steps 9223372036854775807: at most 4611686018427387904"), std::string::npos) << r.out;
}

// Whole numbers in range read as before, in decimal: blanks around them and a sign are fine, and a
// leading zero is not octal ("010" was 8 steps, and a seed 010, which the seed check took for decimal,
// ran seed 8).
TEST(Cli, IntegerOptionsReadInDecimal) {
  const std::string frames = make_frames("int_decimal_frames", 12);
  const std::string dir = temp_dir("int_decimal");
  const std::string tiny = source_path("model_zoo/tiny.json");
  Result r = pvm("train --model " + tiny + " --data " + frames +
                 " --steps 010 --seed 010 --log-every ' 5' --threads +1 --no-progress --out " + dir + "/t");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto info = nlohmann::json::parse(pvm("info --json " + dir + "/t/final.pvm").out);
  EXPECT_EQ(info["step"], 10);
  EXPECT_EQ(info["seed"], 10);
  r = pvm("render --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir +
          "/r.mp4 --settle 1 --max-frames 5");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("pvm render: 5 frames"), std::string::npos) << r.out;
}

// Paths need not be UTF-8 on Linux: a data folder named with a byte 0xff trains and snapshots (the
// snapshot's metadata, JSON, once failed to serialise it after every step had run).
TEST(Cli, NonUtf8PathsWork) {
  const std::string frames = make_frames("nonutf8_frames", 4);
  const std::string odd = temp_dir("nonutf8") + "/frames\xff";
  fs::rename(frames, odd);
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data '" + odd + "' --steps 3 --out '" +
                 odd + "_out'");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(pvm("info --json '" + odd + "_out/final.pvm'").code, 0);
  // The snapshot keeps the path byte for byte (run.data_hex), so a resume finds the data again and
  // continues at its frame.
  r = pvm("train --resume '" + odd + "_out/final.pvm' --steps 2 --out '" + odd + "_out2'");
  ASSERT_EQ(r.code, 0) << r.out;
  auto run = nlohmann::json::parse(pvm("info --json '" + odd + "_out2/final.pvm'").out)["run"];
  EXPECT_EQ(run["frames_delivered"], 5);
  EXPECT_EQ(run["data_hex"].size(), 1u);
}

TEST(CliBadInput, MissingDataPath) {
  std::string dir = temp_dir("bad_data");
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + dir + "/nope.mp4 --steps 5 --out " + dir);
  expect_clean_failure(r, "nope.mp4");
  EXPECT_FALSE(fs::exists(dir + "/final.pvm"));
  // An --out folder made for the run is removed again when the data fails (it was left empty).
  r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + dir + "/nope.mp4 --steps 5 --out " +
          dir + "/new/run");
  expect_clean_failure(r, "nope.mp4");
  EXPECT_FALSE(fs::exists(dir + "/new/run"));
}

TEST(CliBadInput, ZeroFrameVideoAndEmptyFolderAndAbsentCamera) {
  std::string dir = temp_dir("bad_video");
  std::ofstream(dir + "/empty.avi").close();
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + dir + "/empty.avi --steps 5 --out " + dir + "/o1");
  expect_clean_failure(r, "empty.avi");
  // FFmpeg's own log lines ("moov atom not found") no longer come before pvm's one line.
  std::ofstream(dir + "/empty.mp4").close();
  r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + dir + "/empty.mp4 --steps 5 --out " + dir + "/o4");
  expect_clean_failure(r, "empty.mp4");
  EXPECT_EQ(r.out.find("moov atom"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  fs::create_directories(dir + "/nothing");
  r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + dir + "/nothing --steps 5 --out " + dir + "/o2");
  expect_clean_failure(r, "nothing");
  r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data camera:97 --steps 5 --out " + dir + "/o3");
  expect_clean_failure(r, "camera:97");
}

// One training run at a time in an output folder (two wrote over each other's snapshots and ran their
// logs together, both exit 0); a run resumed into a folder whose log has other columns (another
// model's) is refused instead of appending rows of another width.
TEST(CliBadInput, OneRunAtATimeInAnOutputFolderAndLogsOfOneModel) {
  const std::string frames = make_frames("lock_frames", 10);
  const std::string dir = temp_dir("lock_out");
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string log = dir + "/bg.txt";
    if (!std::freopen(log.c_str(), "a", stdout) || !std::freopen(log.c_str(), "a", stderr)) _exit(126);
    execl(kPvm.c_str(), kPvm.c_str(), "train", "--model", source_path("model_zoo/small.json").c_str(), "--data",
          frames.c_str(), "--steps", "100000000", "--no-progress", "--out", (dir + "/a").c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 1200 && !fs::exists(dir + "/a/train_log.csv"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 5 --out " +
                 dir + "/a");
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("another pvm train is writing into"), std::string::npos) << r.out;
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 130) << slurp(dir + "/bg.txt");
  EXPECT_FALSE(fs::exists(dir + "/a/.pvm-train.lock"));
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 5 --out " +
                dir + "/t").code, 0);
  const std::string log_before = slurp(dir + "/t/train_log.csv");
  r = pvm("train --resume " + dir + "/a/final.pvm --steps 5 --out " + dir + "/t");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds another run (final.pvm)"), std::string::npos) << r.out;
  EXPECT_EQ(slurp(dir + "/t/train_log.csv"), log_before);
  fs::remove(dir + "/t/final.pvm");  // a log alone: still another model's
  r = pvm("train --resume " + dir + "/a/final.pvm --steps 5 --out " + dir + "/t");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is the log of another model"), std::string::npos) << r.out;
  EXPECT_EQ(slurp(dir + "/t/train_log.csv"), log_before);
}

// Ctrl-C while the data is still being read (a long video) leaves nothing: exit 130 and no output
// folder (an empty one stayed).
TEST(CliBadInput, SigintWhileTheDataIsReadLeavesNothing) {
  const std::string dir = temp_dir("sigint_read");
  {
    cv::VideoWriter vw(dir + "/long.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25, cv::Size(640, 480));
    ASSERT_TRUE(vw.isOpened());
    cv::Mat img(480, 640, CV_8UC3);  // about 1.5 s to read: the signal comes 0.3 s in
    for (int i = 0; i < 3000; ++i) {
      img.setTo(cv::Scalar(i % 256, (3 * i) % 256, 90));
      vw.write(img);
    }
  }
  std::string log;
  const int code = pvm::test::run_and_signal({kPvm, "train", "--model", source_path("model_zoo/tiny.json"), "--data",
                                              dir + "/long.avi", "--steps", "5", "--out", dir + "/o"},
                                             dir + "/o", SIGINT, log);
  EXPECT_EQ(code, 130) << log;
  EXPECT_NE(log.find("stopped by SIGINT: while the data was being read"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir + "/o"));
}

// Output folders are made once the inputs have opened: a missing snapshot, video or model left them.
TEST(CliBadInput, BadInputsLeaveNoOutputFolders) {
  const std::string dir = temp_dir("no_folders");
  Result r = pvm("track --snapshot " + dir + "/none.pvm --data " + dir + "/x.avi --out " + dir + "/a/sub/b.csv");
  EXPECT_EQ(r.code, 1) << r.out;
  r = pvm("render --snapshot " + dir + "/none.pvm --data " + dir + "/x.avi --out " + dir + "/b/sub/r.mp4");
  EXPECT_EQ(r.code, 1) << r.out;
  r = pvm("bench-speed --model " + dir + "/none.json --json " + dir + "/c/sub/x.json");
  EXPECT_EQ(r.code, 2) << r.out;
  for (const char* d : {"/a", "/b", "/c"}) EXPECT_FALSE(fs::exists(dir + d)) << d;
}

// A run started with a relative --data resumes from any folder: snapshots keep the data paths absolute
// (the relative path was looked up from the new folder, naming a path the user never typed there).
TEST(Cli, ResumeFromAnotherFolderFindsTheData) {
  const std::string frames = make_frames("relative_data", 10);
  const fs::path parent = fs::path(frames).parent_path();
  const std::string name = fs::path(frames).filename().string();
  const std::string dir = temp_dir("relative_data_out");
  Result r;
  r.code = run_command("cd " + parent.string() + " && " + kPvm + " train --model " +
                           source_path("model_zoo/tiny.json") + " --data " + name + " --steps 10 --threads 1 --out " +
                           dir + "/a",
                       r.out);
  ASSERT_EQ(r.code, 0) << r.out;
  r.code = run_command("cd / && " + kPvm + " train --resume " + dir + "/a/final.pvm --steps 10 --threads 1 --out " +
                           dir + "/b",
                       r.out);
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                " --steps 20 --threads 1 --out " + dir + "/c").code, 0);
  EXPECT_EQ(state_hash(dir + "/b/final.pvm"), state_hash(dir + "/c/final.pvm"));
  // The project moved: the recorded absolute path is gone, the path as typed finds the data from the
  // new place, and the run continues as it would have (its fingerprint still checks the data).
  const std::string moved = temp_dir("relative_data_moved");
  fs::copy(frames, moved + "/" + name);
  fs::rename(frames, frames + "_gone");
  r.code = run_command("cd " + moved + " && " + kPvm + " train --resume " + dir + "/a/final.pvm --steps 10 --threads 1 "
                           "--out " + dir + "/d",
                       r.out);
  fs::rename(frames + "_gone", frames);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(state_hash(dir + "/d/final.pvm"), state_hash(dir + "/c/final.pvm"));
}

// Frames streamed from disk (too many to cache) are decoded as they are played: a damaged one found part
// way stops the run with the file named, and final.pvm keeps the steps before it (they were lost).
TEST(CliBadInput, DamagedFrameFoundPartWayKeepsTheRunSoFar) {
  const std::string frames = make_frames("damaged_late", 12);
  std::ofstream(frames + "/f0005.png", std::ios::trunc) << "damaged";
  const std::string dir = temp_dir("damaged_late_out");
  Result r;
  r.code = run_command("PVM_FRAME_CACHE_MIB=0 " + kPvm + " train --model " + source_path("model_zoo/tiny.json") +
                           " --data " + frames + " --steps 50 --no-progress --out " + dir + "/o",
                       r.out);
  expect_clean_failure(r, "f0005.png");
  EXPECT_NE(r.out.find("training stopped at step 5"), std::string::npos) << r.out;
  const Result info = pvm("info --json " + dir + "/o/final.pvm");
  ASSERT_EQ(info.code, 0) << info.out;
  EXPECT_EQ(nlohmann::json::parse(info.out).value("step", -1), 5);
}

// A label or other text file given as --data is refused (FFmpeg drew .txt files as video, and pvm
// trained on pictures of the text); hidden files in a frame folder are not frames (a macOS "._" file
// stopped training, a hidden thumbnail was played as a frame).
TEST(CliBadInput, TextFilesAreNotVideosAndHiddenFilesAreNotFrames) {
  const std::string frames = make_frames("hidden_frames", 12);
  std::string dir = temp_dir("text_data");
  std::ofstream(dir + "/groundtruth_rect.txt") << std::string(400, 'x') << "\n1,2,3,4\n5,6,7,8\n";
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + dir +
                 "/groundtruth_rect.txt --steps 5 --out " + dir + "/o1");
  expect_clean_failure(r, "is a text file (.txt), not a video");
  std::ofstream(frames + "/._f0001.png") << "Mac OS X        not an image";
  cv::imwrite(frames + "/.thumb.png", cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)));
  r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 5 --out " + dir +
          "/o2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("12 frames a cycle"), std::string::npos) << r.out;
}

TEST(CliBadInput, CorruptTruncatedMismatchedAndNonSnapshots) {
  std::string frames = make_frames("snap_frames", 10);
  std::string dir = temp_dir("bad_snap");
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 20 --out " + dir).code, 0);
  std::string good = dir + "/final.pvm";
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  {
    std::string c = bytes;
    c[c.size() / 2] ^= 0x5A;
    std::ofstream(dir + "/corrupt.pvm", std::ios::binary) << c;
  }
  std::ofstream(dir + "/trunc.pvm", std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  Result r = pvm("train --resume " + dir + "/corrupt.pvm --steps 5 --out " + dir + "/o1");
  expect_clean_failure(r, "corrupt.pvm");
  r = pvm("train --resume " + dir + "/trunc.pvm --steps 5 --out " + dir + "/o2");
  expect_clean_failure(r, "trunc.pvm");
  r = pvm("train --resume " + source_path("model_zoo/tiny.json") + " --steps 5 --out " + dir + "/o3");
  expect_clean_failure(r, "not a pvm snapshot");
  r = pvm("train --resume " + good + " --model " + source_path("model_zoo/tiny.json") + " --steps 5 --out " + dir + "/o4");
  expect_clean_failure(r, "exactly one of --model");
  r = pvm("info " + dir + "/trunc.pvm");
  expect_clean_failure(r, "trunc.pvm");
}

TEST(CliBadInput, UnwritableOutputFolder) {
  std::string frames = make_frames("unwritable_frames", 5);
  std::string dir = temp_dir("unwritable");
  std::ofstream(dir + "/afile") << "x";
  Result r = pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 5 --out " + dir + "/afile/sub");
  expect_clean_failure(r, "afile/sub");
}

TEST(CliBadInput, DiskFullWhileWritingSnapshotLeavesNoPartialFile) {
  std::string frames = make_frames("full_frames", 5);
  std::string dir = temp_dir("diskfull");
  // RLIMIT_FSIZE makes every write past 2 MB fail (EFBIG), as a full disk would (ENOSPC).
  Result r;
  r.code = run_command("bash -c 'ulimit -f 2048; exec " + kPvm + " train --model " +
                           source_path("model_zoo/paper_green_ball.json") + " --data " + frames +
                           " --steps 2 --threads 1 --out " + dir + "'",
                       r.out);
  expect_clean_failure(r, "final.pvm");
  EXPECT_FALSE(fs::exists(dir + "/final.pvm"));
  EXPECT_FALSE(fs::exists(dir + "/train_log.csv"));  // the log of a run with no snapshot (it stayed)
  EXPECT_FALSE(fs::exists(dir + "/.pvm-train.lock"));
  for (auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

// A video cut short by a full disk (here a file-size limit) was committed with exit 0 (OpenCV's writer
// reports no errors): it is read back first. Two outputs of one name are refused; stills that a failed
// render had written over a user's files of the same names removed them.
TEST(CliBadInput, VideosCutShortByAFullDiskAreErrorsAndStillsAreStaged) {
  const std::string frames = make_frames("video_full_frames", 40);
  const std::string dir = temp_dir("video_full");
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames +
                " --steps 5 --out " + dir + "/t").code, 0);
  std::ofstream(dir + "/keep.csv") << "mine";
  for (const std::string& cmd : {"render --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir +
                                    "/r.mp4",
                                "track --snapshot " + dir + "/t/final.pvm --data " + frames + " --video " + dir +
                                    "/v.mp4",
                                // An AVI's header says all its frames even when they were cut off.
                                "track --snapshot " + dir + "/t/final.pvm --data " + frames + " --video " + dir +
                                    "/v.avi --out " + dir + "/keep.csv"}) {
    Result r;
    r.code = run_command("bash -c 'ulimit -f 4; exec " + kPvm + " " + cmd + "'", r.out);  // 4 KiB
    expect_clean_failure(r, "cannot be read back");
  }
  EXPECT_FALSE(fs::exists(dir + "/r.mp4"));
  EXPECT_FALSE(fs::exists(dir + "/v.mp4"));
  EXPECT_FALSE(fs::exists(dir + "/v.avi"));
  EXPECT_EQ(slurp(dir + "/keep.csv"), "mine");  // not replaced by the boxes of a run whose video failed
  for (auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
  Result r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir + "/same.mp4 --video " +
                 dir + "/same.mp4");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--out and --video name the same file"), std::string::npos) << r.out;
  // Boxes written where the data's labels go (FOLDER.csv beside a folder, boxes.csv in it) broke that
  // data for data check, bench and --supervised.
  for (const std::string& label : {frames + ".csv", frames + "/boxes.csv"}) {
    r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + label);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("is where the labels of"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(label));
  }
  // Temporary files of a killed run (its process gone) are removed by the next run to that output; a
  // live process's are not.
  std::ofstream(dir + "/b.partial.4194000.3.csv") << "stale";
  const std::string live = dir + "/b.partial." + std::to_string(getpid()) + ".0.csv";
  std::ofstream(live) << "live";
  // A model without any readout: said so (the advice to train it with --supervised could not work).
  const std::string noro = derived_spec("tiny", {{"enable_readout", {0, 0}}}, dir);
  ASSERT_EQ(pvm("train --model " + noro + " --data " + frames + " --steps 3 --out " + dir + "/noro").code, 0);
  r = pvm("track --snapshot " + dir + "/noro/final.pvm --data " + frames + " --max-frames 2 --out " + dir + "/n.csv");
  EXPECT_NE(r.out.find("has no readout (enable_readout is 0 on every layer)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("--supervised"), std::string::npos) << r.out;
  // A snapshot whose readout was never taught tracks nothing: said, as pvm bench says it.
  r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --max-frames 2 --out " + dir + "/b.csv");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("was never trained with --supervised"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/b.partial.4194000.3.csv"));
  EXPECT_TRUE(fs::exists(live));
  std::ofstream(dir + "/keep_000000.png") << "precious";
  std::ofstream(frames + "/f0003.png", std::ios::trunc) << "damaged";
  r = pvm("render --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir + "/keep.mp4 --png-every 1");
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_EQ(slurp(dir + "/keep_000000.png"), "precious");
  EXPECT_FALSE(fs::exists(dir + "/keep_000001.png"));
}

// pvm track writes its boxes and video whole or not at all: a frame that fails to decode part way leaves
// neither (it left a few rows and a short video); SIGINT (how a camera run ends) keeps what was tracked.
TEST(CliBadInput, TrackOutputsAreWholeOrAbsent) {
  std::string frames = make_frames("track_whole_frames", 40);
  std::string dir = temp_dir("track_whole");
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 5 --out " +
                dir + "/t")
                .code,
            0);
  std::ofstream(frames + "/zzzz_bad.png") << "not an image";
  Result r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir + "/b.csv --video " +
                 dir + "/b.mp4");
  expect_clean_failure(r, "zzzz_bad.png");
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_TRUE(fs::is_directory(e.path())) << e.path();
  fs::remove(frames + "/zzzz_bad.png");

  pid_t pid = fork();
  if (pid == 0) {
    std::string out = dir + "/log.txt";
    freopen(out.c_str(), "w", stdout);
    freopen(out.c_str(), "a", stderr);
    execl(kPvm.c_str(), kPvm.c_str(), "track", "--snapshot", (dir + "/t/final.pvm").c_str(), "--data", frames.c_str(),
          "--settle", "20000", "--out", (dir + "/s.csv").c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // The partial file exists once the handlers are in place.
  auto partial = [&] {
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().rfind("s.partial.", 0) == 0) return true;
    return false;
  };
  for (int i = 0; i < 1200 && !partial(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  std::ifstream csv(dir + "/s.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "frame,x,y,w,h,score");
  EXPECT_FALSE(partial());
  // An output that is a symbolic link is written through it (renaming over it replaced the link, and a
  // device such as /dev/null with a plain file); an output that is an input is refused.
  std::ofstream(dir + "/real.csv") << "x";
  fs::create_symlink("real.csv", dir + "/link.csv");
  r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --max-frames 2 --out " + dir + "/link.csv");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::is_symlink(dir + "/link.csv"));
  std::ifstream real(dir + "/real.csv");
  std::getline(real, header);
  EXPECT_EQ(header, "frame,x,y,w,h,score");
  r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir + "/t/final.pvm");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is one of the inputs"), std::string::npos) << r.out;
  EXPECT_EQ(pvm("info " + dir + "/t/final.pvm").code, 0);
}

// track's video has every frame, resized to the first frame's size when a frame differs (the writer
// dropped such frames, so the video no longer matched the boxes); missing output folders are made; a
// --video without a video extension is refused before any work.
TEST(Cli, TrackVideoKeepsEveryFrameAndMakesItsFolders) {
  std::string frames = make_frames("track_sizes_frames", 6);
  std::string dir = temp_dir("track_sizes");
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 5 --out " +
                dir + "/t")
                .code,
            0);
  cv::imwrite(frames + "/f0003.png", cv::Mat(60, 80, CV_8UC3, cv::Scalar(10, 200, 30)));  // 80x60 among 64x48
  Result r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --out " + dir + "/new/a/b.csv --video " +
                 dir + "/new/v.avi");
  ASSERT_EQ(r.code, 0) << r.out;
  cv::VideoCapture cap(dir + "/new/v.avi");
  int n = 0;
  cv::Mat f;
  while (cap.read(f)) {
    EXPECT_EQ(f.size(), cv::Size(64, 48));
    ++n;
  }
  EXPECT_EQ(n, 6);
  std::ifstream csv(dir + "/new/a/b.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 6);
  r = pvm("track --snapshot " + dir + "/t/final.pvm --data " + frames + " --video " + dir + "/v.txt");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("give a video file name ending in .mp4 (or .avi)"), std::string::npos) << r.out;
}

TEST(CliBadInput, SigintDuringSnapshotWritesStopsCleanlyWithAValidSnapshot) {
  std::string frames = make_frames("sigint_frames", 10);
  std::string dir = temp_dir("sigint");
  std::string spec = derived_spec("paper_green_ball", {{"layer_shapes", {8, 4, 2, 1}}, {"readout_block_size", {1, 2, 4, 8}},
                                                       {"enable_readout", {1, 1, 1, 1}}}, dir);
  pid_t pid = fork();
  if (pid == 0) {
    std::string out = dir + "/log.txt";
    freopen(out.c_str(), "w", stdout);
    freopen(out.c_str(), "a", stderr);
    execl(kPvm.c_str(), kPvm.c_str(), "train", "--model", spec.c_str(), "--data", frames.c_str(), "--steps", "100000",
          "--snapshot-every", "1", "--threads", "1", "--out", (dir + "/run").c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait until snapshots are being written, then interrupt (almost all time is spent writing them).
  for (int i = 0; i < 1200 && !fs::exists(dir + "/run/snapshot_0000000003.pvm"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  Result r = pvm("info " + dir + "/run/final.pvm");
  EXPECT_EQ(r.code, 0) << r.out;
  for (auto& e : fs::directory_iterator(dir + "/run")) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
    if (e.path().extension() == ".pvm") {
      EXPECT_EQ(pvm("info " + e.path().string()).code, 0) << e.path();
    }
  }
}

}  // namespace

namespace {

// Render's outputs never land among its inputs: inside the --data folder its video and stills were read
// as frames by the next run, and stills named like the input images replaced them. --settle is bounded
// (signals are seen between frames).
TEST(CliBadInput, RenderKeepsItsOutputsAwayFromItsInputs) {
  const std::string frames = make_frames("render_inputs", 4);
  const std::string dir = temp_dir("render_inputs_run");
  ASSERT_EQ(pvm("train --model " + source_path("model_zoo/tiny.json") + " --data " + frames + " --steps 3 --out " +
                dir + "/t")
                .code,
            0);
  const std::string snap = dir + "/t/final.pvm";
  Result r = pvm("render --snapshot " + snap + " --data " + frames + " --out " + frames + "/sub/r.mp4");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is inside the --data folder"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(frames + "/sub"));
  // A single image, and a still of the same name as it.
  fs::create_directories(dir + "/img");
  fs::copy_file(frames + "/f0000.png", dir + "/img/m_000000.png");
  const std::string before = slurp(dir + "/img/m_000000.png");
  r = pvm("render --snapshot " + snap + " --data " + dir + "/img/m_000000.png --out " + dir +
          "/img/m.mp4 --png-every 1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("would replace an input"), std::string::npos) << r.out;
  EXPECT_EQ(slurp(dir + "/img/m_000000.png"), before);
  EXPECT_FALSE(fs::exists(dir + "/img/m.mp4"));
  for (const std::string& cmd : {"render --snapshot " + snap + " --data " + frames + " --out " + dir + "/s.mp4",
                                "track --snapshot " + snap + " --data " + frames + " --out " + dir + "/s.csv"}) {
    r = pvm(cmd + " --settle 100001");
    EXPECT_EQ(r.code, 2) << cmd << ": " << r.out;
    EXPECT_NE(r.out.find("--settle 100001: at most 100000 steps per frame"), std::string::npos) << r.out;
  }
}

}  // namespace

namespace {

std::vector<std::string> log_rows_without_speed(const std::string& csv) {
  std::ifstream in(csv);
  std::vector<std::string> rows;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    const size_t a = line.find(','), b = line.find(',', a + 1);
    rows.push_back(line.substr(0, a) + line.substr(b));  // without steps_per_s
  }
  return rows;
}

// A run resumed from a snapshot written between two log rows logs the same means as a run never
// stopped (its first row averaged only the steps since the resume).
TEST(Cli, ResumedLogRowsAverageTheSameStepsAsARunNeverStopped) {
  const std::string frames = make_frames("log_window_frames", 12);
  const std::string dir = temp_dir("log_window");
  const std::string tiny = source_path("model_zoo/tiny.json");
  Result r = pvm("train --model " + tiny + " --data " + frames + " --steps 40 --log-every 8 --snapshot-every 20 --out " +
                 dir + "/u");
  ASSERT_EQ(r.code, 0) << r.out;
  fs::create_directories(dir + "/v");
  fs::copy_file(dir + "/u/snapshot_0000000020.pvm", dir + "/v/s20.pvm");
  r = pvm("train --resume " + dir + "/v/s20.pvm --steps 20 --out " + dir + "/v");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto whole = log_rows_without_speed(dir + "/u/train_log.csv");
  const auto resumed = log_rows_without_speed(dir + "/v/train_log.csv");
  ASSERT_EQ(whole.size(), 5u);
  ASSERT_EQ(resumed.size(), 3u);
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(resumed[i], whole[i + 2]) << i;
  // A folder with the log of a run killed before any snapshot (an experiment's priming stage), resumed
  // into from a snapshot elsewhere: its rows past the snapshot's step are dropped (they were repeated).
  fs::create_directories(dir + "/w");
  fs::copy_file(dir + "/u/train_log.csv", dir + "/w/train_log.csv");
  r = pvm("train --resume " + dir + "/u/snapshot_0000000020.pvm --steps 20 --out " + dir + "/w");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(log_rows_without_speed(dir + "/w/train_log.csv"), whole);
}

}  // namespace
