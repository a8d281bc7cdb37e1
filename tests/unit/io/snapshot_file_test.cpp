// Tests of the snapshot container: round trip, the byte layout of docs/snapshot-format.md (checked with
// an independent encoder), hostile and damaged input, and atomic writing when the disk fills up.
#include "pvm/snapshot_file.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <xxhash.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "pvm/errors.h"
#include "test_support.h"

namespace fs = std::filesystem;
using pvm::DType;
using pvm::SnapshotError;
using pvm::TensorView;

namespace {

using Bytes = std::vector<uint8_t>;

Bytes read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void write_bytes(const std::string& path, const Bytes& b) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// An encoder written from docs/snapshot-format.md alone, to pin the layout and to make files with a
// valid checksum but hostile contents.
struct RawTensor {
  std::string name;
  uint8_t dtype;
  std::vector<int64_t> shape;
  Bytes data;
  uint64_t declared_bytes = UINT64_MAX;  // UINT64_MAX: data.size()
  uint32_t declared_name_len = UINT32_MAX;
  uint32_t declared_ndim = UINT32_MAX;
};

template <typename T>
void put(Bytes& b, T v) {
  uint8_t tmp[sizeof(T)];
  std::memcpy(tmp, &v, sizeof(T));
  b.insert(b.end(), tmp, tmp + sizeof(T));
}

Bytes encode(const std::string& meta, const std::vector<RawTensor>& tensors, uint32_t version = 1,
             uint64_t declared_meta_len = UINT64_MAX, uint32_t declared_count = UINT32_MAX) {
  Bytes b = {'P', 'V', 'M', 'S', 'N', 'A', 'P', '\0'};
  put<uint32_t>(b, version);
  put<uint64_t>(b, declared_meta_len == UINT64_MAX ? meta.size() : declared_meta_len);
  b.insert(b.end(), meta.begin(), meta.end());
  put<uint32_t>(b, declared_count == UINT32_MAX ? static_cast<uint32_t>(tensors.size()) : declared_count);
  for (const RawTensor& t : tensors) {
    put<uint32_t>(b, t.declared_name_len == UINT32_MAX ? static_cast<uint32_t>(t.name.size()) : t.declared_name_len);
    b.insert(b.end(), t.name.begin(), t.name.end());
    put<uint8_t>(b, t.dtype);
    put<uint32_t>(b, t.declared_ndim == UINT32_MAX ? static_cast<uint32_t>(t.shape.size()) : t.declared_ndim);
    for (int64_t d : t.shape) put<int64_t>(b, d);
    put<uint64_t>(b, t.declared_bytes == UINT64_MAX ? t.data.size() : t.declared_bytes);
    while (b.size() % 64 != 0) b.push_back(0);
    b.insert(b.end(), t.data.begin(), t.data.end());
  }
  put<uint64_t>(b, XXH3_64bits(b.data(), b.size()));
  return b;
}

Bytes as_bytes(const void* p, size_t n) {
  const auto* c = static_cast<const uint8_t*>(p);
  return Bytes(c, c + n);
}

// Expects read_snapshot_file(path) to throw SnapshotError mentioning `part` and the path.
void expect_read_error(const std::string& path, const std::string& part) {
  try {
    pvm::read_snapshot_file(path);
    ADD_FAILURE() << "no SnapshotError (wanted '" << part << "')";
  } catch (const SnapshotError& e) {
    std::string msg = e.what();
    EXPECT_NE(msg.find(part), std::string::npos) << "message: " << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << "message does not name the file: " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

// Reading must throw SnapshotError and nothing else (no crash, no other exception type).
bool read_throws_snapshot_error(const std::string& path) {
  try {
    pvm::read_snapshot_file(path);
  } catch (const SnapshotError&) {
    return true;
  }
  return false;
}

struct Fixture {
  std::vector<float> f32 = {1.5f, -2.25f, 3.0f, 0.0f, 1e-30f, -7.0f};
  std::vector<double> f64 = {3.141592653589793, -1e300, 0.5, 2.0, 42.0};
  std::vector<int64_t> i64 = {1, -2, INT64_MAX, INT64_MIN, 0, 7, 8, 9};
  std::vector<uint8_t> u8 = {0, 1, 2, 254, 255, 128, 64};
  float scalar = 0.125f;
  std::vector<float> second_f32 = {9.0f, 8.0f};
  nlohmann::json meta = {{"spec", {{"name", "tiny"}, {"layers", {3, 2, 1}}}},
                         {"step", 123456789012LL},
                         {"note", "päth ünïcode ✓"},
                         {"rates", {0.01, 0.002}}};
  std::vector<TensorView> views() const {
    return {
        {"unit0/w", DType::kF32, {2, 3}, f32.data()},
        {"unit0/momentum", DType::kF64, {5}, f64.data()},
        {"counters", DType::kI64, {2, 2, 2}, i64.data()},
        {"bytes", DType::kU8, {7}, u8.data()},
        {"scalar", DType::kF32, {}, &scalar},
        {"empty", DType::kF32, {0, 4}, nullptr},
        {"unit1/w", DType::kF32, {1, 2}, second_f32.data()},
    };
  }
};

std::string small_snapshot(const std::string& dir) {
  Fixture fx;
  std::string path = dir + "/small.pvmsnap";
  pvm::write_snapshot_file(path, {{"step", 3}, {"name", "x"}},
                           {{"a", DType::kF32, {3}, fx.f32.data()}, {"b", DType::kU8, {2}, fx.u8.data()}});
  return path;
}

std::vector<std::string> leftover_tmp_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp.") != std::string::npos) out.push_back(e.path().string());
  }
  return out;
}

}  // namespace

TEST(Snapshot, RoundTripEveryDtypeAndMetadata) {
  std::string dir = pvm::test::temp_dir("snap_roundtrip");
  std::string path = dir + "/model.pvmsnap";
  Fixture fx;
  pvm::write_snapshot_file(path, fx.meta, fx.views());
  EXPECT_TRUE(leftover_tmp_files(dir).empty());
  EXPECT_TRUE(pvm::looks_like_snapshot(path));

  pvm::SnapshotContents c = pvm::read_snapshot_file(path);
  EXPECT_EQ(c.format_version, pvm::kSnapshotFormatVersion);
  EXPECT_EQ(c.path, path);
  EXPECT_EQ(c.meta, fx.meta);
  auto views = fx.views();
  ASSERT_EQ(c.tensors.size(), views.size());
  for (size_t i = 0; i < views.size(); ++i) {
    const pvm::Tensor& t = c.tensors[i];
    EXPECT_EQ(t.name, views[i].name);
    EXPECT_EQ(t.dtype, views[i].dtype);
    EXPECT_EQ(t.shape, views[i].shape);
    size_t n = static_cast<size_t>(t.element_count()) * pvm::dtype_size(t.dtype);
    ASSERT_EQ(t.bytes.size(), n) << t.name;
    if (n > 0) {
      EXPECT_EQ(std::memcmp(t.bytes.data(), views[i].data, n), 0) << t.name;
    }
  }
  EXPECT_EQ(c.get("unit0/w").f32()[4], 1e-30f);
  EXPECT_EQ(c.get("unit0/momentum").f64()[1], -1e300);
  EXPECT_EQ(c.get("counters").i64()[3], INT64_MIN);
  EXPECT_EQ(c.get("scalar").element_count(), 1);
  EXPECT_EQ(c.get("empty").element_count(), 0);
  EXPECT_TRUE(c.has("bytes"));
  EXPECT_FALSE(c.has("nope"));
  try {
    c.get("unit7/w");
    ADD_FAILURE() << "get of a missing tensor did not throw";
  } catch (const SnapshotError& e) {
    EXPECT_NE(std::string(e.what()).find("unit7/w"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW(c.get("unit0/w").f64(), SnapshotError);
  EXPECT_THROW(c.get("bytes").i64(), SnapshotError);
}

TEST(Snapshot, FileBytesFollowTheDocumentedLayout) {
  std::string dir = pvm::test::temp_dir("snap_layout");
  std::string path = dir + "/m.pvmsnap";
  Fixture fx;
  pvm::write_snapshot_file(path, fx.meta, fx.views());
  std::vector<RawTensor> raw;
  for (const TensorView& v : fx.views()) {
    int64_t n = 1;
    for (int64_t d : v.shape) n *= d;
    raw.push_back({v.name, static_cast<uint8_t>(v.dtype), v.shape,
                   as_bytes(v.data, static_cast<size_t>(n) * pvm::dtype_size(v.dtype))});
  }
  Bytes expect = encode(fx.meta.dump(), raw);
  Bytes got = read_bytes(path);
  EXPECT_EQ(got, expect);
  // An independently encoded file is read back too.
  std::string other = dir + "/independent.pvmsnap";
  write_bytes(other, expect);
  EXPECT_EQ(pvm::read_snapshot_file(other).meta, fx.meta);
}

TEST(Snapshot, LargeTensorsRoundTrip) {
  std::string dir = pvm::test::temp_dir("snap_large");
  std::string path = dir + "/big.pvmsnap";
  std::vector<float> big(3 * 1000 * 1000 + 17);
  std::mt19937 rng(1);
  for (float& v : big) v = std::uniform_real_distribution<float>(-1, 1)(rng);
  std::vector<double> small = {1, 2, 3};
  pvm::write_snapshot_file(path, {{"k", 1}},
                           {{"small", DType::kF64, {3}, small.data()},
                            {"big", DType::kF32, {static_cast<int64_t>(big.size())}, big.data()},
                            {"tail", DType::kF64, {3}, small.data()}});
  auto c = pvm::read_snapshot_file(path);
  ASSERT_EQ(c.get("big").bytes.size(), big.size() * 4);
  EXPECT_EQ(std::memcmp(c.get("big").f32(), big.data(), big.size() * 4), 0);
  EXPECT_EQ(c.get("tail").f64()[2], 3.0);
}

TEST(Snapshot, EveryBitFlipIsAnError) {
  std::string dir = pvm::test::temp_dir("snap_bitflip");
  Bytes good = read_bytes(small_snapshot(dir));
  std::string path = dir + "/flipped.pvmsnap";
  for (size_t i = 0; i < good.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      Bytes b = good;
      b[i] ^= static_cast<uint8_t>(1u << bit);
      write_bytes(path, b);
      ASSERT_TRUE(read_throws_snapshot_error(path)) << "byte " << i << " bit " << bit;
    }
  }
}

TEST(Snapshot, EveryTruncationIsAnError) {
  std::string dir = pvm::test::temp_dir("snap_trunc");
  Bytes good = read_bytes(small_snapshot(dir));
  std::string path = dir + "/cut.pvmsnap";
  for (size_t len = 0; len < good.size(); ++len) {
    write_bytes(path, Bytes(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(len)));
    ASSERT_TRUE(read_throws_snapshot_error(path)) << "length " << len;
  }
  write_bytes(path, Bytes(good.begin(), good.end() - 3));
  expect_read_error(path, "truncated");
  write_bytes(path, Bytes(good.begin(), good.begin() + 20));
  expect_read_error(path, "truncated");
}

TEST(Snapshot, FuzzTruncationsAndFlipsAlwaysThrowSnapshotError) {
  std::string dir = pvm::test::temp_dir("snap_fuzz");
  Bytes good = read_bytes(small_snapshot(dir));
  std::string path = dir + "/fuzz.pvmsnap";
  std::mt19937 rng(20240601);
  for (int iter = 0; iter < 2000; ++iter) {
    Bytes b = good;
    std::uniform_int_distribution<size_t> len(0, b.size());
    bool truncate = rng() % 2 == 0;
    if (truncate) b.resize(std::min(len(rng), b.size() - 1));
    int flips = truncate ? static_cast<int>(rng() % 3) : 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < flips && !b.empty(); ++k) {
      size_t at = std::uniform_int_distribution<size_t>(0, b.size() - 1)(rng);
      b[at] ^= static_cast<uint8_t>(1 + rng() % 255);
    }
    if (b == good) continue;  // flips that cancelled out leave a valid file
    write_bytes(path, b);
    ASSERT_TRUE(read_throws_snapshot_error(path)) << "iteration " << iter;
  }
}

TEST(Snapshot, NotASnapshot) {
  std::string dir = pvm::test::temp_dir("snap_magic");
  std::string json = dir + "/spec.json";
  std::ofstream(json) << "{\"layers\": [3, 2, 1]}\n";
  expect_read_error(json, "not a pvm snapshot");
  EXPECT_FALSE(pvm::looks_like_snapshot(json));
  EXPECT_FALSE(pvm::looks_like_snapshot(dir + "/missing"));
  write_bytes(dir + "/short", {'P', 'V', 'M'});
  EXPECT_FALSE(pvm::looks_like_snapshot(dir + "/short"));
  EXPECT_TRUE(pvm::looks_like_snapshot(small_snapshot(dir)));
  expect_read_error(dir + "/missing", "No such file");
  expect_read_error(dir, "not a regular file");
}

TEST(Snapshot, NewerFormatVersion) {
  std::string dir = pvm::test::temp_dir("snap_version");
  std::string path = dir + "/future.pvmsnap";
  write_bytes(path, encode("{}", {}, 999));
  expect_read_error(path, "format version 999 is newer than this pvm reads");
  // Even when the rest is laid out differently (and so does not check out), newer is what is reported.
  Bytes b = read_bytes(small_snapshot(dir));
  uint32_t v = 999;
  std::memcpy(b.data() + 8, &v, 4);
  write_bytes(path, b);
  expect_read_error(path, "newer");
  write_bytes(path, encode("{}", {}, 0));
  expect_read_error(path, "version 0");
}

TEST(Snapshot, ChecksumMismatchSaysCorrupt) {
  std::string dir = pvm::test::temp_dir("snap_checksum");
  Bytes b = read_bytes(small_snapshot(dir));
  b[b.size() - 12] ^= 0x40;  // inside the last tensor's data
  std::string path = dir + "/corrupt.pvmsnap";
  write_bytes(path, b);
  expect_read_error(path, "checksum mismatch: corrupt");
}

TEST(Snapshot, ValidChecksumButBadContents) {
  std::string dir = pvm::test::temp_dir("snap_contents");
  std::string path = dir + "/x.pvmsnap";
  Bytes four = {1, 2, 3, 4};

  write_bytes(path, encode("{}", {{"t", 9, {1}, four}}));
  expect_read_error(path, "unknown dtype code 9");
  write_bytes(path, encode("{}", {{"t", 1, {2}, four}}));
  expect_read_error(path, "tensor size mismatch");
  write_bytes(path, encode("{}", {{"t", 1, {-1}, four}}));
  expect_read_error(path, "tensor size mismatch");
  write_bytes(path, encode("{}", {{"", 4, {4}, four}}));
  expect_read_error(path, "empty name");
  write_bytes(path, encode("{\"a\": ", {}));
  expect_read_error(path, "invalid metadata JSON");
  write_bytes(path, encode("{}", {{"t", 4, {4}, four}, {"t", 4, {4}, four}}));
  expect_read_error(path, "appears twice");
  Bytes extra = encode("{}", {{"t", 4, {4}, four}});
  extra.resize(extra.size() - 8);
  extra.insert(extra.end(), {0, 0, 0});
  put<uint64_t>(extra, XXH3_64bits(extra.data(), extra.size()));
  write_bytes(path, extra);
  expect_read_error(path, "unexpected bytes");
}

TEST(Snapshot, HostileLengthFieldsDoNotAllocate) {
  std::string dir = pvm::test::temp_dir("snap_hostile");
  std::string path = dir + "/h.pvmsnap";
  Bytes four = {1, 2, 3, 4};
  // Each of these would ask for exabytes if a length were trusted; all are "truncated".
  write_bytes(path, encode("{}", {}, 1, uint64_t{1} << 62));
  expect_read_error(path, "truncated");
  write_bytes(path, encode("{}", {}, 1, UINT64_MAX - 1));
  expect_read_error(path, "truncated");
  write_bytes(path, encode("{}", {{"t", 4, {4}, four}}, 1, UINT64_MAX, 0xFFFFFFF0u));
  expect_read_error(path, "truncated");
  RawTensor long_name{"t", 4, {4}, four};
  long_name.declared_name_len = 0xFFFFFFF0u;
  write_bytes(path, encode("{}", {long_name}));
  expect_read_error(path, "truncated");
  RawTensor huge{"t", 4, {4}, four};
  huge.declared_bytes = uint64_t{1} << 60;
  write_bytes(path, encode("{}", {huge}));
  expect_read_error(path, "truncated");
  huge.declared_bytes = UINT64_MAX;
  huge.declared_bytes -= 1;
  write_bytes(path, encode("{}", {huge}));
  expect_read_error(path, "truncated");
  RawTensor many_dims{"t", 4, {4}, four};
  many_dims.declared_ndim = 0xFFFFFFFFu - 1;
  write_bytes(path, encode("{}", {many_dims}));
  EXPECT_TRUE(read_throws_snapshot_error(path));
  RawTensor big_shape{"t", 1, {INT64_MAX, INT64_MAX, 4}, four};
  write_bytes(path, encode("{}", {big_shape}));
  expect_read_error(path, "tensor size mismatch");
}

TEST(Snapshot, InvalidTensorsAreRejectedBeforeWriting) {
  std::string dir = pvm::test::temp_dir("snap_invalid_write");
  std::string path = dir + "/m.pvmsnap";
  std::vector<float> v = {1, 2};
  EXPECT_THROW(pvm::write_snapshot_file(path, {}, {{"a", DType::kF32, {-2}, v.data()}}), SnapshotError);
  EXPECT_THROW(pvm::write_snapshot_file(path, {}, {{"a", DType::kF32, {2}, nullptr}}), SnapshotError);
  EXPECT_THROW(
      pvm::write_snapshot_file(path, {}, {{"a", DType::kF32, {2}, v.data()}, {"a", DType::kF32, {2}, v.data()}}),
      SnapshotError);
  EXPECT_THROW(pvm::write_snapshot_file(path, {}, {{"", DType::kF32, {2}, v.data()}}), SnapshotError);
  EXPECT_THROW(pvm::write_snapshot_file(path, {}, {{"a", static_cast<DType>(77), {2}, v.data()}}), SnapshotError);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE(leftover_tmp_files(dir).empty());
  // Bytes that are not UTF-8 (a path on Linux may hold any) are stored as U+FFFD, not refused: a run
  // on such a path once trained to the end and then could not write its snapshot.
  pvm::write_snapshot_file(path, {{"bad", std::string("a\xff\xfe")}}, {});
  EXPECT_EQ(pvm::read_snapshot_file(path).meta["bad"], "a\xef\xbf\xbd\xef\xbf\xbd");
}

TEST(Snapshot, UnwritableFolderIsNamedAndLeavesNoFile) {
  std::string dir = pvm::test::temp_dir("snap_nofolder");
  std::string missing = dir + "/does/not/exist";
  std::vector<float> v = {1, 2};
  try {
    pvm::write_snapshot_file(missing + "/m.pvmsnap", {}, {{"a", DType::kF32, {2}, v.data()}});
    ADD_FAILURE() << "no SnapshotError";
  } catch (const SnapshotError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--out"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir + "/does"));
  // A "folder" that is a regular file.
  std::ofstream(dir + "/plainfile") << "x";
  EXPECT_THROW(pvm::write_snapshot_file(dir + "/plainfile/m.pvmsnap", {}, {}), SnapshotError);
  // The path is a folder.
  EXPECT_THROW(pvm::write_snapshot_file(dir, {}, {}), SnapshotError);
  EXPECT_TRUE(leftover_tmp_files(dir).empty());
}

TEST(Snapshot, OverwriteReplacesAtomically) {
  std::string dir = pvm::test::temp_dir("snap_overwrite");
  std::string path = dir + "/m.pvmsnap";
  std::vector<float> a = {1, 2}, b = {3, 4, 5};
  pvm::write_snapshot_file(path, {{"v", 1}}, {{"x", DType::kF32, {2}, a.data()}});
  pvm::write_snapshot_file(path, {{"v", 2}}, {{"x", DType::kF32, {3}, b.data()}});
  auto c = pvm::read_snapshot_file(path);
  EXPECT_EQ(c.meta["v"], 2);
  EXPECT_EQ(c.get("x").element_count(), 3);
  EXPECT_TRUE(leftover_tmp_files(dir).empty());
}

// Disk full, simulated by a file size limit in a child process: the write fails with a clear cause, no
// file appears under the final name, the temporary file is removed, and an earlier file survives.
TEST(Snapshot, DiskFullFailsCleanlyAndKeepsThePreviousFile) {
  std::string dir = pvm::test::temp_dir("snap_diskfull");
  std::string fresh = dir + "/fresh.pvmsnap";
  std::string existing = dir + "/existing.pvmsnap";
  std::vector<float> small = {1, 2, 3};
  pvm::write_snapshot_file(existing, {{"good", true}}, {{"s", DType::kF32, {3}, small.data()}});
  Bytes before = read_bytes(existing);

  std::vector<float> big(2 * 1024 * 1024, 0.5f);  // 8 MiB, over the 1 MiB limit below
  for (const std::string& target : {fresh, existing}) {
    int pipefd[2];
    ASSERT_EQ(pipe(pipefd), 0);
    pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(pipefd[0]);
      signal(SIGXFSZ, SIG_IGN);
      struct rlimit lim {};
      lim.rlim_cur = lim.rlim_max = 1024 * 1024;
      setrlimit(RLIMIT_FSIZE, &lim);
      std::string msg;
      int code = 3;
      try {
        pvm::write_snapshot_file(target, {{"big", true}},
                                 {{"b", DType::kF32, {static_cast<int64_t>(big.size())}, big.data()}});
        msg = "no error";
        code = 1;
      } catch (const SnapshotError& e) {
        msg = e.what();
        code = 0;
      } catch (...) {
        msg = "another exception type";
        code = 2;
      }
      ssize_t ignored = write(pipefd[1], msg.data(), msg.size());
      (void)ignored;
      _exit(code);
    }
    close(pipefd[1]);
    std::string msg;
    char buf[512];
    ssize_t n;
    while ((n = read(pipefd[0], buf, sizeof buf)) > 0) msg.append(buf, static_cast<size_t>(n));
    close(pipefd[0]);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "child died by a signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 0) << msg;
    EXPECT_NE(msg.find("File too large"), std::string::npos) << msg;
    EXPECT_NE(msg.find("free disk space or choose another --out"), std::string::npos) << msg;
    EXPECT_NE(msg.find(target), std::string::npos) << msg;
  }
  EXPECT_FALSE(fs::exists(fresh));
  EXPECT_TRUE(leftover_tmp_files(dir).empty());
  EXPECT_EQ(read_bytes(existing), before);
  EXPECT_EQ(pvm::read_snapshot_file(existing).meta["good"], true);
}
