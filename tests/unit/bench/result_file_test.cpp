// Result files: write/read round trip and file:line errors on malformed input.
#include <gtest/gtest.h>

#include <fstream>

#include "pvm/errors.h"
#include "pvm/scoring.h"
#include "test_support.h"

namespace pvm {
namespace {

void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(ResultFile, RoundTrip) {
  const std::string dir = test::temp_dir("result_file");
  SequenceRun run;
  run.tracker = "pvm:snap";
  run.sequence = "ball 1";
  run.width = 96;
  run.height = 96;
  run.first_frame = 3;
  run.frames = {{std::nullopt, std::nullopt, 0.0},
                {Box{1, 2, 3, 4}, Box{10, 20, 30, 40}, 0.0123456789012345},
                {Box{1, 2, 3, 4}, std::nullopt, 1e-7},
                {std::nullopt, Box{0, 0, 0, 0}, 2.5}};
  const std::string path = dir + "/r.txt";
  write_sequence_result(path, run);
  const SequenceRun back = read_sequence_result(path, "T", "S");
  EXPECT_EQ(back.tracker, "T");
  EXPECT_EQ(back.sequence, "S");
  EXPECT_EQ(back.width, 96);
  EXPECT_EQ(back.height, 96);
  EXPECT_EQ(back.first_frame, 3);
  ASSERT_EQ(back.frames.size(), run.frames.size());
  for (size_t i = 0; i < run.frames.size(); ++i) {
    EXPECT_EQ(back.frames[i].out, run.frames[i].out) << i;
    EXPECT_EQ(back.frames[i].seconds, run.frames[i].seconds) << i;  // exact: shortest round-trip digits
    EXPECT_FALSE(back.frames[i].gt);
  }
}

TEST(ResultFile, HandWrittenFileWithoutHeader) {
  const std::string dir = test::temp_dir("result_plain");
  write_file(dir + "/r.txt", "1, 2, 3, 4, 0.5\nabsent,0\n\n");
  const SequenceRun r = read_sequence_result(dir + "/r.txt", "t", "s");
  ASSERT_EQ(r.frames.size(), 2u);
  EXPECT_EQ(r.frames[0].out, MaybeBox(Box{1, 2, 3, 4}));
  EXPECT_EQ(r.frames[0].seconds, 0.5);
  EXPECT_FALSE(r.frames[1].out);
  EXPECT_EQ(r.width, 0);
}

TEST(ResultFile, MalformedLinesNameFileAndLine) {
  const std::string dir = test::temp_dir("result_bad");
  const std::string path = dir + "/bad.txt";
  const std::vector<std::string> bad_lines = {"1,2,3,0.5",    "1,2,3,x,0.5", "absent",   "absent,-1",
                                              "1,2,-3,4,0.1", "gone,0.1",    "1,2,3,4,", "1,2,3,4,nan"};
  for (const std::string& bad : bad_lines) {
    write_file(path, "# tracker: t\n1,2,3,4,0.1\n" + bad + "\n");
    try {
      read_sequence_result(path, "t", "s");
      ADD_FAILURE() << "no error for '" << bad << "'";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(path + ":3:"), std::string::npos) << e.what();
    }
  }
  write_file(path, "1,2,3,4,0.1\n\nabsent,0.1\n");
  try {
    read_sequence_result(path, "t", "s");
    ADD_FAILURE() << "no error for a blank line between frames";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":2:"), std::string::npos) << e.what();
  }
  write_file(path, "# size: 96by96\n");
  EXPECT_THROW(read_sequence_result(path, "t", "s"), DataError);
  EXPECT_THROW(read_sequence_result(dir + "/missing.txt", "t", "s"), DataError);
  EXPECT_THROW(write_sequence_result(dir + "/no/such/dir/r.txt", SequenceRun{}), UsageError);
}

TEST(ResultFile, SanitizeFileName) {
  EXPECT_EQ(sanitize_file_name("pvm:snap/a b"), "pvm_snap_a_b");
  EXPECT_EQ(sanitize_file_name("GT_pert_0.40"), "GT_pert_0.40");
  EXPECT_EQ(sanitize_file_name(".."), "_..");
  EXPECT_EQ(sanitize_file_name(""), "_");
}

}  // namespace
}  // namespace pvm
