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
  // UTF-8 is kept, so that names in other scripts stay apart (they once all became '_').
  EXPECT_EQ(sanitize_file_name("日本"), "日本");
  EXPECT_NE(sanitize_file_name("日本"), sanitize_file_name("中国"));
  EXPECT_EQ(sanitize_file_name("café au lait"), "café_au_lait");
  // Long names are cut at a character boundary and told apart by a hash of the whole name.
  const std::string a(300, 'N'), b = std::string(299, 'N') + "M";
  EXPECT_EQ(sanitize_file_name(a).size(), 109u);
  EXPECT_EQ(sanitize_file_name(a).substr(0, 101), std::string(100, 'N') + "-");
  EXPECT_NE(sanitize_file_name(a), sanitize_file_name(b));
  const std::string e = sanitize_file_name("x" + std::string(150, '\xc3'));  // not UTF-8: still cut
  EXPECT_LE(e.size(), 120u);
  std::string accents;
  for (int i = 0; i < 80; ++i) accents += "é";  // 2 bytes each after the x: byte 100 is inside one
  EXPECT_EQ(sanitize_file_name("x" + accents).substr(0, 99), "x" + accents.substr(0, 98));
}

// A name with a newline (a folder may be called so) stays on its header line, and the file reads back.
TEST(ResultFile, ControlCharactersInNamesAreEscaped) {
  const std::string dir = test::temp_dir("result_ctl");
  SequenceRun run;
  run.tracker = "t";
  run.sequence = "new\nline";
  run.width = 10;
  run.height = 10;
  run.frames.push_back({Box{1, 2, 3, 4}, Box{1, 2, 3, 4}, 0.1});
  write_sequence_result(dir + "/r.txt", run);
  std::ifstream f(dir + "/r.txt");
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("# sequence: new\\x0aline\n"), std::string::npos) << text;
  EXPECT_EQ(read_sequence_result(dir + "/r.txt", "t", "new\nline").frames.size(), 1u);
}

}  // namespace
}  // namespace pvm
