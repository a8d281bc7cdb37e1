// The snapshot container format (docs/snapshot-format.md): magic, format version, JSON metadata, named
// typed tensors, checksum. Written atomically; read with full validation. Knows nothing of networks.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace pvm {

enum class DType : uint8_t { kF32 = 1, kF64 = 2, kI64 = 3, kU8 = 4 };
size_t dtype_size(DType t);

// A tensor to write: points at caller-owned memory (no copy is made).
struct TensorView {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  const void* data = nullptr;  // prod(shape) * dtype_size(dtype) bytes
};

// A tensor read back (owns its bytes, 64-byte aligned not guaranteed).
struct Tensor {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;  // empty when the data was placed in caller memory (TensorSink)
  uint64_t stored_bytes = 0;
  bool placed = false;
  int64_t element_count() const;
  const float* f32() const;  // requires dtype == kF32
  const double* f64() const;
  const int64_t* i64() const;
};

struct SnapshotContents {
  uint32_t format_version = 0;
  nlohmann::json meta;
  std::vector<Tensor> tensors;
  // Throws SnapshotError naming the file and the tensor when absent.
  const Tensor& get(const std::string& name) const;
  bool has(const std::string& name) const;
  std::string path;
};

constexpr uint32_t kSnapshotFormatVersion = 1;

// Writes atomically: a temporary file beside `path`, fsync, rename, fsync of the folder. On any
// failure (unwritable folder, disk full, ...) removes the temporary file, leaves any previous file
// under `path` untouched, and throws SnapshotError naming the path, the cause (strerror) and the fix.
void write_snapshot_file(const std::string& path, const nlohmann::json& meta,
                         const std::vector<TensorView>& tensors);

// Reads and validates: magic, version (<= kSnapshotFormatVersion), sizes, checksum. Throws
// SnapshotError ("not a pvm snapshot", "truncated", "checksum mismatch: corrupt", "format version N is
// newer than this pvm reads", ...) naming the file. Never crashes or over-allocates on hostile input.
SnapshotContents read_snapshot_file(const std::string& path);

// Lets a reader put tensor data straight into its own memory (no second copy of a large model):
// on_meta sees the metadata before any tensor is read (unverified: the checksum comes last, and a
// metadata that does not parse is not passed); place returns where a tensor's nbytes go, or nullptr
// to keep them in Tensor::bytes. Placed memory holds unverified bytes if the read then throws.
struct TensorSink {
  std::function<void(const nlohmann::json& meta)> on_meta;
  std::function<void*(const std::string& name, uint64_t nbytes)> place;
};
SnapshotContents read_snapshot_file(const std::string& path, const TensorSink& sink);

// True if the file starts with the snapshot magic (cheap; used to tell a snapshot from a JSON spec).
bool looks_like_snapshot(const std::string& path);

}  // namespace pvm
