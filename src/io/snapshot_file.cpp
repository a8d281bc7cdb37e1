// The snapshot container (docs/snapshot-format.md): an atomic, checked writer and a validating reader
// that never trusts a length field further than the bytes the file actually has.
//
// The reader streams the file once through a small buffer and reads each tensor's data straight into
// that tensor's storage, hashing as it goes: no second copy of a ~200 MB file is ever held, and every
// length is checked against the bytes left in the file before anything is allocated.
#include "pvm/snapshot_file.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>

#include "pvm/errors.h"
#include "pvm/json_limits.h"

namespace fs = std::filesystem;

namespace pvm {

static_assert(std::endian::native == std::endian::little,
              "the snapshot format stores raw little-endian tensor data; a big-endian port must byte-swap");

namespace {

constexpr std::array<uint8_t, 8> kMagic = {'P', 'V', 'M', 'S', 'N', 'A', 'P', '\0'};
constexpr uint64_t kAlign = 64;
constexpr uint32_t kMaxNdim = 32;
// Smallest possible file: magic, version, metadata length, tensor count, checksum.
constexpr uint64_t kMinFileSize = 8 + 4 + 8 + 4 + 8;
// Smallest possible tensor record: name length, dtype, ndim, byte count.
constexpr uint64_t kMinTensorRecord = 4 + 1 + 4 + 8;

bool valid_dtype(uint8_t code) { return code >= 1 && code <= 4; }

const char* dtype_name(DType t) {
  switch (t) {
    case DType::kF32:
      return "f32";
    case DType::kF64:
      return "f64";
    case DType::kI64:
      return "i64";
    case DType::kU8:
      return "u8";
  }
  return "?";
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

// prod(shape) * elem, or false on a negative dimension or overflow.
bool byte_count(const std::vector<int64_t>& shape, size_t elem, uint64_t& out) {
  uint64_t n = elem;
  for (int64_t d : shape) {
    if (d < 0) return false;
    uint64_t ud = static_cast<uint64_t>(d);
    if (ud != 0 && n > std::numeric_limits<uint64_t>::max() / ud) return false;
    n *= ud;
  }
  if (n > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) return false;
  out = n;
  return true;
}

struct HashState {
  XXH3_state_t* s = XXH3_createState();
  HashState() {
    if (s == nullptr) throw std::bad_alloc();
    XXH3_64bits_reset(s);
  }
  ~HashState() { XXH3_freeState(s); }
  HashState(const HashState&) = delete;
  HashState& operator=(const HashState&) = delete;
  void update(const void* p, size_t n) { XXH3_64bits_update(s, p, n); }
  uint64_t digest() const { return XXH3_64bits_digest(s); }
};

// ---------------------------------------------------------------------------------------------------
// Writer

class SnapshotWriter {
 public:
  SnapshotWriter(std::string path, std::string tmp) : path_(std::move(path)), tmp_(std::move(tmp)) {}
  ~SnapshotWriter() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) ::unlink(tmp_.c_str());
  }
  SnapshotWriter(const SnapshotWriter&) = delete;
  SnapshotWriter& operator=(const SnapshotWriter&) = delete;

  void create(const std::string& dir) {
    fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) {
      int err = errno;
      throw SnapshotError(fmt::format(
          "cannot write snapshot {}: cannot create {} in folder {} ({}) — make the folder writable, free disk "
          "space, or choose another --out",
          path_, tmp_, dir, std::strerror(err)));
    }
  }

  void put(const void* p, size_t n) {
    hash_.update(p, n);
    offset_ += n;
    const auto* b = static_cast<const uint8_t*>(p);
    if (buf_.size() + n <= kBufferSize) {
      buf_.insert(buf_.end(), b, b + n);
      return;
    }
    flush();
    if (n >= kBufferSize) {
      write_all(b, n);  // large tensors go straight from the caller's memory
    } else {
      buf_.insert(buf_.end(), b, b + n);
    }
  }
  void put_u8(uint8_t v) { put(&v, 1); }
  void put_u32(uint32_t v) { put(&v, 4); }
  void put_u64(uint64_t v) { put(&v, 8); }
  void put_i64(int64_t v) { put(&v, 8); }
  void pad_to_alignment() {
    static constexpr std::array<uint8_t, kAlign> kZeros{};
    uint64_t pad = (kAlign - offset_ % kAlign) % kAlign;
    put(kZeros.data(), pad);
  }

  // Appends the checksum, syncs, closes and renames over the final path.
  void finish(const std::string& dir) {
    uint64_t sum = hash_.digest();
    buf_.insert(buf_.end(), reinterpret_cast<const uint8_t*>(&sum), reinterpret_cast<const uint8_t*>(&sum) + 8);
    flush();
    if (::fsync(fd_) != 0) fail("fsync");
    int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) fail("close");
    if (::rename(tmp_.c_str(), path_.c_str()) != 0) fail("rename");
    committed_ = true;
    // Make the rename itself durable. Some filesystems cannot fsync a folder (EINVAL); the file is in
    // place by now, so only a real I/O error is reported.
    int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) {
      int rc = ::fsync(dfd);
      int err = errno;
      ::close(dfd);
      if (rc != 0 && err == EIO) {
        throw SnapshotError(
            fmt::format("snapshot {} was written but its folder {} could not be synced ({}) — check the disk", path_,
                        dir, std::strerror(err)));
      }
    }
  }

 private:
  static constexpr size_t kBufferSize = 1 << 20;

  [[noreturn]] void fail(const char* what) const {
    int err = errno;
    throw SnapshotError(
        fmt::format("cannot write snapshot {}: {} of {} failed ({}) — free disk space or choose "
                    "another --out",
                    path_, what, tmp_, std::strerror(err)));
  }

  void flush() {
    write_all(buf_.data(), buf_.size());
    buf_.clear();
  }

  void write_all(const uint8_t* p, size_t n) {
    while (n > 0) {
      ssize_t w = ::write(fd_, p, std::min<size_t>(n, size_t{1} << 30));
      if (w < 0) {
        if (errno == EINTR) continue;
        fail("write");
      }
      if (w == 0) {
        errno = ENOSPC;
        fail("write");
      }
      p += w;
      n -= static_cast<size_t>(w);
    }
  }

  std::string path_;
  std::string tmp_;
  int fd_ = -1;
  bool committed_ = false;
  uint64_t offset_ = 0;
  HashState hash_;
  std::vector<uint8_t> buf_;
};

// ---------------------------------------------------------------------------------------------------
// Reader

class SnapshotReader {
 public:
  explicit SnapshotReader(std::string path) : path_(std::move(path)) {
    // O_NONBLOCK: a FIFO would otherwise block the open until something writes to it (it is refused
    // below as not a regular file; for a regular file the flag changes nothing).
    fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd_ < 0) {
      int err = errno;
      throw SnapshotError(fmt::format("cannot read snapshot {}: {} — check the path", path_, std::strerror(err)));
    }
    struct stat st {};
    if (::fstat(fd_, &st) != 0) {
      int err = errno;
      throw SnapshotError(fmt::format("cannot read snapshot {}: {} — check the path", path_, std::strerror(err)));
    }
    if (!S_ISREG(st.st_mode)) {
      throw SnapshotError(fmt::format("cannot read snapshot {}: not a regular file — give a snapshot file", path_));
    }
    size_ = static_cast<uint64_t>(st.st_size);
  }
  ~SnapshotReader() {
    if (fd_ >= 0) ::close(fd_);
  }
  SnapshotReader(const SnapshotReader&) = delete;
  SnapshotReader& operator=(const SnapshotReader&) = delete;

  SnapshotContents read(const TensorSink* sink = nullptr) {
    SnapshotContents c;
    c.path = path_;

    // Magic and version come before everything else: a newer format may lay out (and hash) the rest
    // differently, so it must be recognised as newer, not reported as corrupt.
    std::array<uint8_t, 8> magic{};
    size_t have = static_cast<size_t>(std::min<uint64_t>(size_, 8));
    raw_read(magic.data(), have);
    if (!std::equal(magic.begin(), magic.begin() + have, kMagic.begin())) {
      throw SnapshotError(
          fmt::format("{} is not a pvm snapshot (it does not start with the pvm snapshot magic) — "
                      "give a file written by pvm",
                      path_));
    }
    if (size_ < kMinFileSize) truncated("the file header", kMinFileSize);
    hash_.update(magic.data(), 8);
    pos_ = 8;
    end_ = size_ - 8;  // the trailing checksum is not part of the content

    c.format_version = get_u32("the format version");
    if (c.format_version > kSnapshotFormatVersion) {
      throw SnapshotError(
          fmt::format("{}: snapshot format version {} is newer than this pvm reads (up to {}) — "
                      "update pvm to load it",
                      path_, c.format_version, kSnapshotFormatVersion));
    }
    if (c.format_version == 0) {
      throw SnapshotError(
          fmt::format("{}: snapshot format version 0 is invalid: the file is corrupt — use an "
                      "intact copy or an earlier snapshot",
                      path_));
    }

    uint64_t meta_len = get_u64("the metadata length");
    need(meta_len, "the metadata");
    std::string meta_text(static_cast<size_t>(meta_len), '\0');
    get(meta_text.data(), meta_text.size(), "the metadata");
    if (sink && sink->on_meta) {
      // Only a hint for placing the tensors: the checksum has not been verified yet, so a metadata
      // that does not parse is reported (as corruption) after it.
      nlohmann::json early;
      try {
        early = parse_json(meta_text);
      } catch (const nlohmann::json::exception&) {
        early = nlohmann::json(nlohmann::json::value_t::discarded);
      }
      if (!early.is_discarded()) sink->on_meta(early);
    }

    uint32_t count = get_u32("the tensor count");
    if (count > remaining() / kMinTensorRecord) {
      truncated(fmt::format("{} tensors", count), pos_ + uint64_t{count} * kMinTensorRecord);
    }
    std::vector<uint8_t> codes;  // dtype codes, validated once the checksum holds
    c.tensors.reserve(count);
    codes.reserve(count);
    for (uint32_t i = 0; i < count; ++i) {
      Tensor t;
      std::string which = fmt::format("tensor #{}", i);
      uint32_t name_len = get_u32("the name length of " + which);
      need(name_len, "the name of " + which);
      t.name.assign(name_len, '\0');
      get(t.name.data(), name_len, "the name of " + which);
      which = fmt::format("tensor '{}'", t.name);
      uint8_t code = 0;
      get(&code, 1, "the dtype of " + which);
      uint32_t ndim = get_u32("the rank of " + which);
      if (ndim > kMaxNdim) {
        // Checked before the checksum only to bound the loop below; a corrupt rank is the likely cause.
        need(uint64_t{ndim} * 8, "the shape of " + which);
        corrupt_or(fmt::format("tensor '{}' claims {} dimensions (at most {} are allowed)", t.name, ndim, kMaxNdim));
      }
      t.shape.resize(ndim);
      for (uint32_t d = 0; d < ndim; ++d) t.shape[d] = static_cast<int64_t>(get_u64("the shape of " + which));
      uint64_t nbytes = get_u64("the byte count of " + which);
      uint64_t pad = (kAlign - pos_ % kAlign) % kAlign;
      need(pad, "the padding of " + which);
      skip(pad, "the padding of " + which);
      need(nbytes, "the data of " + which);
      t.stored_bytes = nbytes;
      void* dst = sink && sink->place ? sink->place(t.name, nbytes) : nullptr;
      if (dst) {
        t.placed = true;
        get(dst, static_cast<size_t>(nbytes), "the data of " + which);
      } else {
        t.bytes.resize(static_cast<size_t>(nbytes));
        get(t.bytes.data(), t.bytes.size(), "the data of " + which);
      }
      codes.push_back(code);
      c.tensors.push_back(std::move(t));
    }

    uint64_t stored = 0;
    if (pos_ != end_) {
      // Bytes left over: read them so that the checksum verdict covers the whole file.
      leftover_ = end_ - pos_;
      skip(leftover_, "the trailing bytes");
    }
    raw_read(&stored, 8);
    uint64_t computed = hash_.digest();
    if (stored != computed) {
      throw SnapshotError(
          fmt::format("{}: checksum mismatch: corrupt (stored {:016x}, computed {:016x}) — the file "
                      "was damaged; use an intact copy or an earlier snapshot",
                      path_, stored, computed));
    }
    if (leftover_ != 0) {
      throw SnapshotError(
          fmt::format("{}: {} unexpected bytes after the last tensor — the file is corrupt or from an "
                      "incompatible writer",
                      path_, leftover_));
    }

    // The checksum holds, so what follows are writer errors, not random damage.
    std::set<std::string> names;
    for (size_t i = 0; i < c.tensors.size(); ++i) {
      Tensor& t = c.tensors[i];
      if (t.name.empty()) {
        throw SnapshotError(fmt::format("{}: tensor #{} has an empty name — the file is corrupt", path_, i));
      }
      if (!valid_dtype(codes[i])) {
        throw SnapshotError(
            fmt::format("{}: tensor '{}' has unknown dtype code {} — the file is corrupt or from a "
                        "newer pvm",
                        path_, t.name, codes[i]));
      }
      t.dtype = static_cast<DType>(codes[i]);
      uint64_t expect = 0;
      if (!byte_count(t.shape, dtype_size(t.dtype), expect) || expect != t.stored_bytes) {
        throw SnapshotError(
            fmt::format("{}: tensor '{}' has shape {} of {} but stores {} bytes: tensor size "
                        "mismatch — the file is corrupt",
                        path_, t.name, shape_string(t.shape), dtype_name(t.dtype), t.stored_bytes));
      }
      if (!names.insert(t.name).second) {
        throw SnapshotError(fmt::format("{}: tensor '{}' appears twice — the file is corrupt", path_, t.name));
      }
    }
    try {
      c.meta = parse_json(meta_text);
    } catch (const nlohmann::json::exception& e) {
      throw SnapshotError(fmt::format("{}: invalid metadata JSON ({}) — the file is corrupt", path_, e.what()));
    }
    return c;
  }

 private:
  static constexpr size_t kBufferSize = 1 << 16;

  uint64_t remaining() const { return end_ - pos_; }

  [[noreturn]] void truncated(const std::string& what, uint64_t needed_end) const {
    throw SnapshotError(
        fmt::format("{} is truncated: {} needs {} bytes but the file has {} — it was cut short "
                    "(interrupted write or copy); use an intact copy",
                    path_, what, needed_end, size_));
  }
  // A structural impossibility found before the checksum: corruption is the likely cause.
  [[noreturn]] void corrupt_or(const std::string& what) const {
    throw SnapshotError(
        fmt::format("{}: {}: the file is corrupt — use an intact copy or an earlier snapshot", path_, what));
  }

  void need(uint64_t n, const std::string& what) const {
    if (n > remaining()) {
      // +8: the checksum that must follow the content
      uint64_t needed =
          (n > std::numeric_limits<uint64_t>::max() - pos_ - 8) ? std::numeric_limits<uint64_t>::max() : pos_ + n + 8;
      truncated(what, needed);
    }
  }

  void get(void* dst, size_t n, const std::string& what) {
    need(n, what);
    raw_read(dst, n);
    hash_.update(dst, n);
    pos_ += n;
  }
  uint32_t get_u32(const std::string& what) {
    uint32_t v = 0;
    get(&v, 4, what);
    return v;
  }
  uint64_t get_u64(const std::string& what) {
    uint64_t v = 0;
    get(&v, 8, what);
    return v;
  }
  void skip(uint64_t n, const std::string& what) {
    std::array<uint8_t, 4096> scratch{};
    need(n, what);
    while (n > 0) {
      size_t k = static_cast<size_t>(std::min<uint64_t>(n, scratch.size()));
      get(scratch.data(), k, what);
      n -= k;
    }
  }

  // Reads exactly n bytes (the caller has checked they exist), through a small buffer for the many
  // small header fields and directly for large blocks.
  void raw_read(void* dst, size_t n) {
    auto* out = static_cast<uint8_t*>(dst);
    size_t from_buf = std::min(n, buf_len_ - buf_pos_);
    std::memcpy(out, buf_.data() + buf_pos_, from_buf);
    buf_pos_ += from_buf;
    out += from_buf;
    n -= from_buf;
    if (n == 0) return;
    if (n >= kBufferSize) {
      read_fd(out, n);
      return;
    }
    buf_pos_ = 0;
    buf_len_ = read_some(buf_.data(), buf_.size(), n);
    std::memcpy(out, buf_.data(), n);
    buf_pos_ = n;
  }

  // Fills dst with at least `min` bytes (up to cap), retrying EINTR and short reads.
  size_t read_some(uint8_t* dst, size_t cap, size_t min) {
    size_t got = 0;
    while (got < min) {
      ssize_t r = ::read(fd_, dst + got, cap - got);
      if (r < 0) {
        if (errno == EINTR) continue;
        int err = errno;
        throw SnapshotError(fmt::format("cannot read snapshot {}: {} — check the disk", path_, std::strerror(err)));
      }
      if (r == 0) {
        throw SnapshotError(
            fmt::format("{} is truncated: it shrank while being read — was it being overwritten?", path_));
      }
      got += static_cast<size_t>(r);
    }
    return got;
  }
  void read_fd(uint8_t* dst, size_t n) {
    while (n > 0) {
      size_t got = read_some(dst, std::min<size_t>(n, size_t{1} << 30), std::min<size_t>(n, size_t{1} << 30));
      dst += got;
      n -= got;
    }
  }

  std::string path_;
  int fd_ = -1;
  uint64_t size_ = 0;
  uint64_t pos_ = 0;  // content bytes consumed (hashed)
  uint64_t end_ = 0;  // where the checksum starts
  uint64_t leftover_ = 0;
  HashState hash_;
  std::array<uint8_t, kBufferSize> buf_{};
  size_t buf_pos_ = 0;
  size_t buf_len_ = 0;
};

}  // namespace

size_t dtype_size(DType t) {
  switch (t) {
    case DType::kF32:
      return 4;
    case DType::kF64:
      return 8;
    case DType::kI64:
      return 8;
    case DType::kU8:
      return 1;
  }
  throw SnapshotError(fmt::format("unknown tensor dtype code {}", static_cast<int>(t)));
}

int64_t Tensor::element_count() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

namespace {
template <typename T>
const T* typed(const Tensor& t, DType want) {
  if (t.dtype != want) {
    throw SnapshotError(
        fmt::format("tensor '{}' holds {}, not {} — the snapshot was written by an incompatible "
                    "version",
                    t.name, dtype_name(t.dtype), dtype_name(want)));
  }
  return reinterpret_cast<const T*>(t.bytes.data());
}
}  // namespace

const float* Tensor::f32() const { return typed<float>(*this, DType::kF32); }
const double* Tensor::f64() const { return typed<double>(*this, DType::kF64); }
const int64_t* Tensor::i64() const { return typed<int64_t>(*this, DType::kI64); }

const Tensor& SnapshotContents::get(const std::string& name) const {
  for (const Tensor& t : tensors) {
    if (t.name == name) return t;
  }
  throw SnapshotError(
      fmt::format("snapshot {} has no tensor '{}' — it was written for another model or by an "
                  "incompatible version",
                  path, name));
}

bool SnapshotContents::has(const std::string& name) const {
  return std::any_of(tensors.begin(), tensors.end(), [&](const Tensor& t) { return t.name == name; });
}

void write_snapshot_file(const std::string& path, const nlohmann::json& meta, const std::vector<TensorView>& tensors) {
  // Everything that can be checked is checked before a file is created.
  std::string meta_text;
  try {
    meta_text = meta.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  } catch (const nlohmann::json::exception& e) {
    throw SnapshotError(
        fmt::format("cannot write snapshot {}: the metadata cannot be serialised ({}) — a string in "
                    "it is not valid UTF-8",
                    path, e.what()));
  }
  if (tensors.size() > std::numeric_limits<uint32_t>::max()) {
    throw SnapshotError(
        fmt::format("cannot write snapshot {}: {} tensors is more than the format holds", path, tensors.size()));
  }
  std::vector<uint64_t> sizes;
  sizes.reserve(tensors.size());
  std::set<std::string> names;
  for (const TensorView& t : tensors) {
    if (t.name.empty() || t.name.size() > std::numeric_limits<uint32_t>::max()) {
      throw SnapshotError(fmt::format("cannot write snapshot {}: a tensor has an empty or oversized name", path));
    }
    if (!names.insert(t.name).second) {
      throw SnapshotError(fmt::format("cannot write snapshot {}: tensor name '{}' is used twice", path, t.name));
    }
    if (!valid_dtype(static_cast<uint8_t>(t.dtype))) {
      throw SnapshotError(fmt::format("cannot write snapshot {}: tensor '{}' has unknown dtype code {}", path, t.name,
                                      static_cast<int>(t.dtype)));
    }
    if (t.shape.size() > kMaxNdim) {
      throw SnapshotError(fmt::format("cannot write snapshot {}: tensor '{}' has {} dimensions (at most {})", path,
                                      t.name, t.shape.size(), kMaxNdim));
    }
    uint64_t n = 0;
    if (!byte_count(t.shape, dtype_size(t.dtype), n)) {
      throw SnapshotError(fmt::format("cannot write snapshot {}: tensor '{}' has an invalid shape {}", path, t.name,
                                      shape_string(t.shape)));
    }
    if (n > 0 && t.data == nullptr) {
      throw SnapshotError(fmt::format("cannot write snapshot {}: tensor '{}' has no data", path, t.name));
    }
    sizes.push_back(n);
  }

  fs::path p(path);
  if (p.filename().empty()) {
    throw SnapshotError(
        fmt::format("cannot write snapshot {}: the path names a folder, not a file — add a file name", path));
  }
  std::string dir = p.parent_path().empty() ? std::string(".") : p.parent_path().string();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw SnapshotError(
        fmt::format("cannot write snapshot {}: folder {} does not exist — create it or choose another "
                    "--out",
                    path, dir));
  }
  if (fs::is_directory(path, ec)) {
    throw SnapshotError(fmt::format("cannot write snapshot {}: it is a folder — choose a file name for --out", path));
  }

  SnapshotWriter w(path, path + ".tmp." + std::to_string(::getpid()));
  w.create(dir);
  w.put(kMagic.data(), kMagic.size());
  w.put_u32(kSnapshotFormatVersion);
  w.put_u64(meta_text.size());
  w.put(meta_text.data(), meta_text.size());
  w.put_u32(static_cast<uint32_t>(tensors.size()));
  for (size_t i = 0; i < tensors.size(); ++i) {
    const TensorView& t = tensors[i];
    w.put_u32(static_cast<uint32_t>(t.name.size()));
    w.put(t.name.data(), t.name.size());
    w.put_u8(static_cast<uint8_t>(t.dtype));
    w.put_u32(static_cast<uint32_t>(t.shape.size()));
    for (int64_t d : t.shape) w.put_i64(d);
    w.put_u64(sizes[i]);
    w.pad_to_alignment();
    if (sizes[i] > 0) w.put(t.data, sizes[i]);
  }
  w.finish(dir);
}

SnapshotContents read_snapshot_file(const std::string& path) {
  SnapshotReader r(path);
  return r.read();
}

SnapshotContents read_snapshot_file(const std::string& path, const TensorSink& sink) {
  SnapshotReader r(path);
  return r.read(&sink);
}

bool looks_like_snapshot(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // a FIFO must not block (SnapshotReader)
  if (fd < 0) return false;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return false;
  }
  std::array<uint8_t, 8> head{};
  size_t got = 0;
  while (got < head.size()) {
    ssize_t r = ::read(fd, head.data() + got, head.size() - got);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    got += static_cast<size_t>(r);
  }
  ::close(fd);
  return got == head.size() && head == kMagic;
}

}  // namespace pvm
