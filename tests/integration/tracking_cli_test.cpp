// End-to-end tests of the tracking side of `pvm`: supervised training (Experiment 1), readout-only
// priming (Experiment 2), `pvm bench` with its report, `pvm track`, `pvm data check`.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <thread>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "pvm/dataset.h"
#include "pvm/network_snapshot.h"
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

// A labeled sequence in pvm's own format: a green disc bouncing over a checkerboard, leaving the
// frame now and then (absent frames).
std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::string state_hash_of(const std::string& snap) {
  Result r = pvm_cmd("info --json " + snap);
  EXPECT_EQ(r.code, 0) << r.out;
  return nlohmann::json::parse(r.out).value("state_hash", "");
}

std::string make_labeled(const std::string& tag, int n, int seed) {
  std::string dir = temp_dir(tag) + "/seq";
  std::vector<cv::Mat> frames;
  std::vector<pvm::MaybeBox> boxes;
  double x = 20, y = 30, vx = 2.3 + seed, vy = 1.3;
  for (int i = 0; i < n; ++i) {
    cv::Mat img(72, 96, CV_8UC3);
    for (int r = 0; r < img.rows; ++r)
      for (int c = 0; c < img.cols; ++c)
        img.at<cv::Vec3b>(r, c) = cv::Vec3b(80 + 40 * ((r / 12 + c / 12) % 2), 70, 90);
    x += vx;
    y += vy;
    if (x < -25 || x > 110) vx = -vx;
    if (y < 5 || y > 65) vy = -vy;
    cv::circle(img, cv::Point(static_cast<int>(x), static_cast<int>(y)), 9, cv::Scalar(40, 200, 60), -1);
    cv::Rect vis = cv::Rect(static_cast<int>(x) - 9, static_cast<int>(y) - 9, 19, 19) & cv::Rect(0, 0, 96, 72);
    frames.push_back(img);
    boxes.push_back(vis.area() > 30 ? pvm::MaybeBox(pvm::Box{vis.x, vis.y, vis.width, vis.height}) : std::nullopt);
  }
  pvm::write_pvm_sequence(dir, "disc" + std::to_string(seed), frames, boxes);
  return dir;
}

// Copies of the predictor and readout weights of a snapshot.
void split_params(const std::string& snap, std::vector<float>& pred, std::vector<float>& readout) {
  pvm::LoadedNetwork ln = pvm::load_network(snap, 1);
  const auto& p = ln.net->params();
  pred.clear();
  readout.clear();
  for (const auto& L : ln.net->layouts()) {
    for (const auto& m : L.predictor) pred.insert(pred.end(), p.begin() + m.w, p.begin() + m.w + m.size());
    for (const auto& m : L.readout)
      readout.insert(readout.end(), p.begin() + m.w, p.begin() + m.w + m.size());
  }
}

TEST(TrackingCli, SupervisedTrainingThenPrimingFreezesThePredictor) {
  std::string seq = make_labeled("sup_seq", 80, 0);
  std::string dir = temp_dir("sup_run");
  std::string tiny = source_path("model_zoo/tiny.json");
  // A fresh model's weights (0 steps is not allowed, so 1 unsupervised step gives the initial readout).
  ASSERT_EQ(pvm_cmd("train --model " + tiny + " --data " + seq + "/frames --steps 1 --out " + dir + "/init").code, 0);
  Result r = pvm_cmd("train --model " + tiny + " --supervised --supervised-rate 0.05 --data " + seq +
                     " --steps 400 --log-every 100 --out " + dir + "/exp1");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream csv(dir + "/exp1/train_log.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find("readout_err_L0"), std::string::npos);
  std::vector<float> p0, r0, p1, r1, p2, r2;
  split_params(dir + "/init/final.pvm", p0, r0);
  split_params(dir + "/exp1/final.pvm", p1, r1);
  EXPECT_NE(p0, p1) << "Experiment 1: the predictor learns";
  EXPECT_NE(r0, r1) << "Experiment 1: the readout learns";
  // Experiment 2: priming trains only the readouts; the predictor does not change at all.
  r = pvm_cmd("train --resume " + dir + "/exp1/final.pvm --prime --supervised --supervised-rate 0.02 --data " + seq +
              " --steps 300 --out " + dir + "/exp2");
  ASSERT_EQ(r.code, 0) << r.out;
  split_params(dir + "/exp2/final.pvm", p2, r2);
  EXPECT_EQ(p1, p2) << "priming must not touch the predictor";
  EXPECT_NE(r1, r2) << "priming trains the readout";
  auto info = nlohmann::json::parse(pvm_cmd("info --json " + dir + "/exp2/final.pvm").out);
  EXPECT_EQ(info["learning"]["predictor_frozen"], true);
  EXPECT_DOUBLE_EQ(info["learning"]["readout_lr"].get<double>(), 0.02);
  // A supervised run resumed without --supervised goes on supervised; with --no-supervised it plays its
  // labeled data as plain frames (a labeled dataset was refused as "a folder with no images").
  r = pvm_cmd("train --resume " + dir + "/exp1/final.pvm --steps 5 --out " + dir + "/w");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("goes on supervised"), std::string::npos) << r.out;
  r = pvm_cmd("train --resume " + dir + "/exp1/final.pvm --no-supervised --steps 5 --out " + dir + "/w2");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("80 frames a cycle"), std::string::npos) << r.out;
  r = pvm_cmd("train --model " + tiny + " --data " + seq + " --steps 100 --out " + dir + "/plain");
  EXPECT_EQ(r.code, 0) << r.out;
  const std::string plain = state_hash_of(dir + "/plain/final.pvm");
  r = pvm_cmd("train --model " + tiny + " --data " + seq + "/frames --steps 100 --out " + dir + "/plain2");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(state_hash_of(dir + "/plain2/final.pvm"), plain) << "the dataset's frames are its frames folder's";
  // A priming run resumed without its labels: said so (it blamed a --prime nobody gave).
  r = pvm_cmd("train --resume " + dir + "/exp2/final.pvm --no-supervised --data " + seq + "/frames --steps 5 --out " +
              dir + "/pr");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is from a priming run"), std::string::npos) << r.out;
  r = pvm_cmd("train --resume " + dir + "/init/final.pvm --prime --data " + seq + " --steps 5 --out " + dir + "/x");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--prime needs"), std::string::npos) << r.out;
  r = pvm_cmd("train --model " + tiny + " --supervised --data " + seq + "/frames --steps 5 --out " + dir + "/y");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("no labels"), std::string::npos) << r.out;
  // A model without readouts has nothing to teach.
  std::ofstream(dir + "/noread.json") << R"({"layer_shapes": [2, 1], "input_block_size": 4, "hidden_block_size": 3,
      "readout_block_size": [2, 2], "enable_readout": [0, 0]})";
  r = pvm_cmd("train --model " + dir + "/noread.json --supervised --data " + seq + " --steps 5 --out " + dir + "/nr");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("this model has none (enable_readout is 0 on every layer)"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/nr"));
  // A rate of 0 is honoured (it once fell back to the spec's); negative and NaN rates are refused.
  r = pvm_cmd("train --resume " + dir + "/exp1/final.pvm --prime --supervised --supervised-rate 0 --data " + seq +
              " --steps 5 --out " + dir + "/zero");
  ASSERT_EQ(r.code, 0) << r.out;
  info = nlohmann::json::parse(pvm_cmd("info --json " + dir + "/zero/final.pvm").out);
  EXPECT_EQ(info["learning"]["readout_lr"].get<double>(), 0.0);
  for (const char* bad : {"-1", "nan"}) {
    r = pvm_cmd("train --model " + tiny + " --supervised --supervised-rate " + bad + " --data " + seq +
                " --steps 5 --out " + dir + "/neg");
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("--supervised-rate"), std::string::npos) << r.out;
  }
  EXPECT_FALSE(fs::exists(dir + "/neg/final.pvm"));
}

TEST(TrackingCli, BenchWritesReportAndTrackWritesBoxesAndVideo) {
  std::string train = make_labeled("bench_train", 60, 0);
  std::string test = make_labeled("bench_test", 50, 1);
  std::string dir = temp_dir("bench_run");
  std::string tiny = source_path("model_zoo/tiny.json");
  ASSERT_EQ(pvm_cmd("train --model " + tiny + " --supervised --supervised-rate 0.05 --data " + train +
                    " --steps 200 --snapshot-every 100 --out " + dir + "/t")
                .code,
            0);
  Result r = pvm_cmd("bench --trackers pvm:" + dir + "/t/snapshot_0000000100.pvm,pvm:" + dir +
                     "/t/final.pvm,gt,null,center,csrt --data " + test + " --out " + dir + "/b --videos");
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"report.html", "summary.csv", "summary.json", "per_sequence.csv", "success.png",
                        "precision.png", "accuracy.png", "training.png"})
    EXPECT_TRUE(fs::exists(dir + "/b/" + f)) << f;
  EXPECT_TRUE(fs::exists(dir + "/b/videos/disc1.mp4"));
  auto j = nlohmann::json::parse(std::ifstream(dir + "/b/summary.json"));
  // The ground-truth tracker is perfect: IoU 1 on every present frame, TN on every absent one.
  bool saw_gt = false;
  for (const auto& t : j["trackers"]) {
    if (t["tracker"] == "gt") {
      saw_gt = true;
      EXPECT_GT(t["total"]["auc"].get<double>(), 0.98) << t.dump();
      EXPECT_DOUBLE_EQ(t["total"]["accuracy_at_1"].get<double>(), 1.0);
      EXPECT_EQ(t["total"]["fp"].get<int>(), 0);
      EXPECT_EQ(t["total"]["fn"].get<int>(), 0);
    }
  }
  EXPECT_TRUE(saw_gt) << j.dump().substr(0, 400);
  std::string html((std::istreambuf_iterator<char>(std::ifstream(dir + "/b/report.html").rdbuf())), {});
  EXPECT_NE(html.find("<svg"), std::string::npos);
  // pvm track on a video made from the test frames.
  cv::VideoWriter vw(dir + "/clip.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 20, cv::Size(96, 72));
  pvm::SequenceFrames frames(pvm::load_sequences(test)[0]);
  cv::Mat f;
  int n = 0;
  while (frames.next(f)) {
    vw.write(f);
    ++n;
  }
  vw.release();
  r = pvm_cmd("track --snapshot " + dir + "/t/final.pvm --data " + dir + "/clip.avi --out " + dir + "/track.csv --video " +
              dir + "/track.mp4");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream boxes(dir + "/track.csv");
  int lines = 0;
  for (std::string line; std::getline(boxes, line);) ++lines;
  EXPECT_EQ(lines, n + 1);
  EXPECT_GT(fs::file_size(dir + "/track.mp4"), 1000u);
  // A negative count is a usage error (it once meant "all frames").
  r = pvm_cmd("track --snapshot " + dir + "/t/final.pvm --data " + dir + "/clip.avi --max-frames -5 --out " + dir +
              "/b2.csv");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--max-frames -5: give a number of frames >= 1"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/b2.csv"));
  r = pvm_cmd("track --snapshot " + dir + "/t/final.pvm --data " + dir + "/clip.avi --resolution 0");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--resolution 0 is outside 8..4096"), std::string::npos) << r.out;
  // bench: bad numbers, one sequence given twice, an output folder blocked by a file: all before any work.
  struct Bad {
    std::string args, part;
  };
  const Bad bads[] = {{" --resolution 100000", "--resolution 100000 is outside"},
                      {" --settle -1", "--settle -1"},
                      {" --jobs 0", "--jobs 0"},
                      {" --data " + test, "two sequences are both named"}};
  for (const Bad& b : bads) {
    r = pvm_cmd("bench --trackers null --data " + test + b.args + " --out " + dir + "/bad");
    EXPECT_EQ(r.code, 2) << b.args << ": " << r.out;
    EXPECT_NE(r.out.find(b.part), std::string::npos) << r.out;
  }
  r = pvm_cmd("bench --trackers center,Center --data " + test + " --out " + dir + "/bad");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("lists 'Center' twice"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/bad/summary.json"));
  // An --out that is a file; and a folder that holds names bench writes without being a bench output (a
  // home folder with its own videos/): refused, nothing of it touched (a run replaces only an earlier
  // bench run's outputs).
  std::ofstream(dir + "/blocked_file") << "x";
  r = pvm_cmd("bench --trackers null --data " + test + " --out " + dir + "/blocked_file");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("cannot create the output folder"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("internal error"), std::string::npos) << r.out;
  fs::create_directories(dir + "/home/videos");
  std::ofstream(dir + "/home/videos/holiday.mp4") << "mine";
  r = pvm_cmd("bench --trackers null --videos --data " + test + " --out " + dir + "/home");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("already holds videos, which is not from an earlier `pvm bench`"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/home/videos/holiday.mp4"));
  EXPECT_FALSE(fs::exists(dir + "/home/.pvm-bench-partial"));
  // Unknown tracker and missing snapshot: clear errors before any work.
  r = pvm_cmd("bench --trackers csrt,nosuch --data " + test + " --out " + dir + "/c");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("nosuch"), std::string::npos) << r.out;
  r = pvm_cmd("bench --trackers pvm:" + dir + "/missing.pvm --data " + test + " --out " + dir + "/d");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("missing.pvm"), std::string::npos) << r.out;
}

// bench's results inside a data folder would be read as sequences by the next run over it.
TEST(TrackingCli, BenchRefusesAnOutputFolderInsideItsData) {
  const std::string seq = make_labeled("bench_inside", 6, 1);
  const std::string root = fs::path(seq).parent_path().string();
  for (const std::string& out : {seq + "/results", root + "/runs/b", seq}) {
    Result r = pvm_cmd("bench --trackers center --data " + root + " --out " + out);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("--out " + out + " is inside the data folder " + root), std::string::npos) << r.out;
  }
  EXPECT_FALSE(fs::exists(seq + "/results"));
  EXPECT_FALSE(fs::exists(root + "/runs"));
  // Beside it is fine.
  Result r = pvm_cmd("bench --trackers center --data " + root + " --out " + root + "_results");
  EXPECT_EQ(r.code, 0) << r.out;
}

// A second run into the same --out replaces the first one's outputs whole; a run that fails leaves the
// earlier report as it was, and nothing of its own.
TEST(TrackingCli, BenchReplacesEarlierOutputsOnlyWhenItSucceeds) {
  const std::string seq = make_labeled("bench_rerun", 8, 2);
  const std::string out = temp_dir("bench_rerun_out") + "/b";
  Result r = pvm_cmd("bench --trackers gt,null,center --data " + seq + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_TRUE(fs::exists(out + "/results/null"));
  ASSERT_TRUE(fs::exists(out + "/presence_null.png"));
  std::ofstream(out + "/my_notes.txt") << "mine";
  r = pvm_cmd("bench --trackers gt --data " + seq + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(out + "/results/null"));
  EXPECT_FALSE(fs::exists(out + "/presence_null.png"));
  EXPECT_TRUE(fs::exists(out + "/results/gt"));
  EXPECT_TRUE(fs::exists(out + "/my_notes.txt"));  // not pvm's: left alone
  EXPECT_FALSE(fs::exists(out + "/.pvm-bench-partial"));
  const std::string report = slurp(out + "/summary.csv");
  // A failing run (a frame that does not decode, in a second sequence) keeps that report.
  const std::string bad = temp_dir("bench_rerun_bad") + "/broken";
  fs::create_directories(bad);
  for (int i = 0; i < 3; ++i) cv::imwrite(bad + "/" + std::to_string(i) + ".png", cv::Mat(30, 40, CV_8UC3, cv::Scalar(9, 9, 9)));
  std::ofstream(bad + "/2.png") << "not a png";
  std::ofstream(bad + "/boxes.csv") << "1,1,5,5\n1,1,5,5\n1,1,5,5\n";
  r = pvm_cmd("bench --trackers gt,center --data " + seq + " --data " + bad + " --out " + out);
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_EQ(slurp(out + "/summary.csv"), report);
  EXPECT_FALSE(fs::exists(out + "/results/center"));
  EXPECT_FALSE(fs::exists(out + "/.pvm-bench-partial"));
  // And a failing run into a new folder leaves no folder.
  r = pvm_cmd("bench --trackers gt --data " + bad + " --out " + out + "_new");
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(out + "_new"));
}

// Two snapshots whose tracker names coincide would share their result folder.
TEST(TrackingCli, BenchRefusesTrackersOfOneName) {
  const std::string seq = make_labeled("bench_names", 4, 3);
  const std::string dir = temp_dir("bench_names_snap");
  ASSERT_EQ(pvm_cmd("train --model " + source_path("model_zoo/tiny.json") + " --data " + seq + "/frames --steps 5 --out " +
                    dir + "/a/snap").code,
            0);
  fs::create_directories(dir + "/b/snap");
  fs::copy_file(dir + "/a/snap/final.pvm", dir + "/b/snap/final.pvm");
  Result r = pvm_cmd("bench --trackers pvm:" + dir + "/a/snap/final.pvm,pvm:" + dir + "/b/snap/final.pvm --data " + seq +
                     " --out " + dir + "/out");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("are both named 'pvm:snap/final' in the report"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  // A snapshot whose readout was never taught is benchmarked with a warning.
  r = pvm_cmd("bench --trackers pvm:" + dir + "/a/snap/final.pvm --data " + seq + " --out " + dir + "/out");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("was never trained with --supervised"), std::string::npos) << r.out;
}

// What `pvm data check` calls errors, bench and supervised training refuse too: frames of another size
// (the pvm protocol's resizing once hid them) and boxes entirely outside the image.
TEST(TrackingCli, BenchAndSupervisedTrainingRefuseMixedSizesAndBoxesOutside) {
  const std::string root = temp_dir("bench_sizes");
  const std::string sizes = root + "/sizes", outside = root + "/outside";
  fs::create_directories(sizes);
  fs::create_directories(outside);
  for (int i = 0; i < 4; ++i) {
    cv::imwrite(sizes + "/" + std::to_string(i) + ".png", cv::Mat(30, i == 2 ? 50 : 40, CV_8UC3, cv::Scalar(90, 90, 90)));
    cv::imwrite(outside + "/" + std::to_string(i) + ".png", cv::Mat(30, 40, CV_8UC3, cv::Scalar(90, 90, 90)));
  }
  std::ofstream(sizes + "/boxes.csv") << "1,1,5,5\n1,1,5,5\n1,1,5,5\n1,1,5,5\n";
  std::ofstream(outside + "/boxes.csv") << "1,1,5,5\n100,100,5,5\n1,1,5,5\n1,1,5,5\n";
  const std::string tiny = source_path("model_zoo/tiny.json");
  for (const char* protocol : {"pvm", "otb"}) {
    Result r = pvm_cmd(std::string("bench --protocol ") + protocol + " --trackers gt --data " + sizes + " --out " + root +
                       "/o1");
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_NE(r.out.find("frame 2 is 50x30 but earlier frames are 40x30"), std::string::npos) << r.out;
    r = pvm_cmd(std::string("bench --protocol ") + protocol + " --trackers gt --data " + outside + " --out " + root +
                "/o2");
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_NE(r.out.find("the box of frame 1 (x,y,w,h = 100,100,5,5) lies entirely outside the 40x30 image"),
              std::string::npos)
        << r.out;
  }
  Result r = pvm_cmd("train --model " + tiny + " --supervised --data " + sizes + " --steps 5 --out " + root + "/t1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("frame 2 is 50x30 but earlier frames are 40x30"), std::string::npos) << r.out;
  r = pvm_cmd("train --model " + tiny + " --supervised --data " + outside + " --steps 5 --out " + root + "/t2");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("lies entirely outside the 40x30 image"), std::string::npos) << r.out;
}

TEST(TrackingCli, DataCheckReportsFileAndLine) {
  std::string good = make_labeled("check_good", 10, 0);
  Result r = pvm_cmd("data check " + good);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("ok: 1 sequence"), std::string::npos) << r.out;
  // An OTB folder with one label line too few and an inverted box.
  std::string bad = temp_dir("check_bad") + "/Seq";
  fs::create_directories(bad + "/img");
  for (int i = 1; i <= 4; ++i)
    cv::imwrite(bad + "/img/" + std::string(i < 10 ? "000" : "00") + std::to_string(i) + ".jpg",
                cv::Mat(40, 50, CV_8UC3, cv::Scalar(1, 2, 3)));
  std::ofstream(bad + "/groundtruth_rect.txt") << "1,1,10,10\n2,2,-5,10\n3,3,10,10\n";
  r = pvm_cmd("data check " + bad);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("groundtruth_rect.txt:2:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("groundtruth_rect.txt"), std::string::npos) << r.out;
}

}  // namespace

namespace {

TEST(TrackingCli, ExperimentsOneAndTwoEndToEnd) {
  std::string train = make_labeled("exp_train", 60, 0);
  std::string test = make_labeled("exp_test", 40, 1);
  std::string dir = temp_dir("exp_cfg");
  nlohmann::json c1 = {{"model", source_path("model_zoo/tiny.json")},
                       {"snapshots", {100, 200}},
                       {"train", {train}},
                       {"test", {test}},
                       {"supervised_rate", 0.05},
                       {"trackers", "null,center"},
                       {"threads", 1}};
  std::ofstream(dir + "/exp1.json") << c1.dump();
  Result r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/e1/train/snapshot_0000000100.pvm"));
  EXPECT_TRUE(fs::exists(dir + "/e1/train/final.pvm"));
  auto j = nlohmann::json::parse(std::ifstream(dir + "/e1/bench/summary.json"));
  EXPECT_EQ(j["trackers"].size(), 4u);  // null, center and two snapshots
  // What was benchmarked: each snapshot by path and state hash, the data, the options, the build.
  ASSERT_EQ(j["run"]["snapshots"].size(), 2u) << j["run"].dump();
  EXPECT_EQ(j["run"]["snapshots"][0]["path"], dir + "/e1/train/snapshot_0000000100.pvm");
  EXPECT_EQ(j["run"]["snapshots"][0]["state_hash"], state_hash_of(dir + "/e1/train/snapshot_0000000100.pvm"));
  EXPECT_EQ(j["run"]["snapshots"][1]["training_steps"], 200);
  EXPECT_EQ(j["run"]["data"][0], test);
  EXPECT_NE(j["run"]["code_version"].get<std::string>().find(PVM_VERSION), std::string::npos);
  EXPECT_TRUE(fs::exists(dir + "/e1/bench/training.png"));
  // Running it again reuses the finished training stage, and the benchmark of the same snapshots on the
  // same data with the same options (it was redone on every run).
  const auto summary_time = fs::last_write_time(dir + "/e1/bench/summary.json");
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("reusing training"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("reusing benchmark"), std::string::npos) << r.out;
  EXPECT_EQ(fs::last_write_time(dir + "/e1/bench/summary.json"), summary_time);
  // Another pvm bench into that folder replaced the results: not reused (the record alone vouched).
  ASSERT_EQ(pvm_cmd("bench --trackers null --data " + test + " --out " + dir + "/e1/bench").code, 0);
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("running benchmark again: the results there are not of these snapshots"), std::string::npos)
      << r.out;
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(dir + "/e1/bench/summary.json"))["trackers"].size(), 4u);
  // Another option of the benchmark, or other test data, runs it again.
  nlohmann::json c1s = c1;
  c1s["settle"] = 3;
  std::ofstream(dir + "/exp1s.json") << c1s.dump();
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1s.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("reusing training"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("running benchmark again: 'settle' changed"), std::string::npos) << r.out;
  std::ofstream(test + "/notes.txt") << "a data file more\n";
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1s.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("running benchmark again: 'data_fingerprint' changed"), std::string::npos) << r.out;
  fs::remove(test + "/notes.txt");
  // A stage stopped part way (its final.pvm at step 100, as SIGINT leaves it) is continued, bit-exactly;
  // it was once reused as if finished.
  const std::string finished = state_hash_of(dir + "/e1/train/final.pvm");
  fs::copy_file(dir + "/e1/train/snapshot_0000000100.pvm", dir + "/e1/train/final.pvm",
                fs::copy_options::overwrite_existing);
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("continuing training from step 100 of 200"), std::string::npos) << r.out;
  EXPECT_EQ(state_hash_of(dir + "/e1/train/final.pvm"), finished);
  EXPECT_NE(r.out.find("running benchmark again: "), std::string::npos) << r.out;  // settle 0 again
  // The same snapshots (state hashes) on the same data: the benchmark just written is reused.
  const auto again = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  EXPECT_NE(again.out.find("reusing benchmark"), std::string::npos) << again.out;
  // Its training data changed since (same paths): the stage is neither reused nor continued on it (it
  // was reused, or continued on the new data from its first frame, as the configured run).
  std::ofstream(train + "/notes.txt") << "a file more in the training data\n";
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("training in " + dir + "/e1/train was trained on its data as it was, and"), std::string::npos)
      << r.out;
  fs::copy_file(dir + "/e1/train/snapshot_0000000100.pvm", dir + "/e1/train/final.pvm",
                fs::copy_options::overwrite_existing);
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("frame, video and label files now"), std::string::npos) << r.out;
  fs::remove(train + "/notes.txt");
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(state_hash_of(dir + "/e1/train/final.pvm"), finished);
  // Killed outright before final.pvm (only the periodic snapshot at step 100 left): it goes on from
  // there (pvm train refused a new model into the folder, and the experiment could not go on).
  fs::remove(dir + "/e1/train/final.pvm");
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("continuing training from step 100 of 200"), std::string::npos) << r.out;
  EXPECT_EQ(state_hash_of(dir + "/e1/train/final.pvm"), finished);
  // A stage from another configuration is refused, not reused.
  nlohmann::json c1b = c1;
  c1b["snapshots"] = {100, 300};
  std::ofstream(dir + "/exp1b.json") << c1b.dump();
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1b.json --out " + dir + "/e1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("was run with another configuration ('snapshot_at' differs)"), std::string::npos) << r.out;
  // Without its stage.json, the stage's own snapshot decides the seed and model (it was reused unchecked).
  fs::remove(dir + "/e1/train/stage.json");
  nlohmann::json c1seed = c1;
  c1seed["seed"] = 7;
  std::ofstream(dir + "/exp1_seed.json") << c1seed.dump();
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1_seed.json --out " + dir + "/e1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("training in " + dir + "/e1/train was run with another configuration ('seed' differs from "
                       "its snapshot final.pvm; the folder has no stage.json)"),
            std::string::npos)
      << r.out;
  nlohmann::json c1m = c1;
  c1m["model_overrides"] = {{"tau", 0.25}};
  std::ofstream(dir + "/exp1_model.json") << c1m.dump();
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1_model.json --out " + dir + "/e1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("('model' differs from its snapshot final.pvm; the folder has no stage.json)"), std::string::npos)
      << r.out;
  EXPECT_EQ(state_hash_of(dir + "/e1/train/final.pvm"), finished);
  r = pvm_cmd("experiment exp1 --config " + dir + "/exp1.json --out " + dir + "/e1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("reusing training"), std::string::npos) << r.out;

  nlohmann::json c2 = {{"model", source_path("model_zoo/tiny.json")},
                       {"snapshots", {100, 150}},
                       {"pretrain", {train + "/frames"}},
                       {"prime", {train}},
                       {"prime_rates", {0.05, 0.01}},
                       {"prime_steps", 50},
                       {"test", {test}},
                       {"trackers", "null"},
                       {"threads", 1}};
  std::ofstream(dir + "/exp2.json") << c2.dump();
  r = pvm_cmd("experiment exp2 --config " + dir + "/exp2.json --out " + dir + "/e2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/e2/bench_rate_0.05/report.html"));
  EXPECT_TRUE(fs::exists(dir + "/e2/bench_rate_0.01/report.html"));
  EXPECT_TRUE(fs::exists(dir + "/e2/prime_rate_0.01_from_0000000150/final.pvm"));
  // Priming from step 100 for 50 steps wrote a snapshot nobody asked for at step 102 (its interval was
  // prime_steps + 1 on steps that count on from 100).
  for (const auto& e : fs::directory_iterator(dir + "/e2/prime_rate_0.05_from_0000000100"))
    EXPECT_NE(e.path().filename().string().rfind("snapshot_", 0), 0u) << e.path();
  // The pretraining redone with another seed: the priming stages (same paths, same rates) continued
  // other snapshots than they were primed from, and were reused as if they had.
  fs::remove_all(dir + "/e2/pretrain");
  c2["seed"] = 7;
  std::ofstream(dir + "/exp2.json", std::ios::trunc) << c2.dump();
  r = pvm_cmd("experiment exp2 --config " + dir + "/exp2.json --out " + dir + "/e2");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("('resume_state_hash' differs)"), std::string::npos) << r.out;
  // Config errors name the file and the key.
  std::ofstream(dir + "/bad.json") << R"({"model": "x.json", "snapshot": [1]})";
  r = pvm_cmd("experiment exp1 --config " + dir + "/bad.json");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("unknown key 'snapshot'"), std::string::npos) << r.out;
}

// A priming stage's record names the seed and model it ran with: those of the snapshot it continues,
// which its own snapshot has too (it said "seed": 1 and "model": null, the defaults). A record written
// so by an earlier pvm is still reused, and rewritten with the snapshot's; one with another seed is not.
TEST(TrackingCli, PrimingStageRecordsTheSeedAndModelOfItsSnapshot) {
  const std::string train = make_labeled("prime_rec_train", 30, 0);
  const std::string test = make_labeled("prime_rec_test", 12, 1);
  const std::string dir = temp_dir("prime_rec");
  const nlohmann::json c = {{"model", source_path("model_zoo/tiny.json")},
                            {"snapshots", {20}},
                            {"pretrain", {train + "/frames"}},
                            {"prime", {train}},
                            {"prime_rates", {0.05}},
                            {"prime_steps", 10},
                            {"test", {test}},
                            {"trackers", ""},
                            {"seed", 7},
                            {"threads", 1}};
  std::ofstream(dir + "/exp2.json") << c.dump();
  const std::string cmd = "experiment exp2 --config " + dir + "/exp2.json --out " + dir + "/e2";
  Result r = pvm_cmd(cmd);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string stage = dir + "/e2/prime_rate_0.05_from_0000000020";
  const auto record = nlohmann::json::parse(std::ifstream(stage + "/stage.json"));
  const auto primed = nlohmann::json::parse(pvm_cmd("info --json " + stage + "/final.pvm").out);
  const auto pretrained = nlohmann::json::parse(pvm_cmd("info --json " + dir + "/e2/pretrain/final.pvm").out);
  EXPECT_EQ(record["seed"], 7);
  EXPECT_EQ(record["seed"], primed["seed"]);
  ASSERT_TRUE(record["model"].is_object()) << record.dump();
  EXPECT_EQ(record["model"], primed["spec"]);
  EXPECT_EQ(record["model"], pretrained["spec"]);
  EXPECT_EQ(record["model"]["name"], "tiny");
  EXPECT_EQ(record["resume_state_hash"], pretrained["state_hash"]);
  // The record an earlier pvm wrote (and older still: without the resumed snapshot's hash) is reused.
  nlohmann::json old = record;
  old["seed"] = 1;
  old["model"] = nullptr;
  old.erase("resume_state_hash");
  std::ofstream(stage + "/stage.json", std::ios::trunc) << old.dump(2);
  const std::string primed_hash = state_hash_of(stage + "/final.pvm");
  r = pvm_cmd(cmd);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("said seed 1 and model null; it now names the seed (7) and model of " + dir +
                       "/e2/pretrain/final.pvm"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("reusing priming"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("reusing benchmark"), std::string::npos) << r.out;
  // Rewritten with the seed and model its own snapshot has; the resumed snapshot's hash, which such a
  // record cannot vouch for, is not added.
  nlohmann::json rewritten = record;
  rewritten.erase("resume_state_hash");
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(stage + "/stage.json")), rewritten);
  EXPECT_EQ(state_hash_of(stage + "/final.pvm"), primed_hash);
  r = pvm_cmd(cmd);  // now as this pvm writes it: nothing to say
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out.find("said seed 1"), std::string::npos) << r.out;
  // Another seed or model in the record is another configuration, as before.
  nlohmann::json other = record;
  other["seed"] = 3;
  std::ofstream(stage + "/stage.json", std::ios::trunc) << other.dump(2);
  r = pvm_cmd(cmd);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("was run with another configuration ('seed' differs)"), std::string::npos) << r.out;
  other = old;
  other["seed"] = 7;
  other["model"] = {{"name", "tiny"}};
  std::ofstream(stage + "/stage.json", std::ios::trunc) << other.dump(2);
  r = pvm_cmd(cmd);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("was run with another configuration ('model' differs)"), std::string::npos) << r.out;
  // Such a record of a stage primed from a pretraining since redone with another seed: the stage's own
  // snapshot (seed 7) is not what the new pretraining (seed 9) would give, so it is not reused.
  std::ofstream(stage + "/stage.json", std::ios::trunc) << old.dump(2);
  fs::remove_all(dir + "/e2/pretrain");
  nlohmann::json c9 = c;
  c9["seed"] = 9;
  std::ofstream(dir + "/exp2.json", std::ios::trunc) << c9.dump();
  r = pvm_cmd(cmd);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find(stage + " was run with another configuration ('seed' differs)"), std::string::npos) << r.out;
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(stage + "/stage.json")), old);  // not rewritten
  EXPECT_EQ(state_hash_of(stage + "/final.pvm"), primed_hash);
}

// A stage record that cannot be written stops the experiment before the stage runs, with exit 1 (a
// failure while running, not a bad option) and the file named.
TEST(TrackingCli, ExperimentStageRecordThatCannotBeWrittenExitsOne) {
  const std::string seq = make_labeled("exp_rec_seq", 10, 0);
  const std::string dir = temp_dir("exp_rec");
  const nlohmann::json c = {{"model", source_path("model_zoo/tiny.json")}, {"snapshots", {5}},
                            {"train", {seq}}, {"test", {seq}}, {"trackers", "null"}, {"threads", 1}};
  std::ofstream(dir + "/c.json") << c.dump();
  fs::create_directories(dir + "/e1/train/stage.json.partial");  // in the way of the record's temporary file
  const Result r = pvm_cmd("experiment exp1 --config " + dir + "/c.json --out " + dir + "/e1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("cannot write " + dir + "/e1/train/stage.json"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/e1/train/final.pvm"));
  EXPECT_FALSE(fs::exists(dir + "/e1/train/stage.json"));
}

// An experiment stopped by SIGINT exits 130 like `pvm train`, with its training stage's final.pvm part
// way (which the next run continues: ExperimentsOneAndTwoEndToEnd).
TEST(TrackingCli, ExperimentStoppedBySigintExits130) {
  const std::string seq = make_labeled("exp_sig_seq", 10, 0);
  const std::string dir = temp_dir("exp_sig");
  const nlohmann::json c = {{"model", source_path("model_zoo/tiny.json")}, {"snapshots", {100000000}},
                            {"train", {seq}}, {"test", {seq}}, {"trackers", "null"}, {"threads", 1}};
  std::ofstream(dir + "/c.json") << c.dump();
  const pid_t pid = ::fork();
  if (pid == 0) {
    const std::string log = dir + "/log.txt";
    if (!std::freopen(log.c_str(), "w", stdout) || !std::freopen(log.c_str(), "a", stderr)) ::_exit(126);
    ::execl(PVM_EXE, PVM_EXE, "experiment", "exp1", "--config", (dir + "/c.json").c_str(), "--out",
            (dir + "/out").c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  for (int i = 0; i < 1200 && !fs::exists(dir + "/out/train/train_log.csv"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130) << slurp(dir + "/log.txt");
  EXPECT_NE(slurp(dir + "/log.txt").find("run the same command again to continue it"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir + "/out/train/final.pvm"));
}

// Ctrl-C on a bench stops it at a frame with 130, and nothing of the run is left in --out: the staging
// folder is removed (it once stayed until the next run) and an earlier bench's outputs are as they were.
TEST(TrackingCli, BenchStoppedBySigintLeavesTheEarlierOutputs) {
  const std::string seq = make_labeled("bench_sig_seq", 1500, 0);
  const std::string out = temp_dir("bench_sig") + "/out";
  Result r = pvm_cmd("bench --trackers null --data " + seq + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string before = slurp(out + "/summary.json");
  std::string log;
  const int code = pvm::test::run_and_signal({PVM_EXE, "bench", "--trackers", "csrt,kcf", "--data", seq, "--out", out},
                                             out + "/.pvm-bench-partial", SIGINT, log);
  EXPECT_EQ(code, 130) << log;
  EXPECT_NE(log.find("stopped by SIGINT: nothing was written"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out + "/.pvm-bench-partial"));
  EXPECT_EQ(slurp(out + "/summary.json"), before);
  // Quick tracking and long videos: a signal while the videos (or the report) are written is not
  // swallowed (the run went on to exit 0 and replaced the earlier outputs).
  const int code2 = pvm::test::run_and_signal({PVM_EXE, "bench", "--trackers", "null", "--videos", "--data", seq,
                                               "--out", out},
                                              out + "/.pvm-bench-partial", SIGTERM, log);
  EXPECT_EQ(code2, 143) << log;
  EXPECT_FALSE(fs::exists(out + "/.pvm-bench-partial"));
  EXPECT_FALSE(fs::exists(out + "/videos"));
  EXPECT_EQ(slurp(out + "/summary.json"), before);
}

// One bench (or experiment) at a time in an output folder: a second bench removed the first's staging
// folder and both failed; a second experiment wrote its model and stage records over the first's.
TEST(TrackingCli, OneBenchOrExperimentAtATimeInAFolder) {
  const std::string seq = make_labeled("lock_bench_seq", 1500, 0);
  const std::string dir = temp_dir("lock_bench");
  const int pid = pvm::test::spawn_until({PVM_EXE, "bench", "--trackers", "csrt,kcf", "--data", seq, "--out",
                                          dir + "/out"},
                                         dir + "/out/.pvm-bench-partial", dir + "/bg.txt");
  ASSERT_GT(pid, 0) << slurp(dir + "/bg.txt");
  Result r = pvm_cmd("bench --trackers null --data " + seq + " --out " + dir + "/out");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("another pvm bench is writing into"), std::string::npos) << r.out;
  EXPECT_EQ(pvm::test::signal_and_wait(pid, SIGINT), 130) << slurp(dir + "/bg.txt");
  EXPECT_FALSE(fs::exists(dir + "/out"));  // made by the first run, which was stopped: nothing left

  const nlohmann::json c = {{"model", source_path("model_zoo/tiny.json")}, {"snapshots", {100000000}},
                            {"train", {seq}}, {"test", {seq}}, {"trackers", "null"}, {"threads", 1}};
  std::ofstream(dir + "/c.json") << c.dump();
  const int epid = pvm::test::spawn_until({PVM_EXE, "experiment", "exp1", "--config", dir + "/c.json", "--out",
                                           dir + "/e"},
                                          dir + "/e/train/train_log.csv", dir + "/ebg.txt");
  ASSERT_GT(epid, 0) << slurp(dir + "/ebg.txt");
  const std::string model_before = slurp(dir + "/e/model.json");
  nlohmann::json c2 = c;
  c2["seed"] = 2;
  std::ofstream(dir + "/c2.json") << c2.dump();
  r = pvm_cmd("experiment exp1 --config " + dir + "/c2.json --out " + dir + "/e");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("another pvm experiment is writing into"), std::string::npos) << r.out;
  EXPECT_EQ(slurp(dir + "/e/model.json"), model_before);
  EXPECT_EQ(pvm::test::signal_and_wait(epid, SIGINT), 130) << slurp(dir + "/ebg.txt");
}

// "trackers": "" benchmarks the experiment's own snapshots without baselines (it was refused as an
// empty entry); a finished training stage whose listed snapshot is gone is not reused (it was, and the
// benchmark then failed on the missing file).
TEST(TrackingCli, ExperimentWithoutBaselinesAndAMissingSnapshot) {
  const std::string seq = make_labeled("exp_nobase_seq", 12, 0);
  const std::string dir = temp_dir("exp_nobase");
  const nlohmann::json c = {{"model", source_path("model_zoo/tiny.json")}, {"snapshots", {5, 10}}, {"train", {seq}},
                            {"test", {seq}}, {"trackers", ""}, {"threads", 1}};
  std::ofstream(dir + "/c.json") << c.dump();
  Result r = pvm_cmd("experiment exp1 --config " + dir + "/c.json --out " + dir + "/e");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir + "/e/bench/summary.json");
  const nlohmann::json s = nlohmann::json::parse(f);
  ASSERT_EQ(s["trackers"].size(), 2u) << s.dump();
  for (const auto& t : s["trackers"]) EXPECT_EQ(t["tracker"].get<std::string>().rfind("pvm:", 0), 0u) << t.dump();
  fs::remove(dir + "/e/train/snapshot_0000000005.pvm");
  r = pvm_cmd("experiment exp1 --config " + dir + "/c.json --out " + dir + "/e");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is finished but its snapshot snapshot_0000000005.pvm is missing"), std::string::npos)
      << r.out;
}

// Every key is checked before the training stage (which takes hours on the shipped configs), and
// nothing is created for a config that fails; these were internal errors, silent runs or late errors.
TEST(TrackingCli, ExperimentConfigsAreCheckedBeforeAnyWork) {
  const std::string seq = make_labeled("exp_bad_seq", 10, 0);
  const std::string dir = temp_dir("exp_bad");
  const nlohmann::json good = {{"model", source_path("model_zoo/tiny.json")}, {"snapshots", {5}},
                               {"train", {seq}}, {"test", {seq}}, {"out", dir + "/out"}};
  struct Case {
    nlohmann::json change;
    const char* part;
    int code;
  };
  const Case cases[] = {
      {{{"model", 5}}, "key 'model': must be the path of a model spec JSON", 2},
      {{{"model", dir}}, "is not a file", 2},
      {{{"model_overrides", {{"hidden_block_size", 65536}}}}, "hidden size of 4294967296", 1},
      {{{"trackers", "csrt,bogus"}}, "key 'trackers': unknown tracker 'bogus'", 2},
      {{{"threads", -3}}, "key 'threads': -3 is outside 0..1024", 2},
      {{{"threads", 3000000000LL}}, "key 'threads'", 2},
      {{{"settle", -4}}, "key 'settle'", 2},
      {{{"jobs", -1}}, "key 'jobs'", 2},
      {{{"resolution", 0}}, "key 'resolution'", 2},
      {{{"protocol", "vot"}}, "key 'protocol'", 2},
      {{{"supervised_rate", -1}}, "key 'supervised_rate': must hold learning rates", 2},
      {{{"out", ""}}, "key 'out': must be the path of the output folder", 2},
      {{{"out", "/proc/no/such"}}, "cannot create the output folder", 2},
      {{{"train", {dir + "/no_such_data"}}}, "key 'train': " , 2},
      {{{"test", {dir + "/no_such_data"}}}, "no_such_data does not exist", 2},
      {{{"seed", -1}}, "key 'seed'", 2},
      {{{"trackers", "null,pvm:x.pvm"}}, "list only the baselines", 2},
      {{{"trackers", "null,,center"}}, "key 'trackers': 'null,,center' has an empty entry", 2},
      {{{"test", {seq + "/frames"}}}, "key 'test': " , 2},
      {{{"train", {seq + "/frames"}}}, "has no labels — this stage needs labeled sequences", 2},
      {{{"model_overrides", {{"unit_type", "complex"}}}}, "only supported for simple units", 1},
      // Found after the training stage (an out inside the test data), or never (inside the training
      // data, whose next run then read the report's plots as frames); a model without a readout.
      {{{"out", seq + "/exp"}}, "is inside the data folder", 2},
      {{{"model_overrides", {{"enable_readout", {0, 0}}}}}, "key 'model': the model has no readout", 2},
  };
  for (const Case& k : cases) {
    nlohmann::json c = good;
    for (auto& [key, v] : k.change.items()) c[key] = v;
    std::ofstream(dir + "/c.json") << c.dump();
    Result r = pvm_cmd("experiment exp1 --config " + dir + "/c.json");
    EXPECT_EQ(r.code, k.code) << c.dump() << ": " << r.out;
    EXPECT_NE(r.out.find(k.part), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("internal error"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(dir + "/out")) << c.dump();
    EXPECT_FALSE(fs::exists(seq + "/exp")) << c.dump();
  }
  nlohmann::json c2 = good;
  c2.erase("train");
  c2["pretrain"] = {seq + "/frames"};
  c2["prime"] = {seq};
  for (const auto& [key, v] : std::vector<std::pair<std::string, nlohmann::json>>{
           {"prime_rates", {-1}}, {"prime_rates", {0.1, "x"}}, {"prime_rates", {0.001, 0.001}}, {"prime_steps", 0},
           {"prime_steps", 9223372036854775807LL}, {"prime", {seq + "/frames"}}}) {
    nlohmann::json c = c2;
    c[key] = v;
    std::ofstream(dir + "/c.json") << c.dump();
    Result r = pvm_cmd("experiment exp2 --config " + dir + "/c.json");
    EXPECT_EQ(r.code, 2) << c.dump() << ": " << r.out;
    EXPECT_NE(r.out.find("key '" + key + "'"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(dir + "/out")) << c.dump();
  }
  std::ofstream(dir + "/dup.json") << R"({"snapshots": [5], "snapshots": [6]})";
  Result r = pvm_cmd("experiment exp1 --config " + dir + "/dup.json");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("key 'snapshots' appears more than once"), std::string::npos) << r.out;
  std::ofstream(dir + "/dup2.json") << R"({"model_overrides": {"tau": 0.5, "tau": 0.9}})";
  r = pvm_cmd("experiment exp1 --config " + dir + "/dup2.json");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("key 'model_overrides.tau' appears more than once"), std::string::npos) << r.out;
  // A wrong type is said once.
  nlohmann::json wt = good;
  wt["trackers"] = {"null"};
  std::ofstream(dir + "/wt.json") << wt.dump();
  r = pvm_cmd("experiment exp1 --config " + dir + "/wt.json");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_EQ(r.out.find("key 'trackers': " + dir + "/wt.json"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("key 'trackers': has the wrong type"), std::string::npos) << r.out;
  r = pvm_cmd("experiment exp1 --config " + dir);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is not a file"), std::string::npos) << r.out;
}

}  // namespace

namespace {

// §3.4 QUIRK: with compat_supervised_reset (the reference preset's default) supervised training restarts
// the labeled stream after every periodic snapshot; a resumed run continues exactly.
TEST(TrackingCli, SupervisedStreamRestartsAtSnapshotsWhenAsked) {
  const std::string seq = make_labeled("reset_seq", 60, 0);
  const std::string dir = temp_dir("sup_reset");
  nlohmann::json spec;
  std::ifstream(source_path("model_zoo/tiny.json")) >> spec;
  spec["compat_supervised_reset"] = true;
  std::ofstream(dir + "/reset.json") << spec.dump(2);
  auto hash = [&](const std::string& snap) {
    return nlohmann::json::parse(pvm_cmd("info --json " + snap).out).at("state_hash").get<std::string>();
  };
  auto delivered = [&](const std::string& snap) {
    return nlohmann::json::parse(pvm_cmd("info --json " + snap).out)["run"]["frames_delivered"].get<int64_t>();
  };
  const std::string common = " --supervised --supervised-rate 0.05 --data " + seq + " --snapshot-every 10 --threads 1";
  ASSERT_EQ(pvm_cmd("train --model " + dir + "/reset.json --steps 30 --out " + dir + "/a" + common).code, 0);
  ASSERT_EQ(pvm_cmd("train --model " + source_path("model_zoo/tiny.json") + " --steps 30 --out " + dir + "/c" + common).code, 0);
  EXPECT_EQ(delivered(dir + "/a/snapshot_0000000010.pvm"), 0);
  EXPECT_EQ(delivered(dir + "/c/snapshot_0000000010.pvm"), 10);
  EXPECT_NE(hash(dir + "/a/final.pvm"), hash(dir + "/c/final.pvm"));
  // Stopped at 20 and resumed: the same network as the straight run.
  ASSERT_EQ(pvm_cmd("train --model " + dir + "/reset.json --steps 20 --out " + dir + "/b" + common).code, 0);
  ASSERT_EQ(pvm_cmd("train --resume " + dir + "/b/final.pvm --steps 10 --out " + dir + "/b2" + common).code, 0);
  EXPECT_EQ(hash(dir + "/b2/final.pvm"), hash(dir + "/a/final.pvm"));
  // Resumed with neither --supervised-rate nor --snapshot-every: the snapshot's readout rate and
  // interval carry on (the rate once fell back to the spec's, the stream restarted at the default).
  ASSERT_EQ(pvm_cmd("train --resume " + dir + "/b/final.pvm --steps 10 --supervised --threads 1 --data " + seq +
                    " --out " + dir + "/b3").code, 0);
  EXPECT_EQ(hash(dir + "/b3/final.pvm"), hash(dir + "/a/final.pvm"));
  const nlohmann::json run = nlohmann::json::parse(pvm_cmd("info --json " + dir + "/b3/final.pvm").out)["run"];
  EXPECT_EQ(run.value("snapshot_every", 0), 10);
}

// A snapshot saved with learning frozen: resumed with --supervised its readouts learn again (it once
// went on frozen and taught nothing, exit 0); resumed plainly it stays frozen, and says so.
TEST(TrackingCli, FrozenSnapshotResumedSupervisedLearns) {
  const std::string seq = make_labeled("frozen_seq", 30, 0);
  const std::string dir = temp_dir("frozen_resume");
  auto params = [&](const std::string& snap) {
    return nlohmann::json::parse(pvm_cmd("info --json " + snap).out).at("params_hash").get<std::string>();
  };
  ASSERT_EQ(pvm_cmd("train --model " + source_path("model_zoo/tiny.json") + " --frozen --steps 10 --data " + seq +
                    "/frames --out " + dir + "/f").code, 0);
  // A snapshot given as --model is named as one (it was "malformed JSON ... last read: 'P'").
  Result m = pvm_cmd("train --model " + dir + "/f/final.pvm --steps 10 --data " + seq + "/frames --out " + dir + "/m");
  EXPECT_EQ(m.code, 2) << m.out;
  EXPECT_NE(m.out.find("is a snapshot, not a model spec — continue it with --resume"), std::string::npos) << m.out;
  Result r = pvm_cmd("train --resume " + dir + "/f/final.pvm --steps 10 --out " + dir + "/g");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("saved with learning frozen"), std::string::npos) << r.out;
  EXPECT_EQ(params(dir + "/g/final.pvm"), params(dir + "/f/final.pvm"));
  r = pvm_cmd("train --resume " + dir + "/f/final.pvm --supervised --supervised-rate 0.05 --steps 10 --data " + seq +
              " --out " + dir + "/h");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("--supervised / --prime turn learning on again"), std::string::npos) << r.out;
  EXPECT_NE(params(dir + "/h/final.pvm"), params(dir + "/f/final.pvm"));
  // A supervised run frozen, resumed without flags: it goes on supervised, and stays frozen (only a
  // --supervised given on the command line turns learning on; the supervision a resume keeps did).
  ASSERT_EQ(pvm_cmd("train --resume " + dir + "/h/final.pvm --frozen --steps 5 --out " + dir + "/hf").code, 0);
  r = pvm_cmd("train --resume " + dir + "/hf/final.pvm --steps 5 --out " + dir + "/hg");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("the run goes on frozen"), std::string::npos) << r.out;
  EXPECT_EQ(params(dir + "/hg/final.pvm"), params(dir + "/hf/final.pvm"));
  // Resumed into the folder of another run: refused, that run left as it was (its log rows past the
  // snapshot's step were dropped, its final.pvm replaced).
  const std::string h_final = params(dir + "/h/final.pvm");
  std::ifstream hl(dir + "/h/train_log.csv");
  const std::string h_log((std::istreambuf_iterator<char>(hl)), std::istreambuf_iterator<char>());
  r = pvm_cmd("train --resume " + dir + "/f/final.pvm --steps 5 --out " + dir + "/h");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds another run (final.pvm), which this one would mix with"), std::string::npos) << r.out;
  EXPECT_EQ(params(dir + "/h/final.pvm"), h_final);
  std::ifstream hl2(dir + "/h/train_log.csv");
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(hl2)), std::istreambuf_iterator<char>()), h_log);
}

}  // namespace

namespace {

std::string slurp_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<long long> log_steps(const std::string& csv_path) {
  std::ifstream in(csv_path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<long long> steps;
  while (std::getline(in, line))
    if (!line.empty()) steps.push_back(std::stoll(line.substr(0, line.find(','))));
  return steps;
}

// A resumed run goes on as the snapshot's did: supervised (it went on unsupervised without a word),
// at its log interval; a resume from a periodic snapshot drops the log rows past it (they were
// repeated); a run ending on a periodic step writes that snapshot too (only final.pvm had it, which
// the next resume replaced).
TEST(TrackingCli, ResumedRunsGoOnAsTheirSnapshotsDid) {
  const std::string seq = make_labeled("resume_as_seq", 30, 0);
  const std::string dir = temp_dir("resume_as");
  const std::string tiny = source_path("model_zoo/tiny.json");
  const std::string common = " --supervised-rate 0.05 --data " + seq;
  Result r = pvm_cmd("train --model " + tiny + " --supervised" + common + " --steps 40 --snapshot-every 20 --out " +
                     dir + "/whole");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/whole/snapshot_0000000020.pvm"));
  EXPECT_TRUE(fs::exists(dir + "/whole/snapshot_0000000040.pvm")) << "the last step is a periodic one";
  EXPECT_EQ(state_hash_of(dir + "/whole/snapshot_0000000040.pvm"), state_hash_of(dir + "/whole/final.pvm"));

  r = pvm_cmd("train --model " + tiny + " --supervised" + common + " --steps 30 --snapshot-every 20 --log-every 5 "
              "--out " + dir + "/part");
  ASSERT_EQ(r.code, 0) << r.out;
  // Resumed from the periodic snapshot at step 20, without --supervised or --log-every.
  r = pvm_cmd("train --resume " + dir + "/part/snapshot_0000000020.pvm --steps 20 --out " + dir + "/part");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("is from a supervised run, which goes on supervised"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("had 2 row(s) past step 20"), std::string::npos) << r.out;
  EXPECT_EQ(state_hash_of(dir + "/part/final.pvm"), state_hash_of(dir + "/whole/final.pvm"));
  EXPECT_EQ(log_steps(dir + "/part/train_log.csv"), (std::vector<long long>{5, 10, 15, 20, 25, 30, 35, 40}));

  // --no-supervised: the labels are left out, as asked.
  r = pvm_cmd("train --resume " + dir + "/part/snapshot_0000000020.pvm --no-supervised --data " + seq +
              "/frames --steps 20 --out " + dir + "/unsup");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out.find("goes on supervised"), std::string::npos) << r.out;
  EXPECT_NE(state_hash_of(dir + "/unsup/final.pvm"), state_hash_of(dir + "/whole/final.pvm"));
  // The snapshot keeps the run it continues when this one is another (other data, no supervision);
  // a run continued as it was (stopped and resumed) is one run.
  r = pvm_cmd("info " + dir + "/unsup/final.pvm");
  EXPECT_NE(r.out.find("earlier run   to step 20 on [\"" + seq + "\"] (supervised), pvm " PVM_VERSION), std::string::npos)
      << r.out;
  EXPECT_EQ(pvm_cmd("info " + dir + "/part/final.pvm").out.find("earlier run"), std::string::npos);

  // A new model into a folder of an earlier run is refused and the folder left as it was (its final.pvm
  // and some periodic snapshots were replaced, the others stayed beside the new run's, the log cut).
  const std::string kept = state_hash_of(dir + "/whole/final.pvm");
  const std::string log = slurp_file(dir + "/whole/train_log.csv");
  r = pvm_cmd("train --model " + tiny + " --data " + seq + "/frames --seed 2 --steps 10 --out " + dir + "/whole");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds an earlier run (final.pvm) — continue it with --resume"), std::string::npos) << r.out;
  EXPECT_EQ(state_hash_of(dir + "/whole/final.pvm"), kept);
  EXPECT_EQ(slurp_file(dir + "/whole/train_log.csv"), log);
}

}  // namespace
