// Tests of the data fingerprint a training snapshot records (resume on changed data): it is the same
// for the same data, and it changes, with a message naming the path, when a file is replaced, edited
// in its last bytes, grown, or when a folder gains, loses or renames a frame — but not for files a run
// writes into its own --out folder or for files that are not data.
#include "pvm/data_fingerprint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_support.h"

namespace fs = std::filesystem;
using pvm::data_fingerprint;
using pvm::data_fingerprint_change;
using pvm::data_fingerprint_as;
using pvm::test::temp_dir;

namespace {

void write_bytes(const std::string& path, size_t n, char fill) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  std::string s(n, fill);
  f.write(s.data(), static_cast<std::streamsize>(s.size()));
}

}  // namespace

TEST(DataFingerprint, FileReplacedEditedOrGrownIsNamed) {
  const std::string dir = temp_dir("fp_file");
  const std::string clip = dir + "/clip.avi";
  write_bytes(clip, 300000, 'a');
  const std::vector<std::string> paths = {clip};
  const auto before = data_fingerprint(paths, 68);
  EXPECT_TRUE(pvm::is_data_fingerprint(before));
  EXPECT_EQ(data_fingerprint_change(before, data_fingerprint(paths, 68), paths), "");
  // Round trip through text, as in a snapshot.
  EXPECT_EQ(data_fingerprint_change(nlohmann::json::parse(before.dump()), data_fingerprint(paths, 68), paths), "");

  // Same size, one byte changed near the end (inside the last 64 KiB).
  {
    std::fstream f(clip, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(300000 - 10);
    f.put('b');
  }
  std::string why = data_fingerprint_change(before, data_fingerprint(paths, 68), paths);
  EXPECT_NE(why.find("'" + clip + "': its content differs"), std::string::npos) << why;

  write_bytes(clip, 500000, 'a');
  why = data_fingerprint_change(before, data_fingerprint(paths, 68), paths);
  EXPECT_NE(why.find("'" + clip + "' is 488 KB now, 292 KB when the snapshot was written"), std::string::npos) << why;

  // Same files, another frame count (a decoder that reads another number of frames).
  write_bytes(clip, 300000, 'a');
  {
    std::fstream f(clip, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(300000 - 10);
    f.put('b');
  }
  const auto edited = data_fingerprint(paths, 68);
  why = data_fingerprint_change(edited, data_fingerprint(paths, 70), paths);
  EXPECT_NE(why.find("70 frames a cycle now, 68 when"), std::string::npos) << why;

  fs::remove(clip);
  why = data_fingerprint_change(edited, data_fingerprint(paths, 68), paths);
  EXPECT_NE(why.find("'" + clip + "' cannot be read now"), std::string::npos) << why;
}

TEST(DataFingerprint, FolderCountsOnlyDataFilesOutsideTheRunsOutput) {
  const std::string dir = temp_dir("fp_folder");
  const std::string frames = dir + "/frames";
  fs::create_directories(frames + "/sub");
  for (int i = 0; i < 4; ++i) write_bytes(frames + "/" + std::to_string(i) + ".png", 100 + i, 'x');
  write_bytes(frames + "/sub/groundtruth_rect.txt", 40, '1');
  const std::vector<std::string> paths = {frames, "camera:0"};
  const auto before = data_fingerprint(paths, 4, frames + "/run");
  EXPECT_EQ(before["entries"][0]["files"], 5);
  EXPECT_EQ(before["entries"][0]["bytes"], 100 + 101 + 102 + 103 + 40);
  EXPECT_EQ(before["entries"][1]["kind"], "camera");

  // A run's outputs in its own --out inside the folder, and files that are not data: no change.
  fs::create_directories(frames + "/run");
  write_bytes(frames + "/run/train_log.csv", 1000, 'l');
  write_bytes(frames + "/run/final.pvm", 1000, 'p');
  write_bytes(frames + "/run/results.csv", 1000, 'r');
  write_bytes(frames + "/notes.md", 10, 'n');
  EXPECT_EQ(data_fingerprint_change(before, data_fingerprint(paths, 4, frames + "/run"), paths), "");
  // Without that exclusion the other .csv counts (it may be a label file); a training log never does.
  EXPECT_NE(data_fingerprint_change(before, data_fingerprint(paths, 4), paths), "");
  fs::remove(frames + "/run/results.csv");
  EXPECT_EQ(data_fingerprint_change(before, data_fingerprint(paths, 4), paths), "");

  write_bytes(frames + "/9.png", 50, 'y');
  std::string why = data_fingerprint_change(before, data_fingerprint(paths, 4, frames + "/run"), paths);
  EXPECT_NE(why.find("'" + frames + "' holds 6 frame, video and label files now, 5 when"), std::string::npos) << why;
  fs::remove(frames + "/9.png");

  // A frame renamed: same count and bytes, another name.
  fs::rename(frames + "/3.png", frames + "/3b.png");
  why = data_fingerprint_change(before, data_fingerprint(paths, 4, frames + "/run"), paths);
  EXPECT_NE(why.find("files were renamed or replaced"), std::string::npos) << why;
  fs::rename(frames + "/3b.png", frames + "/3.png");
  EXPECT_EQ(data_fingerprint_change(before, data_fingerprint(paths, 4, frames + "/run"), paths), "");

  // The run's --out is the data folder itself (or above it): every frame still counts (none did, so a
  // frame removed and another added went unnoticed), the run's own files and hidden ones do not.
  const auto inside = data_fingerprint(paths, 4, frames);
  EXPECT_EQ(inside["entries"][0]["files"], 5);
  write_bytes(frames + "/train_log.csv", 10, 'l');
  write_bytes(frames + "/._0.png", 10, 'm');
  fs::create_directories(frames + "/.pvm-bench-partial");
  write_bytes(frames + "/.pvm-bench-partial/a.png", 10, 'm');
  EXPECT_EQ(data_fingerprint_change(inside, data_fingerprint(paths, 4, dir), paths), "");
  fs::remove(frames + "/2.png");
  write_bytes(frames + "/7.png", 102, 'x');
  why = data_fingerprint_change(inside, data_fingerprint(paths, 4, frames), paths);
  EXPECT_NE(why.find("files were renamed or replaced"), std::string::npos) << why;

  // A snapshot of an older pvm counted a folder's files by other rules: its folders are not compared
  // (a false "files were renamed" refused its resume), its frame count still is.
  nlohmann::json older = inside;
  older.erase("rules");
  EXPECT_EQ(data_fingerprint_change(older, data_fingerprint(paths, 4, frames), paths), "");
  why = data_fingerprint_change(older, data_fingerprint(paths, 5, frames), paths);
  EXPECT_NE(why.find("5 frames a cycle now, 4 when"), std::string::npos) << why;

  // A label file edited to the same size (its lines reordered: labels now belong to other frames) is
  // seen (rules 3 and 4); a snapshot of rules 2, which counted names and sizes only, is compared by those.
  {
    const std::string seq = dir + "/seq";
    fs::create_directories(seq);
    write_bytes(seq + "/0.png", 40, 'a');
    std::ofstream(seq + "/groundtruth_rect.txt") << "1,2,3,4\n5,6,7,8\n";
    const std::vector<std::string> sp = {seq};
    const auto labeled = data_fingerprint(sp, 1);
    const auto labeled2 = data_fingerprint(sp, 1, "", 2);
    EXPECT_EQ(labeled["rules"], 4);
    EXPECT_EQ(labeled2["rules"], 2);
    std::ofstream(seq + "/groundtruth_rect.txt", std::ios::trunc) << "5,6,7,8\n1,2,3,4\n";
    why = data_fingerprint_change(labeled, data_fingerprint(sp, 1), sp);
    EXPECT_NE(why.find("or labels edited"), std::string::npos) << why;
    EXPECT_NE(data_fingerprint_change(labeled, data_fingerprint_as(labeled, sp, 1), sp), "");
    EXPECT_EQ(data_fingerprint_change(labeled2, data_fingerprint_as(labeled2, sp, 1), sp), "");
    write_bytes(seq + "/1.png", 40, 'b');
    EXPECT_NE(data_fingerprint_change(labeled2, data_fingerprint_as(labeled2, sp, 1), sp), "");
    fs::remove(seq + "/1.png");
    // Two lines swapped in the middle of a label file longer than 128 KiB (only its ends were hashed).
    std::string big;
    for (int i = 0; i < 20000; ++i) big += std::to_string(1000 + i) + ",2,3,4\n";
    std::ofstream(seq + "/groundtruth_rect.txt", std::ios::trunc) << big;
    const auto big_before = data_fingerprint(sp, 1);
    const auto big_before3 = data_fingerprint(sp, 1, "", 3);
    const size_t mid = big.find("11000,");
    std::swap_ranges(big.begin() + mid, big.begin() + mid + 13, big.begin() + mid + 13);
    std::ofstream(seq + "/groundtruth_rect.txt", std::ios::trunc) << big;
    EXPECT_NE(data_fingerprint_change(big_before, data_fingerprint(sp, 1), sp), "");
    // A rules-3 snapshot (ends of label files only) is compared by its rules: no false "labels edited".
    EXPECT_EQ(data_fingerprint_change(big_before3, data_fingerprint_as(big_before3, sp, 1), sp), "");
  }

  // A folder where a file was.
  fs::remove_all(frames);
  fs::create_directories(dir + "/other");
  write_bytes(frames, 10, 'z');
  why = data_fingerprint_change(before, data_fingerprint(paths, 4), paths);
  EXPECT_NE(why.find("'" + frames + "' is a file now, a folder when"), std::string::npos) << why;
}
