// The shipped real datasets (../shared/data/labeled: OTB, VOT, TLD) read in place; skipped when absent.
#include <gtest/gtest.h>

#include <algorithm>

#include "pvm/dataset.h"
#include "test_support.h"

using pvm::Sequence;

namespace {

const Sequence& by_name(const std::vector<Sequence>& seqs, const std::string& name) {
  auto it = std::find_if(seqs.begin(), seqs.end(), [&](const Sequence& s) { return s.name == name; });
  if (it == seqs.end()) throw std::runtime_error("no sequence " + name);
  return *it;
}

long absent(const Sequence& s) { return std::count(s.boxes.begin(), s.boxes.end(), std::nullopt); }

}  // namespace

TEST(DatasetReal, OtbFolderHoldsFiveSequencesSortedByName) {
  PVM_REQUIRE_SHARED_DATA(data);
  std::vector<Sequence> seqs = pvm::load_sequences(data + "/labeled/otb");
  ASSERT_EQ(seqs.size(), 5u);
  std::vector<std::string> names;
  for (const Sequence& s : seqs) names.push_back(s.name);
  EXPECT_EQ(names, (std::vector<std::string>{"Bird2", "Crossing", "DragonBaby", "Human3", "MotorRolling"}));
  const Sequence& c = by_name(seqs, "Crossing");
  EXPECT_EQ(c.format, "otb");
  EXPECT_EQ(c.frame_count, 120);
  EXPECT_EQ(c.width, 360);
  EXPECT_EQ(c.height, 240);
  ASSERT_TRUE(c.labeled);
  ASSERT_EQ(c.boxes.size(), 120u);
  EXPECT_EQ(c.boxes[0], (pvm::Box{204, 150, 17, 50}));  // "205,151,17,50", 1-based
  EXPECT_EQ(absent(c), 0);
  EXPECT_EQ(by_name(seqs, "Human3").frame_count, 199);  // last line without a line end
  EXPECT_EQ(by_name(seqs, "Human3").width, 480);
  EXPECT_EQ(by_name(seqs, "Human3").height, 640);
}

TEST(DatasetReal, VotBall1) {
  PVM_REQUIRE_SHARED_DATA(data);
  std::vector<Sequence> seqs = pvm::load_sequences(data + "/labeled/vot/ball1");
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.format, "vot");
  EXPECT_EQ(s.frame_count, 105);
  EXPECT_EQ(s.width, 1280);
  EXPECT_EQ(s.height, 720);
  ASSERT_EQ(s.boxes.size(), 105u);
  EXPECT_EQ(s.boxes[0], (pvm::Box{492, 417, 47, 46}));
  EXPECT_EQ(absent(s), 0);
}

TEST(DatasetReal, TldPedestrian2HasAbsentFrames) {
  PVM_REQUIRE_SHARED_DATA(data);
  std::vector<Sequence> seqs = pvm::load_sequences(data + "/labeled/tld/04_pedestrian2");
  ASSERT_EQ(seqs.size(), 1u);
  const Sequence& s = seqs[0];
  EXPECT_EQ(s.format, "tld");
  EXPECT_EQ(s.name, "04_pedestrian2");
  EXPECT_EQ(s.frame_count, 338);
  EXPECT_EQ(s.width, 320);
  EXPECT_EQ(s.height, 240);
  ASSERT_EQ(s.boxes.size(), 338u);
  EXPECT_EQ(absent(s), 72);
  EXPECT_EQ(s.boxes[0], (pvm::Box{124, 136, 21, 53}));  // "124,136,145,189"
  EXPECT_EQ(s.label_file, data + "/labeled/tld/04_pedestrian2/gt.txt");

  // Other trackers' outputs beside the labels, read as recorded trackers.
  std::vector<pvm::MaybeBox> online = pvm::read_tld_boxes(data + "/labeled/tld/04_pedestrian2/OnlineBoost.txt", 338);
  EXPECT_EQ(online.size(), 338u);
  EXPECT_EQ(online[0], (pvm::Box{130, 134, 21, 53}));
  EXPECT_FALSE(online[337].has_value());  // its output stops after 43 frames
}

TEST(DatasetReal, WholeLabeledFolderLoadsAndChecksWithoutError) {
  PVM_REQUIRE_SHARED_DATA(data);
  std::vector<Sequence> seqs = pvm::load_sequences(data + "/labeled");
  EXPECT_EQ(seqs.size(), 12u);
  for (const Sequence& s : seqs) {
    EXPECT_TRUE(s.labeled) << s.name;
    EXPECT_EQ(static_cast<int>(s.boxes.size()), s.frame_count) << s.name;
  }
  std::vector<pvm::DataIssue> issues = pvm::check_sequences(data + "/labeled");
  int warnings = 0;
  for (const pvm::DataIssue& i : issues) {
    EXPECT_FALSE(i.error) << i.file << ":" << i.line << ": " << i.message;
    warnings += !i.error;
  }
  // Partly-out-of-view boxes are a genuine property of the shipped labels (warnings, not errors).
  RecordProperty("warnings", warnings);
}
