// check_sequences (`pvm data check`): every kind of problem is found, with the right file and line,
// without stopping at the first one.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "pvm/dataset.h"
#include "test_support.h"

namespace fs = std::filesystem;
using pvm::DataIssue;

namespace {

void write_file(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

void write_frames(const fs::path& dir, int n, const char* name_fmt, int w = 40, int h = 30) {
  fs::create_directories(dir);
  for (int i = 0; i < n; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, name_fmt, i + 1);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), cv::Mat(h, w, CV_8UC3, cv::Scalar(i, 50, 100))));
  }
}

// The issue about `file` (and `line` when > 0) whose message contains `text`, or nullptr.
const DataIssue* find(const std::vector<DataIssue>& issues, const std::string& file, int line,
                      const std::string& text) {
  for (const DataIssue& i : issues) {
    if (i.file == file && (line == 0 || i.line == line) && i.message.find(text) != std::string::npos) return &i;
  }
  return nullptr;
}

std::string dump(const std::vector<DataIssue>& issues) {
  std::string s;
  for (const DataIssue& i : issues) {
    s += i.file + ":" + std::to_string(i.line) + ": " + (i.error ? "error: " : "warning: ") + i.message + "\n";
  }
  return s;
}

}  // namespace

TEST(DatasetCheck, CleanSequenceHasNoIssue) {
  fs::path dir = fs::path(pvm::test::temp_dir("check_clean")) / "Good";
  write_frames(dir / "img", 3, "%04d.jpg");
  write_file(dir / "groundtruth_rect.txt", "1,1,10,10\n2,2,10,10\n31,21,10,10\n");  // last one touches the corner
  std::vector<DataIssue> issues = pvm::check_sequences(dir.string());
  EXPECT_TRUE(issues.empty()) << dump(issues);
}

TEST(DatasetCheck, FindsEveryKindOfLabelProblemWithItsLine) {
  fs::path dir = fs::path(pvm::test::temp_dir("check_labels")) / "Messy";
  write_frames(dir / "img", 7, "%04d.jpg");
  const std::string gt = (dir / "groundtruth_rect.txt").string();
  write_file(gt,
             "1,1,10,10\n"      // 1 fine
             "200,200,10,10\n"  // 2 entirely outside the 40x30 image: error
             "35,25,10,10\n"    // 3 crosses the border: warning
             "5,5,0,8\n"        // 4 empty: warning
             "5,5,-3,8\n"       // 5 inverted: error
             "5,5,ten,8\n"      // 6 unparsable: error
             "\n"               // 7 blank line between labels: error
             "1,1,2,2\n");      // 8 one label too many: count error
  std::vector<DataIssue> issues = pvm::check_sequences(dir.string());
  const DataIssue* i;
  ASSERT_TRUE(i = find(issues, gt, 2, "entirely outside the 40x30 image")) << dump(issues);
  EXPECT_TRUE(i->error);
  EXPECT_NE(i->message.find("199,199,10,10"), std::string::npos) << i->message;  // the box, 0-based
  ASSERT_TRUE(i = find(issues, gt, 3, "extends past the border of the 40x30 image")) << dump(issues);
  EXPECT_FALSE(i->error);
  ASSERT_TRUE(i = find(issues, gt, 4, "empty")) << dump(issues);
  EXPECT_FALSE(i->error);
  ASSERT_TRUE(i = find(issues, gt, 5, "inverted")) << dump(issues);
  EXPECT_TRUE(i->error);
  ASSERT_TRUE(i = find(issues, gt, 6, "5,5,ten,8")) << dump(issues);
  EXPECT_TRUE(i->error);
  ASSERT_TRUE(i = find(issues, gt, 7, "blank line")) << dump(issues);
  EXPECT_TRUE(i->error);
  ASSERT_TRUE(i = find(issues, gt, 0, "8 label lines but the sequence has 7 frames")) << dump(issues);
  EXPECT_EQ(i->line, 0);
  EXPECT_TRUE(i->error);
  EXPECT_EQ(issues.size(), 7u) << dump(issues);
}

TEST(DatasetCheck, TldInvertedCornersAndVotPolygonOutside) {
  fs::path root = pvm::test::temp_dir("check_tld_vot");
  write_frames(root / "tld_seq", 2, "%05d.png");
  write_file(root / "tld_seq" / "gt.txt", "10,10,5,20\nNaN,NaN,NaN,NaN\n");
  write_frames(root / "vot_seq", 2, "%08d.jpg");
  write_file(root / "vot_seq" / "groundtruth.txt", "1,1,5,1,5,5,1,5\n100,100,110,100,110,110,100,110\n");
  std::vector<DataIssue> issues = pvm::check_sequences(root.string());
  const DataIssue* i;
  ASSERT_TRUE(i = find(issues, (root / "tld_seq" / "gt.txt").string(), 1, "x2 < x1")) << dump(issues);
  EXPECT_TRUE(i->error);
  ASSERT_TRUE(i = find(issues, (root / "vot_seq" / "groundtruth.txt").string(), 2, "entirely outside")) << dump(issues);
  EXPECT_EQ(issues.size(), 2u) << dump(issues);
}

TEST(DatasetCheck, UnreadableFramesAreEachNamedAndCountsStillChecked) {
  fs::path dir = fs::path(pvm::test::temp_dir("check_frames")) / "Broken";
  write_frames(dir / "img", 4, "%04d.jpg");
  write_file(dir / "img" / "0002.jpg", "garbage");
  write_file(dir / "img" / "0004.jpg", "");
  write_file(dir / "groundtruth_rect.txt", "1,1,2,2\n1,1,2,2\n1,1,2,2\n1,1,2,2\n");
  std::vector<DataIssue> issues = pvm::check_sequences(dir.string());
  EXPECT_TRUE(find(issues, (dir / "img" / "0002.jpg").string(), 0, "cannot be read")) << dump(issues);
  EXPECT_TRUE(find(issues, (dir / "img" / "0004.jpg").string(), 0, "cannot be read")) << dump(issues);
  EXPECT_EQ(issues.size(), 2u) << dump(issues);  // 4 frame files, 4 labels: the counts agree
}

TEST(DatasetCheck, CsvProblemsAndFrameSizeChanges) {
  fs::path dir = fs::path(pvm::test::temp_dir("check_csv")) / "clip";
  write_frames(dir, 3, "%03d.png");
  cv::imwrite((dir / "003.png").string(), cv::Mat(10, 10, CV_8UC3, cv::Scalar::all(0)));
  const std::string csv = (dir / "boxes.csv").string();
  write_file(csv, "frame,x,y,w,h\n0,1,1,2,2\n0,1,1,2,2\n7,1,1,2,2\n1,a,b,c,d\n");
  std::vector<DataIssue> issues = pvm::check_sequences(dir.string());
  EXPECT_TRUE(find(issues, csv, 3, "labeled twice (also on line 2)")) << dump(issues);
  EXPECT_TRUE(find(issues, csv, 4, "frame 7 does not exist")) << dump(issues);
  EXPECT_TRUE(find(issues, csv, 5, "1,a,b,c,d")) << dump(issues);
  EXPECT_TRUE(find(issues, dir.string(), 0, "frames differ in size")) << dump(issues);
}

TEST(DatasetCheck, KeepsGoingAcrossSequencesAndReportsScanProblems) {
  fs::path root = pvm::test::temp_dir("check_many");
  write_frames(root / "A" / "img", 2, "%04d.jpg");
  write_file(root / "A" / "groundtruth_rect.txt", "1,1,2,2\n");  // count mismatch
  write_file(root / "B" / "groundtruth.txt", "1,1,2,2\n");       // VOT without frames
  write_frames(root / "C" / "img", 1, "%04d.jpg");
  write_file(root / "C" / "groundtruth_rect.txt", "1,1,2,2\n");  // fine
  write_file(root / "D.zip", "not a zip");
  std::vector<DataIssue> issues = pvm::check_sequences(root.string());
  EXPECT_TRUE(find(issues, (root / "A" / "groundtruth_rect.txt").string(), 0, "1 label lines")) << dump(issues);
  EXPECT_TRUE(find(issues, (root / "B").string(), 0, "no frames")) << dump(issues);
  EXPECT_TRUE(find(issues, (root / "D.zip").string(), 0, "zip")) << dump(issues);
  EXPECT_EQ(issues.size(), 3u) << dump(issues);
  EXPECT_TRUE(std::all_of(issues.begin(), issues.end(), [](const DataIssue& i) { return i.error; }));
}

TEST(DatasetCheck, NothingThereIsAnIssue) {
  fs::path root = pvm::test::temp_dir("check_nothing");
  std::vector<DataIssue> issues = pvm::check_sequences(root.string());
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_NE(issues[0].message.find("no sequence found"), std::string::npos);
}
