// Each dataset format read from a tiny fixture written by the test, with hand-checked boxes: OTB's
// 1-based boxes, VOT polygons, TLD corners, NaN / -1 / empty CSV fields as absent, the zip export,
// CSV beside a video or an image folder, pvm's own format (round trip) and dataset folders.
#include <gtest/gtest.h>
#include <zip.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "pvm/dataset.h"
#include "pvm/errors.h"
#include "test_support.h"

namespace fs = std::filesystem;
using pvm::Box;
using pvm::DataError;
using pvm::MaybeBox;
using pvm::Sequence;

namespace {

cv::Mat pattern(int i, int w = 32, int h = 24) {
  cv::Mat m(h, w, CV_8UC3, cv::Scalar(10 * i % 256, 40, 200 - i));
  m(cv::Rect(i % (w - 4), 2, 4, 4)).setTo(cv::Scalar(255, 255, 255));
  return m;
}

void write_file(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

void write_frames(const fs::path& dir, int n, const char* pattern_fmt, int first = 1, int w = 32, int h = 24) {
  fs::create_directories(dir);
  for (int i = 0; i < n; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, pattern_fmt, i + first);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), pattern(i, w, h)));
  }
}

void write_video(const fs::path& file, int n, int w = 32, int h = 24) {
  fs::create_directories(file.parent_path());
  cv::VideoWriter vw(file.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(w, h));
  ASSERT_TRUE(vw.isOpened());
  for (int i = 0; i < n; ++i) vw.write(pattern(i, w, h));
}

std::string error_of(const std::string& path) {
  try {
    pvm::load_sequences(path);
  } catch (const DataError& e) {
    return e.what();
  }
  return "";
}

// A zip built with libzip; the buffers must live until zip_close.
class ZipWriter {
 public:
  explicit ZipWriter(const std::string& path) {
    int err = 0;
    zip_ = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  }
  bool ok() const { return zip_ != nullptr; }
  void add(const std::string& name, std::string bytes) {
    data_.push_back(std::make_unique<std::string>(std::move(bytes)));
    zip_source_t* src = zip_source_buffer(zip_, data_.back()->data(), data_.back()->size(), 0);
    ASSERT_NE(src, nullptr);
    ASSERT_GE(zip_file_add(zip_, name.c_str(), src, ZIP_FL_OVERWRITE), 0);
  }
  void add_jpeg(const std::string& name, const cv::Mat& img) {
    std::vector<uchar> buf;
    ASSERT_TRUE(cv::imencode(".jpg", img, buf));
    add(name, std::string(buf.begin(), buf.end()));
  }
  void close() {
    ASSERT_EQ(zip_close(zip_), 0);
    zip_ = nullptr;
  }
  ~ZipWriter() {
    if (zip_) zip_discard(zip_);
  }

 private:
  zip_t* zip_ = nullptr;
  std::vector<std::unique_ptr<std::string>> data_;
};

}  // namespace

TEST(DatasetOtb, ConvertsOneBasedBoxesAndAcceptsAnySeparator) {
  fs::path dir = fs::path(pvm::test::temp_dir("otb")) / "Walker";
  write_frames(dir / "img", 4, "%04d.jpg");
  // comma, tab, spaces, CRLF and a trailing blank line: all OTB files seen in the wild
  write_file(dir / "groundtruth_rect.txt", "1,1,10,20\r\n5\t6\t7\t8\r\n11  12 13 14\r\n3.6,2.4,5,6,\r\n\r\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.name, "Walker");
  EXPECT_EQ(s.format, "otb");
  EXPECT_EQ(s.frame_count, 4);
  EXPECT_EQ(s.width, 32);
  EXPECT_EQ(s.height, 24);
  ASSERT_TRUE(s.labeled);
  ASSERT_EQ(s.boxes.size(), 4u);
  EXPECT_EQ(s.boxes[0], (Box{0, 0, 10, 20}));
  EXPECT_EQ(s.boxes[1], (Box{4, 5, 7, 8}));
  EXPECT_EQ(s.boxes[2], (Box{10, 11, 13, 14}));
  EXPECT_EQ(s.boxes[3], (Box{3, 1, 5, 6}));  // rounded to the nearest pixel, then 1-based -> 0-based
  EXPECT_EQ(s.label_file, (dir / "groundtruth_rect.txt").string());
  EXPECT_EQ(s.frame_files.front(), (dir / "img" / "0001.jpg").string());
}

TEST(DatasetOtb, SeveralTargetsGiveOneSequenceEach) {
  fs::path dir = fs::path(pvm::test::temp_dir("otb_multi")) / "Jogging";
  write_frames(dir / "img", 2, "%04d.jpg");
  write_file(dir / "groundtruth_rect.1.txt", "1,1,2,2\n1,1,2,2\n");
  write_file(dir / "groundtruth_rect.2.txt", "3,3,2,2\n3,3,2,2\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 2u);
  EXPECT_EQ(seqs[0].name, "Jogging.1");
  EXPECT_EQ(seqs[1].name, "Jogging.2");
  EXPECT_EQ(seqs[1].boxes[0], (Box{2, 2, 2, 2}));
}

TEST(DatasetOtb, CountMismatchNamesTheLabelFileBothCountsAndTheFix) {
  fs::path dir = fs::path(pvm::test::temp_dir("otb_count")) / "Short";
  write_frames(dir / "img", 3, "%04d.jpg");
  write_file(dir / "groundtruth_rect.txt", "1,1,2,2\n1,1,2,2\n\n\n");  // 2 labels (trailing blanks do not count)
  std::string msg = error_of(dir.string());
  EXPECT_NE(msg.find((dir / "groundtruth_rect.txt").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("2 label lines"), std::string::npos) << msg;
  EXPECT_NE(msg.find("3 frames"), std::string::npos) << msg;
  EXPECT_NE(msg.find("add or remove"), std::string::npos) << msg;
}

TEST(DatasetOtb, UnparsableLineNamesFileAndLine) {
  fs::path dir = fs::path(pvm::test::temp_dir("otb_bad")) / "Bad";
  write_frames(dir / "img", 3, "%04d.jpg");
  write_file(dir / "groundtruth_rect.txt", "1,1,2,2\n1,one,2,2\n1,1,2,2\n");
  std::string msg = error_of(dir.string());
  EXPECT_NE(msg.find((dir / "groundtruth_rect.txt").string() + ":2:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1,one,2,2"), std::string::npos) << msg;
}

// Coordinates no int holds (once converted with undefined behaviour: x = -1, or an "inverted" box) are
// unparsable lines, named with the file and line, in every format.
TEST(DatasetLabels, CoordinatesBeyondTenMillionAreUnparsable) {
  const fs::path root = pvm::test::temp_dir("labels_huge");
  struct Case {
    const char* folder;
    const char* file;
    const char* line;
  };
  const Case cases[] = {{"otb", "groundtruth_rect.txt", "99999999999999999999,3,10,10"},
                        {"otb2", "groundtruth_rect.txt", "1,1,3000000000,10"},
                        {"vot", "groundtruth.txt", "1,1,3e9,1,3e9,5,1,5"},
                        {"tld", "gt.txt", "1,1,3e9,3e9"}};
  for (const Case& c : cases) {
    const fs::path dir = root / c.folder / "Seq";
    write_frames(std::string(c.folder).rfind("otb", 0) == 0 ? dir / "img" : dir, 2, "%08d.jpg");
    write_file(dir / c.file, std::string("1,1,2,2\n") + c.line + "\n");
    const std::string msg = error_of(dir.string());
    EXPECT_NE(msg.find((dir / c.file).string() + ":2:"), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.line), std::string::npos) << msg;
  }
}

// A control byte in a line is shown, not left to cut the message short (a NUL ended it).
TEST(DatasetLabels, ControlBytesInALineAreShownEscaped) {
  const fs::path dir = fs::path(pvm::test::temp_dir("labels_nul")) / "Seq";
  write_frames(dir / "img", 2, "%04d.jpg");
  write_file(dir / "groundtruth_rect.txt", std::string("1,1,2,2\n1,\0x,2,2\n", 17));
  const std::string msg = error_of(dir.string());
  EXPECT_NE(msg.find("cannot read '1,\\x00x,2,2' — expected 4 numbers"), std::string::npos) << msg;
}

TEST(DatasetVot, PolygonBecomesTheCoveringBoxAndNanIsAbsent) {
  fs::path dir = fs::path(pvm::test::temp_dir("vot")) / "ball";
  write_frames(dir / "imgs", 4, "%08d.jpg");
  write_file(dir / "groundtruth.txt",
             "492.000,463.000,539.000,463.000,539.000,417.000,492.000,417.000\n"  // axis-aligned square
             "10.5,2.2,20.1,8.9,14.0,15.7,4.3,9.0\n"                              // rotated: floor min, ceil max
             "NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n"
             "3.5,4.5,10,10\n");  // 4 numbers: x,y,w,h
  write_file(dir / "occlusion.tag", "0\n1\n0\n0\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.format, "vot");
  EXPECT_EQ(s.name, "ball");
  ASSERT_EQ(s.boxes.size(), 4u);
  EXPECT_EQ(s.boxes[0], (Box{492, 417, 47, 46}));
  EXPECT_EQ(s.boxes[1], (Box{4, 2, 17, 14}));  // x 4.3..20.1 -> 4..21, y 2.2..15.7 -> 2..16
  EXPECT_FALSE(s.boxes[2].has_value());
  EXPECT_EQ(s.boxes[3], (Box{3, 4, 11, 11}));  // 3.5..13.5 -> 3..14
}

// Polygons of other corner counts (6 numbers: a triangle) are covered the same way; 5 numbers are not a
// polygon. A byte-order mark at the start of the file is not part of the first line.
TEST(DatasetVot, OtherPolygonsAndAByteOrderMark) {
  fs::path dir = fs::path(pvm::test::temp_dir("vot_poly")) / "tri";
  write_frames(dir / "imgs", 2, "%08d.jpg");
  write_file(dir / "groundtruth.txt", "\xEF\xBB\xBF" "1.5,1,9,2.5,4,7.2\n0,0,4,0,4,4,0,4,2,6\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  EXPECT_EQ(seqs[0].boxes[0], (Box{1, 1, 8, 7}));  // x 1.5..9 -> 1..9, y 1..7.2 -> 1..8
  EXPECT_EQ(seqs[0].boxes[1], (Box{0, 0, 4, 6}));
  write_file(dir / "groundtruth.txt", "1,1,5,1,5\n1,1,4,4\n");
  try {
    pvm::load_sequences(dir.string());
    ADD_FAILURE() << "5 numbers accepted";
  } catch (const pvm::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("groundtruth.txt:1: cannot read '1,1,5,1,5'"), std::string::npos) << e.what();
  }
}

// (Without the skip the first row, "\xEF\xBB\xBF1", would not be a number and read as a header.)
TEST(DatasetCsv, AByteOrderMarkBeforeTheFirstRowIsSkipped) {
  fs::path dir = fs::path(pvm::test::temp_dir("csv_bom")) / "desk";
  write_frames(dir, 2, "frame_%03d.png", 0);
  write_file(dir / "boxes.csv", "\xEF\xBB\xBF" "1,2,3,4\n5,6,7,8\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  ASSERT_EQ(seqs[0].boxes.size(), 2u);
  EXPECT_EQ(seqs[0].boxes[0], (Box{1, 2, 3, 4}));
}

TEST(DatasetVot, FramesDirectlyInTheFolderOrInColor) {
  fs::path root = pvm::test::temp_dir("vot_layouts");
  write_frames(root / "bag", 2, "%08d.jpg");
  write_file(root / "bag" / "groundtruth.txt", "1,1,5,1,5,5,1,5\n1,1,5,1,5,5,1,5\n");
  write_frames(root / "car" / "color", 3, "%08d.jpg");
  write_file(root / "car" / "groundtruth.txt", "1,1,4,4\n1,1,4,4\n1,1,4,4\n");
  std::vector<Sequence> seqs = pvm::load_sequences(root.string());
  ASSERT_EQ(seqs.size(), 2u);
  EXPECT_EQ(seqs[0].name, "bag");
  EXPECT_EQ(seqs[0].frame_count, 2);
  EXPECT_EQ(seqs[0].boxes[0], (Box{1, 1, 4, 4}));
  EXPECT_EQ(seqs[1].name, "car");
  EXPECT_EQ(seqs[1].frame_count, 3);
}

TEST(DatasetTld, CornersBecomeWidthAndHeightAndNanIsAbsent) {
  fs::path dir = fs::path(pvm::test::temp_dir("tld")) / "01_thing";
  write_video(dir / "thing.avi", 5);
  write_file(dir / "gt.txt", "10,20,30,50\nNaN,NaN,NaN,NaN\n1.4,2.6,11.5,12.4\n0,0,32,24\n5,5,6,6\n");
  write_file(dir / "MIL.txt", "10,20,30,50\n");  // another tracker's output: not a label file
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.format, "tld");
  EXPECT_EQ(s.name, "01_thing");
  EXPECT_EQ(s.video, (dir / "thing.avi").string());
  EXPECT_EQ(s.frame_count, 5);
  EXPECT_EQ(s.width, 32);
  EXPECT_EQ(s.height, 24);
  ASSERT_EQ(s.boxes.size(), 5u);
  EXPECT_EQ(s.boxes[0], (Box{10, 20, 20, 30}));
  EXPECT_FALSE(s.boxes[1].has_value());
  EXPECT_EQ(s.boxes[2], (Box{1, 3, 11, 9}));  // corners rounded: (1,3)-(12,12)
  EXPECT_EQ(s.boxes[3], (Box{0, 0, 32, 24}));
  EXPECT_EQ(s.label_file, (dir / "gt.txt").string());

  pvm::SequenceFrames frames(s);
  cv::Mat img;
  int n = 0;
  while (frames.next(img)) {
    EXPECT_EQ(frames.index(), n);
    EXPECT_EQ(img.cols, 32);
    ++n;
  }
  EXPECT_EQ(n, 5);
}

TEST(DatasetTld, ImageFramesInTheFolder) {
  fs::path dir = fs::path(pvm::test::temp_dir("tld_frames")) / "06_car";
  write_frames(dir, 3, "%05d.png");
  write_file(dir / "gt.txt", "1,1,3,3\n1,1,3,3\nNaN,NaN,NaN,NaN\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  EXPECT_EQ(seqs[0].frame_count, 3);
  EXPECT_TRUE(seqs[0].video.empty());
  EXPECT_FALSE(seqs[0].boxes[2].has_value());
  // The label file itself names its sequence folder.
  EXPECT_EQ(pvm::load_sequences((dir / "gt.txt").string()).at(0).name, "06_car");
}

TEST(DatasetTld, ReadTldBoxesReadsRecordedTrackerOutputs) {
  fs::path dir = pvm::test::temp_dir("tld_tracker");
  write_file(dir / "pn_tracker.txt", "148,109,181,141,1.000000\nNaN,NaN,NaN,NaN\n157.4,99.6,200,140,0.5\n");
  std::vector<MaybeBox> b = pvm::read_tld_boxes((dir / "pn_tracker.txt").string(), 5);
  ASSERT_EQ(b.size(), 5u);
  EXPECT_EQ(b[0], (Box{148, 109, 33, 32}));
  EXPECT_FALSE(b[1].has_value());
  EXPECT_EQ(b[2], (Box{157, 100, 43, 40}));
  EXPECT_FALSE(b[3].has_value());  // the tracker stopped reporting: absent
  EXPECT_FALSE(b[4].has_value());
  EXPECT_EQ(pvm::read_tld_boxes((dir / "pn_tracker.txt").string(), -1).size(), 3u);
  try {
    pvm::read_tld_boxes((dir / "pn_tracker.txt").string(), 2);
    FAIL() << "more lines than frames must throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("3 lines"), std::string::npos) << e.what();
  }
  write_file(dir / "bad.txt", "1,2,3,4\n1,2,x,4\n");
  try {
    pvm::read_tld_boxes((dir / "bad.txt").string(), 2);
    FAIL() << "an unparsable line must throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:2:"), std::string::npos) << e.what();
  }
  EXPECT_THROW(pvm::read_tld_boxes((dir / "missing.txt").string(), 2), DataError);
}

TEST(DatasetZip, ReadsTheReferenceExportWithAbsentTargets) {
  fs::path dir = pvm::test::temp_dir("zip");
  std::string path = (dir / "green_ball_test.pkl.zip").string();
  {
    ZipWriter z(path);
    ASSERT_TRUE(z.ok());
    for (int i = 0; i < 3; ++i) {
      char name[64];
      std::snprintf(name, sizeof name, "green_ball_test/img/%04d.jpg", i);
      z.add_jpeg(name, pattern(i, 40, 30));
    }
    z.add("green_ball_test/groundtruth_rect.0.txt", "5, 6, 10, 12\n-1, -1, -1, -1\n7, 8, 9, 10\n");
    z.close();
  }
  std::vector<Sequence> seqs = pvm::load_sequences(path);
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.name, "green_ball_test");
  EXPECT_EQ(s.format, "zip");
  EXPECT_EQ(s.zip, path);
  EXPECT_EQ(s.frame_count, 3);
  EXPECT_EQ(s.width, 40);
  EXPECT_EQ(s.height, 30);
  ASSERT_EQ(s.boxes.size(), 3u);
  EXPECT_EQ(s.boxes[0], (Box{5, 6, 10, 12}));  // already 0-based
  EXPECT_FALSE(s.boxes[1].has_value());
  EXPECT_EQ(s.boxes[2], (Box{7, 8, 9, 10}));
  EXPECT_EQ(s.label_file, path + ":green_ball_test/groundtruth_rect.0.txt");

  pvm::SequenceFrames frames(s);
  cv::Mat img;
  int n = 0;
  while (frames.next(img)) {
    EXPECT_EQ(img.size(), cv::Size(40, 30));
    EXPECT_EQ(img.type(), CV_8UC3);
    ++n;
  }
  EXPECT_EQ(n, 3);

  // In a dataset folder the archive is found beside other sequences.
  EXPECT_EQ(pvm::load_sequences(dir.string()).size(), 1u);
}

TEST(DatasetZip, CountMismatchAndCorruptArchive) {
  fs::path dir = pvm::test::temp_dir("zip_bad");
  std::string path = (dir / "x.zip").string();
  {
    ZipWriter z(path);
    z.add_jpeg("x/img/0000.jpg", pattern(0));
    z.add_jpeg("x/img/0001.jpg", pattern(1));
    z.add("x/groundtruth_rect.0.txt", "1, 1, 2, 2\n");
    z.close();
  }
  std::string msg = error_of(path);
  EXPECT_NE(msg.find(path + ":x/groundtruth_rect.0.txt"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1 label lines"), std::string::npos) << msg;
  write_file(dir / "broken.zip", "PK this is not an archive");
  msg = error_of((dir / "broken.zip").string());
  EXPECT_NE(msg.find("broken.zip"), std::string::npos) << msg;
}

TEST(DatasetCsv, VideoWithStemCsvAndFrameColumn) {
  fs::path dir = pvm::test::temp_dir("csv_video");
  write_video(dir / "walk.avi", 4);
  write_file(dir / "walk.csv", "frame,x,y,w,h\n0,1,2,3,4\n1,,,,\n3,5,6,7,8\n2,absent\n");
  std::vector<Sequence> seqs = pvm::load_sequences((dir / "walk.avi").string());
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.format, "csv");
  EXPECT_EQ(s.name, "walk");
  EXPECT_EQ(s.frame_count, 4);
  ASSERT_EQ(s.boxes.size(), 4u);
  EXPECT_EQ(s.boxes[0], (Box{1, 2, 3, 4}));
  EXPECT_FALSE(s.boxes[1].has_value());
  EXPECT_FALSE(s.boxes[2].has_value());
  EXPECT_EQ(s.boxes[3], (Box{5, 6, 7, 8}));
}

TEST(DatasetCsv, ImageFolderWithFourColumnBoxesCsv) {
  fs::path dir = fs::path(pvm::test::temp_dir("csv_images")) / "desk";
  write_frames(dir, 3, "frame_%03d.png", 0);
  write_file(dir / "boxes.csv", "x,y,w,h\n1,2,3,4\n,,,\n5.4,6,7,8\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  EXPECT_EQ(seqs[0].format, "csv");
  EXPECT_EQ(seqs[0].name, "desk");
  ASSERT_EQ(seqs[0].boxes.size(), 3u);
  EXPECT_EQ(seqs[0].boxes[0], (Box{1, 2, 3, 4}));
  EXPECT_FALSE(seqs[0].boxes[1].has_value());
  EXPECT_EQ(seqs[0].boxes[2], (Box{5, 6, 7, 8}));
}

// Label files that are ambiguous or label nothing are errors, not silently ignored.
TEST(DatasetCsv, TwoLabelFilesForAFolderOrBoxesCsvAmongVideos) {
  fs::path root = pvm::test::temp_dir("csv_ambiguous");
  write_frames(root / "desk", 2, "frame_%03d.png", 0);
  write_file(root / "desk" / "boxes.csv", "1,2,3,4\n1,2,3,4\n");
  write_file(root / "desk.csv", "1,2,3,4\n1,2,3,4\n");
  auto message = [](const fs::path& p) -> std::string {
    try {
      pvm::load_sequences(p.string());
    } catch (const pvm::DataError& e) {
      return e.what();
    }
    return "loaded";
  };
  std::string m = message(root / "desk");
  EXPECT_NE(m.find("desk/boxes.csv: and " + (root / "desk.csv").string() + " both label the frames of"),
            std::string::npos)
      << m;
  fs::remove(root / "desk.csv");
  EXPECT_EQ(pvm::load_sequences((root / "desk").string()).at(0).boxes.size(), 2u);

  fs::path vids = root / "videos";
  write_video(vids / "a.avi", 3);
  write_video(vids / "b.avi", 3);
  write_file(vids / "boxes.csv", "1,2,3,4\n1,2,3,4\n1,2,3,4\n");
  m = message(vids);
  EXPECT_NE(m.find("boxes.csv: labels no video: boxes.csv labels a video only when it is alone in its folder, and " +
                   vids.string() + " holds 2 videos — name it after the video it labels (a.csv for a.avi)"),
            std::string::npos)
      << m;
  // Each video with its own labels: boxes.csv is then only a stray file.
  write_file(vids / "a.csv", "1,2,3,4\n1,2,3,4\n1,2,3,4\n");
  write_file(vids / "b.csv", "1,2,3,4\n1,2,3,4\n1,2,3,4\n");
  EXPECT_EQ(pvm::load_sequences(vids.string()).size(), 2u);
  // A single video with boxes.csv is labeled by it.
  fs::path one = root / "one";
  write_video(one / "walk.avi", 3);
  write_file(one / "boxes.csv", "1,2,3,4\n1,2,3,4\n1,2,3,4\n");
  EXPECT_TRUE(pvm::load_sequences(one.string()).at(0).labeled);
}

TEST(DatasetCsv, MissingFrameIsAnError) {
  fs::path dir = pvm::test::temp_dir("csv_missing");
  write_video(dir / "v.avi", 3);
  write_file(dir / "boxes.csv", "frame,x,y,w,h\n0,1,2,3,4\n2,1,2,3,4\n");
  std::string msg = error_of((dir / "v.avi").string());
  EXPECT_NE(msg.find("boxes.csv"), std::string::npos) << msg;
  EXPECT_NE(msg.find("labels 2 of the 3 frames"), std::string::npos) << msg;
  EXPECT_NE(msg.find("frames 1 have no line"), std::string::npos) << msg;
}

TEST(DatasetUnlabeled, VideoAndImageFolderWithoutLabels) {
  fs::path dir = pvm::test::temp_dir("unlabeled");
  write_video(dir / "b_clip.avi", 3, 48, 36);
  write_frames(dir / "a_frames", 2, "%d.jpg", 9);  // 9.jpg, 10.jpg: numeric order
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 2u);
  EXPECT_EQ(seqs[0].name, "a_frames");
  EXPECT_EQ(seqs[0].format, "images");
  EXPECT_FALSE(seqs[0].labeled);
  EXPECT_TRUE(seqs[0].boxes.empty());
  EXPECT_EQ(fs::path(seqs[0].frame_files[0]).filename(), "9.jpg");
  EXPECT_EQ(seqs[1].name, "b_clip");
  EXPECT_EQ(seqs[1].format, "video");
  EXPECT_EQ(seqs[1].frame_count, 3);
  EXPECT_EQ(seqs[1].width, 48);
  EXPECT_EQ(seqs[1].height, 36);
}

TEST(DatasetPvm, WriteThenReadRoundTrip) {
  fs::path dir = fs::path(pvm::test::temp_dir("pvm_rt")) / "seq";
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 3; ++i) frames.push_back(pattern(i, 20, 10));
  std::vector<MaybeBox> boxes = {Box{1, 2, 3, 4}, std::nullopt, Box{0, 0, 20, 10}};
  pvm::write_pvm_sequence(dir.string(), "my_seq", frames, boxes);
  EXPECT_FALSE(fs::exists(dir.string() + ".tmp"));
  EXPECT_TRUE(fs::exists(dir / "frames" / "000000.png"));
  EXPECT_TRUE(fs::exists(dir / "frames" / "000002.png"));
  std::ifstream csv(dir / "boxes.csv");
  std::string header, line1, line2;
  std::getline(csv, header);
  std::getline(csv, line1);
  std::getline(csv, line2);
  EXPECT_EQ(header, "frame,x,y,w,h");
  EXPECT_EQ(line1, "0,1,2,3,4");
  EXPECT_EQ(line2, "1,,,,");

  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.format, "pvm");
  EXPECT_EQ(s.name, "my_seq");
  EXPECT_EQ(s.frame_count, 3);
  EXPECT_EQ(s.width, 20);
  EXPECT_EQ(s.height, 10);
  EXPECT_EQ(s.boxes, boxes);
  pvm::SequenceFrames play(s);
  cv::Mat img;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(play.next(img));
    EXPECT_EQ(cv::norm(img, frames[static_cast<size_t>(i)], cv::NORM_INF), 0.0) << "PNG is lossless";
  }
  EXPECT_FALSE(play.next(img));
  EXPECT_TRUE(pvm::check_sequences(dir.string()).empty());

  // Rewriting replaces the old sequence completely (fewer frames, unlabeled).
  pvm::write_pvm_sequence(dir.string(), "my_seq", {frames[0], frames[1]}, {});
  seqs = pvm::load_sequences(dir.string());
  ASSERT_EQ(seqs.size(), 1u);
  EXPECT_EQ(seqs[0].frame_count, 2);
  EXPECT_FALSE(seqs[0].labeled);
  EXPECT_FALSE(fs::exists(dir / "boxes.csv"));
}

TEST(DatasetPvm, WriteRefusesBadInputAndForeignFolders) {
  fs::path root = pvm::test::temp_dir("pvm_bad");
  std::vector<cv::Mat> frames = {pattern(0), pattern(1)};
  EXPECT_THROW(pvm::write_pvm_sequence((root / "a").string(), "a", frames, {Box{1, 1, 1, 1}}), DataError);
  EXPECT_THROW(pvm::write_pvm_sequence((root / "b").string(), "b", {pattern(0), pattern(1, 16, 16)}, {}), DataError);
  EXPECT_THROW(pvm::write_pvm_sequence((root / "c").string(), "c", frames, {Box{1, 1, 0, 1}, std::nullopt}), DataError);
  write_file(root / "mine" / "notes.txt", "not a sequence");
  EXPECT_THROW(pvm::write_pvm_sequence((root / "mine").string(), "m", frames, {}), DataError);
  EXPECT_TRUE(fs::exists(root / "mine" / "notes.txt"));
  EXPECT_FALSE(fs::exists(root / "a"));
  EXPECT_FALSE(fs::exists(root / "a.tmp"));
}

TEST(DatasetPvm, ReaderRejectsNewerVersionsAndFrameCountMismatch) {
  fs::path dir = fs::path(pvm::test::temp_dir("pvm_read")) / "s";
  pvm::write_pvm_sequence(dir.string(), "s", {pattern(0), pattern(1)}, {});
  write_file(dir / "sequence.json", R"({"format":"pvm-sequence","version":2,"frames":2})");
  std::string msg = error_of(dir.string());
  EXPECT_NE(msg.find("version 2"), std::string::npos) << msg;
  write_file(dir / "sequence.json", R"({"format":"pvm-sequence","version":1,"frames":3,"note":"free metadata"})");
  msg = error_of(dir.string());
  EXPECT_NE(msg.find("sequence.json"), std::string::npos) << msg;
  EXPECT_NE(msg.find("\"frames\": 3"), std::string::npos) << msg;
  write_file(dir / "sequence.json", R"({"format":"pvm-sequence","version":1,"frames":2,"note":"free metadata"})");
  EXPECT_EQ(pvm::load_sequences(dir.string()).at(0).name, "s");  // no "name": the folder's
  write_file(dir / "sequence.json", R"({"format":"pvm-sequence","version":1,"name":" "})");
  msg = error_of(dir.string());
  EXPECT_NE(msg.find("\"name\" is empty"), std::string::npos) << msg;
  write_file(dir / "sequence.json", R"({"format":"pvm-sequence","version":1,"frames":2})");
  // A gap in the frame numbers (000001 missing) would shift every later box.
  fs::rename(dir / "frames" / "000001.png", dir / "frames" / "000002.png");
  msg = error_of(dir.string());
  EXPECT_NE(msg.find("000002.png: is frame 1 of the sequence, which should be frames/000001.png"), std::string::npos)
      << msg;
}

TEST(DatasetFolder, SubFoldersAreSequencesSortedByName) {
  fs::path root = pvm::test::temp_dir("dataset");
  for (const char* n : {"Zeta", "Alpha", "Mid"}) {
    write_frames(root / n / "img", 2, "%04d.jpg");
    write_file(root / n / "groundtruth_rect.txt", "1,1,2,2\n1,1,2,2\n");
  }
  fs::create_directories(root / "empty_folder");
  fs::create_directories(root / "half.tmp" / "frames");
  std::vector<Sequence> seqs = pvm::load_sequences(root.string() + "/");
  ASSERT_EQ(seqs.size(), 3u);
  EXPECT_EQ(seqs[0].name, "Alpha");
  EXPECT_EQ(seqs[1].name, "Mid");
  EXPECT_EQ(seqs[2].name, "Zeta");
}

// Symbolic links back up the tree: each folder is read once (one such link loaded the sequence 41
// times, two never finished).
TEST(DatasetFolder, SymlinkCyclesAreWalkedOnce) {
  fs::path root = pvm::test::temp_dir("dataset_cycle");
  write_frames(root / "Seq" / "img", 2, "%04d.jpg");
  write_file(root / "Seq" / "groundtruth_rect.txt", "1,1,2,2\n1,1,2,2\n");
  fs::create_directory_symlink(".", root / "a");
  fs::create_directory_symlink(".", root / "b");
  fs::create_directory_symlink("..", root / "Seq" / "up");
  std::vector<Sequence> seqs = pvm::load_sequences(root.string());
  ASSERT_EQ(seqs.size(), 1u);
  EXPECT_EQ(seqs[0].name, "Seq");
}

TEST(DatasetFolder, NoSequenceListsTheFormats) {
  fs::path root = pvm::test::temp_dir("nothing");
  write_file(root / "readme.txt", "hello");
  std::string msg = error_of(root.string());
  EXPECT_NE(msg.find("no sequence found in " + root.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("OTB (img/ + groundtruth_rect.txt)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("VOT (groundtruth.txt)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("TLD (gt.txt)"), std::string::npos) << msg;
  msg = error_of((root / "does_not_exist").string());
  EXPECT_NE(msg.find("does not exist"), std::string::npos) << msg;
}

TEST(DatasetFrames, UnreadableFrameIsNamed) {
  fs::path dir = fs::path(pvm::test::temp_dir("frames_bad")) / "Seq";
  write_frames(dir / "img", 3, "%04d.jpg");
  write_file(dir / "img" / "0002.jpg", "not a jpeg");
  write_file(dir / "groundtruth_rect.txt", "1,1,2,2\n1,1,2,2\n1,1,2,2\n");
  std::vector<Sequence> seqs = pvm::load_sequences(dir.string());
  pvm::SequenceFrames play(seqs.at(0));
  cv::Mat img;
  ASSERT_TRUE(play.next(img));
  try {
    play.next(img);
    FAIL() << "an unreadable frame must throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "img" / "0002.jpg").string()), std::string::npos) << e.what();
  }
}

// Where the labels of a video or an image folder go (what pvm track refuses as --out).
TEST(DatasetFormats, LabelFilesForAVideoOrAFolder) {
  const std::string dir = pvm::test::temp_dir("label_files_for");
  const std::string canon = fs::weakly_canonical(dir).string();
  std::ofstream(dir + "/walk.avi") << "x";
  EXPECT_EQ(pvm::label_files_for(dir + "/walk.avi"),
            (std::vector<std::string>{canon + "/walk.csv", canon + "/boxes.csv"}));
  std::ofstream(dir + "/run.mp4") << "x";  // not alone: boxes.csv labels no video
  EXPECT_EQ(pvm::label_files_for(dir + "/walk.avi"), (std::vector<std::string>{canon + "/walk.csv"}));
  fs::create_directories(dir + "/desk");
  EXPECT_EQ(pvm::label_files_for(dir + "/desk"),
            (std::vector<std::string>{canon + "/desk/boxes.csv", canon + "/desk.csv"}));
  std::ofstream(dir + "/notes.md") << "x";
  EXPECT_TRUE(pvm::label_files_for(dir + "/notes.md").empty());
  EXPECT_TRUE(pvm::label_files_for("camera:0").empty());
}
