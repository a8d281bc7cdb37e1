// The baseline trackers of make_tracker(): exact values for the simple ones (PVM_SPEC.md §6.3, §10),
// bounds and reproducibility for the perturbed ground truth, and tracking quality on a synthetic
// moving square for the colour and OpenCV trackers.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "pvm/errors.h"
#include "pvm/tracker.h"
#include "synthetic.h"
#include "test_support.h"

namespace fs = std::filesystem;
using pvm::Box;
using pvm::MaybeBox;

namespace {

cv::Mat gray_frame(int w = 96, int h = 96) { return cv::Mat(h, w, CV_8UC3, cv::Scalar(80, 80, 80)); }

pvm::Sequence sequence(const std::string& name) {
  pvm::Sequence s;
  s.name = name;
  return s;
}

struct RunStats {
  int present = 0, good = 0;        // frames with a target, and those with IoU above the bound
  int absent = 0, said_absent = 0;  // frames without a target, and those the tracker left empty
};

RunStats run(pvm::Tracker& t, const pvm::test::SyntheticSequence& s, double iou_bound) {
  t.begin_sequence(sequence("synthetic"));
  t.prime(s.frames[0], *s.boxes[0]);
  RunStats st;
  for (size_t i = 0; i < s.frames.size(); ++i) {
    t.set_ground_truth(s.boxes[i], static_cast<int>(i));
    const pvm::TrackResult r = t.track(s.frames[i]);
    if (s.boxes[i]) {
      ++st.present;
      if (r.box && pvm::box_iou(*r.box, *s.boxes[i]) > iou_bound) ++st.good;
    } else {
      ++st.absent;
      if (!r.box) ++st.said_absent;
    }
  }
  return st;
}

}  // namespace

TEST(NullTracker, ReturnsThePrimingBoxEveryFrame) {
  auto t = pvm::make_tracker("null");
  EXPECT_EQ(t->name(), "null");
  t->begin_sequence(sequence("a"));
  EXPECT_FALSE(t->track(gray_frame()).box);
  t->prime(gray_frame(), Box{5, 6, 7, 8});
  for (int i = 0; i < 3; ++i) {
    t->set_ground_truth(std::nullopt, i);  // even when the target is absent
    EXPECT_EQ(t->track(gray_frame()).box, (Box{5, 6, 7, 8}));
  }
  t->begin_sequence(sequence("b"));
  EXPECT_FALSE(t->track(gray_frame()).box);
}

TEST(CenterTracker, ReferenceAndPaperSizes) {
  pvm::TrackerOptions ref;
  ref.center_size = 0.2;
  auto t = pvm::make_tracker("center", ref);
  EXPECT_FALSE(t->track(gray_frame()).box);  // before priming
  t->prime(gray_frame(), Box{1, 1, 10, 10});
  EXPECT_EQ(t->track(gray_frame()).box, (Box{38, 38, 19, 19}));  // §10
  auto p = pvm::make_tracker("center");                          // paper: 10%
  p->prime(gray_frame(), Box{1, 1, 10, 10});
  EXPECT_EQ(p->track(gray_frame()).box, (Box{43, 43, 9, 9}));
  EXPECT_EQ(p->track(gray_frame(160, 120)).box, (Box{72, 54, 16, 12}));
  pvm::TrackerOptions bad;
  bad.center_size = 0.0;
  EXPECT_THROW(pvm::make_tracker("center", bad), pvm::UsageError);
}

TEST(GroundTruthTracker, ReturnsTheGroundTruth) {
  auto t = pvm::make_tracker("gt");
  t->prime(gray_frame(), Box{1, 1, 10, 10});
  t->set_ground_truth(Box{3, 4, 5, 6}, 0);
  EXPECT_EQ(t->track(gray_frame()).box, (Box{3, 4, 5, 6}));
  t->set_ground_truth(std::nullopt, 1);
  EXPECT_FALSE(t->track(gray_frame()).box);
}

namespace {

std::vector<MaybeBox> perturbed_run(const pvm::TrackerOptions& opt, const Box& g, int frames,
                                    const std::string& seq = "s") {
  auto t = pvm::make_tracker("gt_perturbed", opt);
  t->begin_sequence(sequence(seq));
  t->prime(gray_frame(), g);
  std::vector<MaybeBox> out;
  for (int i = 0; i < frames; ++i) {
    t->set_ground_truth(g, i);
    out.push_back(t->track(gray_frame()).box);
  }
  return out;
}

}  // namespace

TEST(PerturbedGt, PaperFormStaysWithinItsBoundsBothWays) {
  pvm::TrackerOptions opt;  // paper form, p = 0.4
  const Box g{38, 33, 20, 30};
  const auto boxes = perturbed_run(opt, g, 400);
  int left = 0, right = 0, smaller = 0, larger = 0;
  for (const auto& b : boxes) {
    ASSERT_TRUE(b);
    const double cx = b->x + b->w / 2.0, cy = b->y + b->h / 2.0;
    EXPECT_LE(std::abs(cx - 48.0), 0.4 * 20 + 1.0);
    EXPECT_LE(std::abs(cy - 48.0), 0.4 * 30 + 1.0);
    EXPECT_GE(b->w, 0.6 * 20 - 1.0);
    EXPECT_LE(b->w, 1.4 * 20 + 1.0);
    EXPECT_GE(b->h, 0.6 * 30 - 1.0);
    EXPECT_LE(b->h, 1.4 * 30 + 1.0);
    EXPECT_GE(b->x, 0);
    EXPECT_LE(b->x + b->w, 96);
    left += cx < 46.0;
    right += cx > 50.0;
    smaller += b->w < 18;
    larger += b->w > 22;
  }
  // Uniform ±40%: every direction is well represented.
  EXPECT_GT(left, 100);
  EXPECT_GT(right, 100);
  EXPECT_GT(smaller, 100);
  EXPECT_GT(larger, 100);
}

TEST(PerturbedGt, PaperFormIsClippedToTheImage) {
  pvm::TrackerOptions opt;
  for (const auto& b : perturbed_run(opt, Box{0, 80, 20, 16}, 200)) {
    ASSERT_TRUE(b);
    EXPECT_GE(b->x, 0);
    EXPECT_GE(b->y, 0);
    EXPECT_GE(b->w, 1);
    EXPECT_GE(b->h, 1);
    EXPECT_LE(b->x + b->w, 96);
    EXPECT_LE(b->y + b->h, 96);
  }
}

TEST(PerturbedGt, ReferenceFormShiftsOnlyRightAndDown) {
  pvm::TrackerOptions opt;
  opt.perturb_reference = true;
  const Box g{30, 30, 20, 30};
  for (const auto& b : perturbed_run(opt, g, 400)) {
    ASSERT_TRUE(b);
    // scale by f in (1, 1.2]: x in [x - 0.1w, x]; shift in [0, 0.2 w_b] added to x and to w.
    EXPECT_GE(b->x, 30 - 2 - 1);
    EXPECT_LE(b->x, 30 + static_cast<int>(0.2 * 24) + 1);
    EXPECT_GE(b->w, 20 - 1);
    EXPECT_LE(b->w, 24 + static_cast<int>(0.2 * 24));
    EXPECT_GE(b->y, 30 - 3 - 1);
    EXPECT_LE(b->y, 30 + static_cast<int>(0.2 * 36) + 1);
    EXPECT_GE(b->h, 30 - 1);
    EXPECT_LE(b->h, 36 + static_cast<int>(0.2 * 36));
  }
}

TEST(PerturbedGt, ReproduciblePerSeedAndSequence) {
  pvm::TrackerOptions a, b;
  a.seed = 7;
  b.seed = 8;
  const Box g{30, 30, 20, 20};
  EXPECT_EQ(perturbed_run(a, g, 50), perturbed_run(a, g, 50));
  EXPECT_NE(perturbed_run(a, g, 50), perturbed_run(b, g, 50));
  EXPECT_NE(perturbed_run(a, g, 50, "s"), perturbed_run(a, g, 50, "t"));
  pvm::TrackerOptions r = a;
  r.perturb_reference = true;
  EXPECT_EQ(perturbed_run(r, g, 50), perturbed_run(r, g, 50));
}

TEST(PerturbedGt, EmptyGroundTruthIsAbsent) {
  for (bool reference : {false, true}) {
    pvm::TrackerOptions opt;
    opt.perturb_reference = reference;
    auto t = pvm::make_tracker("gt_perturbed", opt);
    t->begin_sequence(sequence("s"));
    EXPECT_FALSE(t->track(gray_frame()).box);  // never told
    t->set_ground_truth(std::nullopt, 0);
    EXPECT_FALSE(t->track(gray_frame()).box);
  }
}

TEST(ColorTrackers, FollowTheSquareAndLoseItWhenItLeaves) {
  const auto s = pvm::test::moving_square(40, 15);
  for (const char* name : {"hs", "uv"}) {
    auto t = pvm::make_tracker(name);
    EXPECT_EQ(t->name(), name);
    EXPECT_FALSE(t->track(s.frames[0]).box) << name << " before priming";
    const RunStats st = run(*t, s, 0.5);
    EXPECT_GE(st.good, st.present * 9 / 10) << name;
    EXPECT_GE(st.said_absent, st.absent - 2) << name;
  }
}

TEST(ColorTrackers, FindTheSquareAgainAfterLosingIt) {
  // Present, gone, back: the search mode (box filter, flood fill) must pick it up again.
  auto s = pvm::test::moving_square(30, 5);
  const auto back = pvm::test::moving_square(30, 0);
  for (int i = 10; i < 30; ++i) {
    s.frames.push_back(back.frames[static_cast<size_t>(i)]);
    s.boxes.push_back(back.boxes[static_cast<size_t>(i)]);
  }
  for (const char* name : {"hs", "uv"}) {
    auto t = pvm::make_tracker(name);
    const RunStats st = run(*t, s, 0.3);
    EXPECT_GE(st.good, st.present - 3) << name;
  }
}

struct OpenCvCase {
  const char* name;
  int side;          // square size; MOSSE needs a larger target to pass its PSR test
  double min_good;   // fraction of target frames with IoU > 0.3
  bool says_absent;  // whether it reports the target's disappearance
};

class OpenCvTrackers : public ::testing::TestWithParam<OpenCvCase> {};

TEST_P(OpenCvTrackers, PrimeAndTrackTheMovingSquare) {
  const OpenCvCase c = GetParam();
  const auto s = pvm::test::moving_square(30, 8, c.side);
  auto t = pvm::make_tracker(c.name);
  EXPECT_EQ(t->name(), c.name);
  EXPECT_FALSE(t->track(s.frames[0]).box);  // never primed
  const RunStats st = run(*t, s, 0.3);
  EXPECT_GE(st.good, static_cast<int>(c.min_good * st.present)) << c.name << ": " << st.good << "/" << st.present;
  if (c.says_absent) {
    EXPECT_GE(st.said_absent, st.absent / 2) << c.name;
  }
}

TEST_P(OpenCvTrackers, DegeneratePrimingBoxGivesAbsentUntilPrimedAgain) {
  const OpenCvCase c = GetParam();
  const auto s = pvm::test::moving_square(30, 0, c.side);
  auto t = pvm::make_tracker(c.name);
  t->begin_sequence(sequence("s"));
  t->prime(s.frames[0], Box{10, 10, 0, 12});
  EXPECT_FALSE(t->track(s.frames[1]).box);
  t->prime(s.frames[0], Box{200, 200, 10, 10});  // outside the frame
  EXPECT_FALSE(t->track(s.frames[1]).box);
  // Tiny boxes: MIL and Boosting never returned from init on these (a hang in the benchmark); every
  // tracker must come back, and those two say absent.
  for (const Box& tiny : {Box{10, 10, 2, 10}, Box{10, 10, 4, 4}, Box{10, 10, 3, 5}, Box{10, 10, 1, 1}}) {
    t->prime(s.frames[0], tiny);
    const auto after = t->track(s.frames[1]);
    if (std::string(c.name) == "mil" || std::string(c.name) == "boosting" || std::string(c.name) == "tld") {
      EXPECT_FALSE(after.box) << c.name;
    }
  }
  t->prime(s.frames[0], *s.boxes[0]);
  const auto r = t->track(s.frames[1]);
  if (c.min_good >= 0.8) {
    ASSERT_TRUE(r.box) << c.name;
    EXPECT_GT(pvm::box_iou(*r.box, *s.boxes[1]), 0.3) << c.name;
  }
}

INSTANTIATE_TEST_SUITE_P(All, OpenCvTrackers,
                         ::testing::Values(OpenCvCase{"csrt", 20, 0.9, true}, OpenCvCase{"kcf", 20, 0.9, true},
                                           OpenCvCase{"mil", 20, 0.8, false}, OpenCvCase{"tld", 20, 0.7, true},
                                           OpenCvCase{"medianflow", 20, 0.7, true}, OpenCvCase{"mosse", 32, 0.6, true},
                                           OpenCvCase{"boosting", 20, 0.8, false}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(TrackerFactory, NamesAreCaseInsensitive) {
  EXPECT_EQ(pvm::make_tracker("KCF")->name(), "kcf");
  EXPECT_EQ(pvm::make_tracker("Null")->name(), "null");
  EXPECT_EQ(pvm::make_tracker("GT_Perturbed")->name(), "gt_perturbed");
  EXPECT_EQ(pvm::make_tracker("Recorded:MyTracker")->name(), "recorded:MyTracker");  // the stem keeps its case
}

TEST(TrackerFactory, EveryKnownNameIsMade) {
  for (const auto& n : pvm::known_tracker_names()) {
    EXPECT_NO_THROW(pvm::make_tracker(n)) << n;
  }
}

TEST(TrackerFactory, UnknownNameListsTheKnownOnes) {
  try {
    pvm::make_tracker("kfc");
    FAIL() << "no error";
  } catch (const pvm::UsageError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unknown tracker 'kfc'"), std::string::npos) << m;
    for (const char* n : {"null", "center", "gt_perturbed", "hs", "uv", "csrt", "kcf", "boosting", "recorded:NAME"}) {
      EXPECT_NE(m.find(n), std::string::npos) << n << " missing in: " << m;
    }
  }
  EXPECT_THROW(pvm::make_tracker("recorded:"), pvm::UsageError);
  EXPECT_THROW(pvm::make_tracker("pvm:model.pvm"), pvm::UsageError);
}

namespace {

pvm::Sequence recorded_sequence(const std::string& dir, int frames) {
  pvm::Sequence s;
  s.name = "seq";
  s.path = dir;
  s.width = 320;
  s.height = 240;
  s.frame_count = frames;
  return s;
}

void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace

TEST(RecordedTracker, ReadsTldBoxesAndScalesThem) {
  const std::string dir = pvm::test::temp_dir("recorded");
  write_file(dir + "/mine.txt", "10,20,110,70\nNaN,NaN,NaN,NaN\n0 0 320 240\n5.5, 6, 15.5, 17\n\n");
  auto t = pvm::make_tracker("recorded:mine");
  t->begin_sequence(recorded_sequence(dir, 4));
  const cv::Mat f = gray_frame(160, 120);  // half the native 320x240
  // The dataset reader rounds corners to the nearest pixel: 5.5,6,15.5,17 -> (6,6,10,11) native -> (3,3,5,5).
  const std::vector<MaybeBox> want = {Box{5, 10, 50, 25}, std::nullopt, Box{0, 0, 160, 120}, Box{3, 3, 5, 5}};
  // With the frame index given by the benchmark (priming at frame 2 here) ...
  t->prime(f, Box{0, 0, 1, 1});
  for (int i : {2, 3, 0, 1}) {
    t->set_ground_truth(std::nullopt, i);
    EXPECT_EQ(t->track(f).box, want[static_cast<size_t>(i)]) << i;
  }
  // ... or counting frames from the start of the sequence.
  t->begin_sequence(recorded_sequence(dir, 4));
  for (int i = 0; i < 4; ++i) EXPECT_EQ(t->track(f).box, want[static_cast<size_t>(i)]) << i;
  EXPECT_FALSE(t->track(f).box);  // past the end
  // A file shorter than the sequence: the frames after its last line are absent.
  write_file(dir + "/short.txt", "0,0,32,24\n");
  auto s = pvm::make_tracker("recorded:short");
  s->begin_sequence(recorded_sequence(dir, 3));
  EXPECT_EQ(s->track(f).box, (Box{0, 0, 16, 12}));
  EXPECT_FALSE(s->track(f).box);
}

TEST(RecordedTracker, VideoSequencesUseTheStem) {
  const std::string dir = pvm::test::temp_dir("recorded_video");
  write_file(dir + "/clip.other.txt", "0,0,32,24\n");
  auto t = pvm::make_tracker("recorded:other");
  t->begin_sequence(recorded_sequence(dir + "/clip.mp4", 1));
  EXPECT_EQ(t->track(gray_frame(32, 24)).box, (Box{0, 0, 3, 2}));
}

TEST(RecordedTracker, ErrorsNameTheFile) {
  const std::string dir = pvm::test::temp_dir("recorded_err");
  auto t = pvm::make_tracker("recorded:none");
  try {
    t->begin_sequence(recorded_sequence(dir, 1));
    FAIL() << "no error";
  } catch (const pvm::DataError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/none.txt"), std::string::npos) << e.what();
  }
  write_file(dir + "/bad.txt", "1,2,3,4\n1,2,3\n");
  try {
    pvm::make_tracker("recorded:bad")->begin_sequence(recorded_sequence(dir, 2));
    FAIL() << "no error";
  } catch (const pvm::DataError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/bad.txt:2"), std::string::npos) << e.what();
  }
  write_file(dir + "/long.txt", "1,2,3,4\n1,2,3,4\n1,2,3,4\n");
  EXPECT_THROW(pvm::make_tracker("recorded:long")->begin_sequence(recorded_sequence(dir, 2)), pvm::DataError);
  // An inverted box (x2 < x1) in a recorded output reads as "absent", as the dataset reader does.
  write_file(dir + "/inverted.txt", "10,2,3,4\n");
  auto inv = pvm::make_tracker("recorded:inverted");
  inv->begin_sequence(recorded_sequence(dir, 1));
  EXPECT_FALSE(inv->track(gray_frame(320, 240)).box);
  write_file(dir + "/word.txt", "1,2,x,4\n");
  EXPECT_THROW(pvm::make_tracker("recorded:word")->begin_sequence(recorded_sequence(dir, 1)), pvm::DataError);
  fs::remove_all(dir);
}
