// Tests of the frame sources and FrameStream: order, cycling, conversion, resizing, deterministic
// repositioning, and the errors a user meets with bad paths. Fixtures are made at test time.
#include "pvm/frames.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "pvm/dataset.h"
#include "pvm/errors.h"
#include "test_support.h"

namespace fs = std::filesystem;
using pvm::DataError;
using pvm::FrameStream;
using pvm::Resize;

namespace {

// A textured image whose mean is about `level`, so order survives lossy codecs and resizing is exercised.
cv::Mat patterned(int w, int h, int level, int seed) {
  cv::Mat img(h, w, CV_8UC3);
  cv::RNG rng(static_cast<uint64_t>(seed) + 1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      int n = rng.uniform(-8, 9);
      img.at<cv::Vec3b>(y, x) =
          cv::Vec3b(cv::saturate_cast<uint8_t>(level + n), cv::saturate_cast<uint8_t>(level + (x % 8) - 4),
                    cv::saturate_cast<uint8_t>(level + (y % 8) - 4));
    }
  }
  return img;
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f << bytes;
}

// An MJPG .avi of n frames whose frame i has mean about 20 + 20 i.
std::string make_video(const std::string& dir, const std::string& name, int n, int w = 64, int h = 48) {
  std::string path = dir + "/" + name;
  cv::VideoWriter vw(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(w, h), true);
  EXPECT_TRUE(vw.isOpened()) << "cannot write a test video " << path;
  for (int i = 0; i < n; ++i) vw.write(patterned(w, h, 20 + 20 * i, i));
  vw.release();
  return path;
}

double mean_value(const cv::Mat& m) {
  cv::Scalar s = cv::mean(m);
  double sum = 0;
  for (int c = 0; c < m.channels(); ++c) sum += s[c];
  return sum / m.channels();
}

bool same_bytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  return cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0;
}

// Expects a DataError whose message contains every one of `parts`.
void expect_data_error(const std::function<void()>& fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "no DataError thrown (wanted one mentioning '" << parts.front() << "')";
  } catch (const DataError& e) {
    std::string msg = e.what();
    for (const std::string& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
  }
}

// Sets PVM_FRAME_CACHE_MIB for the life of the object.
class CacheBudget {
 public:
  explicit CacheBudget(const char* mib) { setenv("PVM_FRAME_CACHE_MIB", mib, 1); }
  ~CacheBudget() { unsetenv("PVM_FRAME_CACHE_MIB"); }
};

std::string three_image_folder(const std::string& dir) {
  // Written out of order and with mixed-case extensions; a non-image file is ignored.
  cv::imwrite(dir + "/b.png", cv::Mat(30, 40, CV_8UC3, cv::Scalar(100, 100, 100)));
  cv::imwrite(dir + "/a.PNG", cv::Mat(30, 40, CV_8UC3, cv::Scalar(50, 50, 50)));
  cv::imwrite(dir + "/c.bmp", cv::Mat(30, 40, CV_8UC3, cv::Scalar(150, 150, 150)));
  write_file(dir + "/notes.txt", "not an image");
  return dir;
}

}  // namespace

TEST(FrameSource, FolderIsSortedByNameAndIgnoresOtherFiles) {
  std::string dir = three_image_folder(pvm::test::temp_dir("folder_sorted"));
  auto src = pvm::open_frame_source(dir);
  EXPECT_FALSE(src->is_live());
  cv::Mat f;
  std::vector<double> means;
  while (src->read(f)) means.push_back(mean_value(f));
  ASSERT_EQ(means.size(), 3u);
  EXPECT_DOUBLE_EQ(means[0], 50);
  EXPECT_DOUBLE_EQ(means[1], 100);
  EXPECT_DOUBLE_EQ(means[2], 150);
  src->rewind();
  ASSERT_TRUE(src->read(f));
  EXPECT_DOUBLE_EQ(mean_value(f), 50);
  EXPECT_EQ(f.cols, 40);
  EXPECT_EQ(f.rows, 30);
}

// Numbered frames play in number order, padded or not, in training (FrameStream) as in every dataset
// reader: frame_2 before frame_10 (name order had put frame_10 first, and a folder given to `pvm train`
// was played in name order while `pvm bench` played it by number).
TEST(FrameSource, NumberedFramesPlayInNumberOrderEverywhere) {
  const std::string dir = pvm::test::temp_dir("folder_numbered");
  for (int i = 0; i <= 11; ++i)
    cv::imwrite(dir + "/frame_" + std::to_string(i) + ".png", cv::Mat(8, 8, CV_8UC3, cv::Scalar(10 * i, 10 * i, 10 * i)));
  auto src = pvm::open_frame_source(dir);
  cv::Mat f;
  std::vector<double> means;
  while (src->read(f)) means.push_back(mean_value(f));
  ASSERT_EQ(means.size(), 12u);
  for (int i = 0; i <= 11; ++i) EXPECT_DOUBLE_EQ(means[i], 10 * i) << i;
  std::vector<std::string> names = {"b/x10.png", "a/x9.png", "x010.png", "x1.png"};
  pvm::sort_frame_files(names);
  EXPECT_EQ(names, (std::vector<std::string>{"x1.png", "a/x9.png", "x010.png", "b/x10.png"}));  // ties: by name
  // Names that are not one text and a number: name order.
  names = {"b.png", "a10.png", "a9.png", "c"};
  pvm::sort_frame_files(names);
  EXPECT_EQ(names, (std::vector<std::string>{"a10.png", "a9.png", "b.png", "c"}));
  names = {"10.jpg", "9.jpg", "0001.jpg"};
  pvm::sort_frame_files(names);
  EXPECT_EQ(names, (std::vector<std::string>{"0001.jpg", "9.jpg", "10.jpg"}));
}

TEST(FrameSource, SingleImageIsOneFrame) {
  std::string dir = pvm::test::temp_dir("single_image");
  cv::imwrite(dir + "/one.png", patterned(20, 10, 90, 1));
  auto src = pvm::open_frame_source(dir + "/one.png");
  cv::Mat f;
  ASSERT_TRUE(src->read(f));
  EXPECT_EQ(f.size(), cv::Size(20, 10));
  EXPECT_FALSE(src->read(f));
  src->rewind();
  EXPECT_TRUE(src->read(f));
}

TEST(FrameSource, VideoPlaysToItsEndAndRewinds) {
  std::string dir = pvm::test::temp_dir("video_source");
  std::string video = make_video(dir, "clip.avi", 6);
  auto src = pvm::open_frame_source(video);
  cv::Mat f, first;
  int n = 0;
  while (src->read(f)) {
    if (n == 0) first = f.clone();
    EXPECT_EQ(f.size(), cv::Size(64, 48));
    EXPECT_EQ(f.type(), CV_8UC3);
    EXPECT_NEAR(mean_value(f), 20 + 20 * n, 6) << "frame " << n;
    ++n;
  }
  EXPECT_EQ(n, 6);
  src->rewind();
  ASSERT_TRUE(src->read(f));
  EXPECT_TRUE(same_bytes(f, first));
}

TEST(FrameStream, CyclesInOrderAndResizes) {
  std::string dir = three_image_folder(pvm::test::temp_dir("stream_cycle"));
  FrameStream s({dir}, 16, 3, Resize::kNearest);
  EXPECT_FALSE(s.is_live());
  const double want[] = {50, 100, 150};
  for (int i = 0; i < 7; ++i) {
    const cv::Mat& f = s.next();
    EXPECT_EQ(f.size(), cv::Size(16, 16));
    EXPECT_EQ(f.type(), CV_8UC3);
    EXPECT_DOUBLE_EQ(mean_value(f), want[i % 3]) << "frame " << i;
  }
  EXPECT_EQ(s.delivered(), 7);
  EXPECT_EQ(s.paths(), std::vector<std::string>{dir});
  EXPECT_NE(s.describe().find("3 frames a cycle"), std::string::npos) << s.describe();
}

TEST(FrameStream, ConvertsGreyToBgrAndBgrToGrey) {
  std::string dir = pvm::test::temp_dir("stream_channels");
  cv::Mat grey(24, 24, CV_8UC1);
  cv::randu(grey, 0, 256);
  cv::imwrite(dir + "/g.png", grey);
  {
    auto src = pvm::open_frame_source(dir + "/g.png");
    cv::Mat f;
    ASSERT_TRUE(src->read(f));
    EXPECT_EQ(f.channels(), 1) << "a grey PNG is delivered grey at native format";
  }
  FrameStream bgr({dir + "/g.png"}, 24, 3);
  const cv::Mat& f3 = bgr.next();
  ASSERT_EQ(f3.type(), CV_8UC3);
  std::vector<cv::Mat> planes;
  cv::split(f3, planes);
  EXPECT_TRUE(same_bytes(planes[0], grey));
  EXPECT_TRUE(same_bytes(planes[1], grey));
  EXPECT_TRUE(same_bytes(planes[2], grey));

  cv::Mat colour = patterned(24, 24, 120, 3);
  cv::imwrite(dir + "/c.png", colour);
  FrameStream g({dir + "/c.png"}, 24, 1);
  const cv::Mat& f1 = g.next();
  ASSERT_EQ(f1.type(), CV_8UC1);
  cv::Mat expect;
  cv::cvtColor(colour, expect, cv::COLOR_BGR2GRAY);
  EXPECT_TRUE(same_bytes(f1, expect));
}

TEST(FrameStream, ResizeUsesTheRequestedInterpolation) {
  std::string dir = pvm::test::temp_dir("stream_interp");
  cv::Mat img = patterned(70, 50, 128, 7);
  cv::imwrite(dir + "/x.png", img);
  const std::pair<Resize, int> modes[] = {{Resize::kCubic, cv::INTER_CUBIC},
                                          {Resize::kLinear, cv::INTER_LINEAR},
                                          {Resize::kArea, cv::INTER_AREA},
                                          {Resize::kNearest, cv::INTER_NEAREST}};
  for (auto [mode, cv_mode] : modes) {
    FrameStream s({dir + "/x.png"}, 20, 3, mode);
    cv::Mat expect;
    cv::resize(img, expect, cv::Size(20, 20), 0, 0, cv_mode);
    EXPECT_TRUE(same_bytes(s.next(), expect)) << "interpolation " << cv_mode;
  }
}

TEST(FrameStream, VideoCyclesWithItsLength) {
  std::string dir = pvm::test::temp_dir("stream_video");
  std::string video = make_video(dir, "v.avi", 10);
  for (const char* budget : {"512", "0"}) {
    CacheBudget b(budget);
    FrameStream s({video}, 32, 3);
    std::vector<cv::Mat> got;
    for (int i = 0; i < 21; ++i) got.push_back(s.next().clone());
    for (int i = 0; i < 10; ++i) {
      EXPECT_NEAR(mean_value(got[i]), 20 + 20 * i, 6) << "frame " << i << " budget " << budget;
      EXPECT_TRUE(same_bytes(got[i], got[i + 10])) << "frame " << i << " budget " << budget;
    }
    EXPECT_TRUE(same_bytes(got[20], got[0]));
  }
}

TEST(FrameStream, SkipToReproducesTheSameBytesCachedOrStreamed) {
  std::string dir = pvm::test::temp_dir("stream_skip");
  std::string video = make_video(dir, "v.avi", 10);
  std::string folder = dir + "/imgs";
  fs::create_directories(folder);
  for (int i = 0; i < 3; ++i) cv::imwrite(folder + "/" + std::to_string(i) + ".png", patterned(50, 40, 60 + 40 * i, i));
  std::string image = dir + "/still.png";
  cv::imwrite(image, patterned(33, 21, 200, 9));
  const std::vector<std::string> list = {video, folder, image};  // 14 frames a cycle

  std::vector<cv::Mat> reference;
  {
    FrameStream s(list, 24, 3);
    for (int i = 0; i < 50; ++i) reference.push_back(s.next().clone());
    EXPECT_NE(s.describe().find("14 frames a cycle"), std::string::npos) << s.describe();
  }
  for (const char* budget : {"512", "0"}) {
    CacheBudget b(budget);
    FrameStream fresh(list, 24, 3);
    for (int i = 0; i < 45; ++i) {
      ASSERT_TRUE(same_bytes(fresh.next(), reference[i])) << "frame " << i << " budget " << budget;
    }
    FrameStream s(list, 24, 3);
    for (int64_t n : {0, 5, 9, 10, 13, 14, 27, 44, 3, 12, 40}) {
      s.skip_to(n);
      EXPECT_EQ(s.delivered(), n);
      const cv::Mat& f = s.next();
      EXPECT_TRUE(same_bytes(f, reference[n])) << "skip_to(" << n << ") budget " << budget;
      EXPECT_EQ(s.delivered(), n + 1);
      EXPECT_TRUE(same_bytes(s.next(), reference[n + 1])) << "after skip_to(" << n << ") budget " << budget;
    }
    s.skip_to(14 * 1000 + 3);
    EXPECT_TRUE(same_bytes(s.next(), reference[3]));
  }
}

// Over the cache budget the stream decodes on every cycle; the bytes must not change. A raw MJPEG
// stream has no frame count in its container, so the budget is only found exceeded halfway through the
// first pass; the folder's count is known up front, so it never starts caching.
TEST(FrameStream, OverTheCacheBudgetFramesAreTheSame) {
  std::string dir = pvm::test::temp_dir("stream_budget");
  std::string folder = dir + "/imgs";
  fs::create_directories(folder);
  for (int i = 0; i < 10; ++i)
    cv::imwrite(folder + "/" + std::to_string(i) + ".png", patterned(90, 70, 30 + 20 * i, i));
  std::vector<std::vector<std::string>> lists = {{folder}};
  std::string out;
  std::string raw = dir + "/clip.mjpeg";
  if (pvm::test::run_command("ffmpeg -loglevel error -y -f lavfi -i testsrc=size=160x120:rate=10 -frames:v 20 "
                             "-c:v mjpeg '" +
                                 raw + "'",
                             out) == 0) {
    lists.push_back({raw});  // estimate 0: caching starts and is dropped at frame 9
    lists.push_back({raw, folder});
  } else {
    std::cerr << "ffmpeg is not available: the raw-MJPEG case is not tested (" << out << ")\n";
  }
  for (const auto& list : lists) {
    std::vector<cv::Mat> cached;
    {
      FrameStream s(list, 200, 3);  // 120000 bytes a frame
      EXPECT_NE(s.describe().find("cached in memory"), std::string::npos) << s.describe();
      for (int i = 0; i < 30; ++i) cached.push_back(s.next().clone());
    }
    CacheBudget b("1");  // 1 MiB: 8 frames
    FrameStream s(list, 200, 3);
    EXPECT_NE(s.describe().find("decoded on each cycle"), std::string::npos) << s.describe();
    for (int i = 0; i < 30; ++i) ASSERT_TRUE(same_bytes(s.next(), cached[i])) << "frame " << i << " of " << list[0];
    for (int64_t n : {7, 25, 3}) {
      s.skip_to(n);
      EXPECT_TRUE(same_bytes(s.next(), cached[n])) << "skip_to(" << n << ") of " << list[0];
    }
  }
}

TEST(FrameStream, ReturnedFrameCannotDamageTheCache) {
  std::string dir = three_image_folder(pvm::test::temp_dir("stream_alias"));
  FrameStream s({dir}, 8, 3);
  cv::Mat alias = s.next();  // shares the returned buffer
  alias.setTo(cv::Scalar(0, 0, 0));
  s.skip_to(0);
  EXPECT_DOUBLE_EQ(mean_value(s.next()), 50);
}

TEST(FrameErrors, MissingPath) {
  expect_data_error([] { pvm::open_frame_source("/nonexistent/pvm/clip.mp4"); },
                    {"/nonexistent/pvm/clip.mp4", "does not exist"});
  expect_data_error([] { FrameStream s({"/nonexistent/pvm/dir"}, 16, 3); }, {"does not exist"});
}

TEST(FrameErrors, EmptyFolderAndFolderWithoutImages) {
  std::string empty = pvm::test::temp_dir("empty_folder");
  expect_data_error([&] { pvm::open_frame_source(empty); }, {empty, "contains no images"});
  std::string other = pvm::test::temp_dir("no_images");
  write_file(other + "/readme.txt", "hello");
  fs::create_directories(other + "/sub.png");  // a folder with an image-like name is not an image
  expect_data_error([&] { FrameStream s({other}, 16, 3); }, {other, "contains no images"});
}

TEST(FrameErrors, VideoWithoutDecodableFrames) {
  std::string dir = pvm::test::temp_dir("bad_videos");
  std::string garbage = dir + "/garbage.avi";
  std::string noise(20000, '\0');
  cv::RNG rng(5);
  for (char& c : noise) c = static_cast<char>(rng.uniform(0, 256));
  write_file(garbage, noise);
  expect_data_error([&] { pvm::open_frame_source(garbage); }, {garbage, "contains no decodable frames"});

  std::string empty = dir + "/empty.mp4";
  write_file(empty, "");
  expect_data_error([&] { pvm::open_frame_source(empty); }, {empty, "contains no decodable frames"});

  std::string zero = make_video(dir, "zero.avi", 0);
  expect_data_error([&] { FrameStream s({zero}, 16, 3); }, {zero, "contains no decodable frames"});

  std::string json = dir + "/spec.json";
  write_file(json, "{\"not\": \"a video\"}");
  expect_data_error([&] { pvm::open_frame_source(json); }, {json, "is a text file (.json), not a video"});
  // FFmpeg would draw a .txt file as a video of its text.
  std::string txt = dir + "/gt.TXT";
  write_file(txt, std::string(2000, 'a'));
  expect_data_error([&] { pvm::open_frame_source(txt); }, {txt, "is a text file (.txt)"});
  std::string other = dir + "/notes.bin";
  write_file(other, "{\"not\": \"a video\"}");
  expect_data_error([&] { pvm::open_frame_source(other); }, {other, "contains no decodable frames"});

  std::string bad_png = dir + "/bad.png";
  write_file(bad_png, "not a png");
  expect_data_error([&] { pvm::open_frame_source(bad_png); }, {bad_png, "cannot be decoded as an image"});
}

TEST(FrameErrors, AbsentCameraAndBadCameraNumber) {
  expect_data_error([] { pvm::open_frame_source("camera:97"); },
                    {"camera:97: no camera device /dev/video97 could be opened", "ls /dev/video*"});
  expect_data_error([] { pvm::open_frame_source("camera:front"); }, {"camera:front", "camera:0"});
  expect_data_error([] { pvm::open_frame_source("camera:"); }, {"non-negative integer"});
}

TEST(FrameErrors, UnreadableImageInsideAFolderIsNamed) {
  std::string dir = pvm::test::temp_dir("bad_image_in_folder");
  cv::imwrite(dir + "/001.png", patterned(16, 16, 80, 1));
  write_file(dir + "/002.png", "this is not a png");
  cv::imwrite(dir + "/003.png", patterned(16, 16, 90, 2));
  auto src = pvm::open_frame_source(dir);
  cv::Mat f;
  ASSERT_TRUE(src->read(f));
  expect_data_error([&] { src->read(f); }, {"002.png", "cannot be decoded"});
  expect_data_error([&] { FrameStream s({dir}, 16, 3); }, {"002.png"});
  {
    CacheBudget b("0");  // streamed: found when the frame is reached
    expect_data_error(
        [&] {
          FrameStream s({dir}, 16, 3);
          for (int i = 0; i < 3; ++i) s.next();
        },
        {"002.png"});
  }
}

TEST(FrameErrors, BadStreamArguments) {
  std::string dir = three_image_folder(pvm::test::temp_dir("bad_args"));
  expect_data_error([] { FrameStream s({}, 16, 3); }, {"no frame source"});
  expect_data_error([&] { FrameStream s({dir}, 16, 2); }, {"channels"});
  expect_data_error([&] { FrameStream s({dir}, 0, 3); }, {"size"});
  {
    CacheBudget b("lots");
    expect_data_error([&] { FrameStream s({dir}, 16, 3); }, {"PVM_FRAME_CACHE_MIB"});
  }
}

TEST(FrameSharedData, OpencvVideoAndVispGreyFolder) {
  PVM_REQUIRE_SHARED_DATA(data);
  std::string video = data + "/unlabeled/opencv_doc/vtest.avi";
  std::string folder = data + "/unlabeled/visp/mire-2";
  if (!fs::exists(video) || !fs::is_directory(folder)) GTEST_SKIP() << "vtest.avi or visp/mire-2 missing in " << data;

  auto src = pvm::open_frame_source(video);
  cv::Mat f;
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(src->read(f)) << "frame " << i;
    EXPECT_EQ(f.size(), cv::Size(768, 576));
    EXPECT_EQ(f.type(), CV_8UC3);
  }
  auto grey = pvm::open_frame_source(folder);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(grey->read(f)) << "frame " << i;
    EXPECT_EQ(f.size(), cv::Size(384, 288));
    EXPECT_EQ(f.channels(), 1);
  }

  CacheBudget b("0");  // streamed, so that opening the 795-frame clip stays quick
  FrameStream s({video, folder}, 80, 3);
  std::vector<cv::Mat> first;
  for (int i = 0; i < 3; ++i) {
    first.push_back(s.next().clone());
    EXPECT_EQ(first.back().size(), cv::Size(80, 80));
    EXPECT_EQ(first.back().type(), CV_8UC3);
  }
  s.skip_to(795);  // first frame of the grey folder
  const cv::Mat& g = s.next();
  EXPECT_EQ(g.type(), CV_8UC3);
  std::vector<cv::Mat> planes;
  cv::split(g, planes);
  EXPECT_TRUE(same_bytes(planes[0], planes[2]));
  s.skip_to(1);
  EXPECT_TRUE(same_bytes(s.next(), first[1]));
}

namespace {

// A labeled dataset given where frames are read plays its sequences' frames in order (it was "a folder
// with no images"); one whose labels fail says so, with the label error, rather than "no images".
TEST(FrameSourceDataset, PlaysTheSequencesOfALabeledDatasetAndNamesItsLabelErrors) {
  const std::string root = pvm::test::temp_dir("frames_dataset");
  for (int k = 0; k < 2; ++k) {
    std::vector<cv::Mat> frames;
    std::vector<pvm::MaybeBox> boxes;
    for (int i = 0; i < 3 + k; ++i) {
      frames.emplace_back(16, 16, CV_8UC3, cv::Scalar(10 * k + i, 0, 0));
      boxes.push_back(pvm::Box{1, 1, 4, 4});
    }
    pvm::write_pvm_sequence(root + "/s" + std::to_string(k), "s" + std::to_string(k), frames, boxes);
  }
  auto src = pvm::open_frame_source(root);
  cv::Mat m;
  std::vector<int> firsts;
  while (src->read(m)) firsts.push_back(m.at<cv::Vec3b>(0, 0)[0]);
  EXPECT_EQ(firsts, (std::vector<int>{0, 1, 2, 10, 11, 12, 13}));
  src->rewind();
  ASSERT_TRUE(src->read(m));
  EXPECT_EQ(m.at<cv::Vec3b>(0, 0)[0], 0);
  // One label row short in the second sequence.
  std::ifstream in(root + "/s1/boxes.csv");
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  all = all.substr(0, all.rfind('\n', all.size() - 2) + 1);
  std::ofstream(root + "/s1/boxes.csv", std::ios::trunc) << all;
  try {
    pvm::open_frame_source(root);
    FAIL() << "a dataset whose labels fail opened";
  } catch (const pvm::DataError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("read as a labeled dataset"), std::string::npos) << msg;
    EXPECT_NE(msg.find("boxes.csv"), std::string::npos) << msg;
  }
}

}  // namespace
