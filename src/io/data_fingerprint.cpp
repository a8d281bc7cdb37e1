// Data fingerprints for resumed training runs (see data_fingerprint.h).
#include "pvm/data_fingerprint.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <system_error>

#include <fmt/format.h>

namespace fs = std::filesystem;

namespace pvm {

namespace {

constexpr size_t kEdgeBytes = 64 * 1024;

std::string hex(uint64_t v) { return fmt::format("{:016x}", v); }

// Files a frame source, a video or a labeled dataset may read; what else sits in a data folder (notes,
// results of other runs) does not change the frames.
bool is_data_file(const fs::path& p) {
  static const char* const kExt[] = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm",
                                     ".avi", ".mp4", ".mpg", ".mpeg", ".mov", ".mkv", ".m4v", ".webm",
                                     ".wmv", ".flv", ".ogv", ".mts", ".m2t", ".3gp", ".zip", ".txt",
                                     ".csv", ".json"};
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return std::any_of(std::begin(kExt), std::end(kExt), [&](const char* x) { return e == x; });
}

// Size and a hash of the first and last 64 KiB (the whole file when it is shorter than 128 KiB).
nlohmann::json file_entry(const std::string& path) {
  nlohmann::json j = {{"kind", "file"}};
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  struct stat st {};
  if (fd < 0 || ::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    if (fd >= 0) ::close(fd);
    j["kind"] = "unreadable";
    return j;
  }
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  XXH3_state_t* h = XXH3_createState();
  XXH3_64bits_reset(h);
  std::vector<char> buf(kEdgeBytes);
  auto hash_range = [&](off_t from, size_t n) {
    size_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd, buf.data(), std::min(buf.size(), n - done), from + static_cast<off_t>(done));
      if (r <= 0) break;
      XXH3_64bits_update(h, buf.data(), static_cast<size_t>(r));
      done += static_cast<size_t>(r);
    }
  };
  if (size <= 2 * kEdgeBytes) {
    hash_range(0, size);
  } else {
    hash_range(0, kEdgeBytes);
    hash_range(static_cast<off_t>(size - kEdgeBytes), kEdgeBytes);
  }
  const uint64_t v = XXH3_64bits_digest(h);
  XXH3_freeState(h);
  ::close(fd);
  j["bytes"] = size;
  j["hash"] = hex(v);
  return j;
}

bool under(const fs::path& p, const fs::path& dir) {
  if (dir.empty()) return false;
  auto d = dir.begin(), q = p.begin();
  for (; d != dir.end(); ++d, ++q) {
    if (q == p.end() || *d != *q) return false;
  }
  return true;
}

// Number, total size and a hash of the relative names and sizes of a folder's data files.
// A hash of a whole file ("unreadable" when it cannot be read): label files are small, and an edit in
// the middle of a long one (two lines swapped) must be seen.
std::string whole_file_hash(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return "unreadable";
  XXH3_state_t* h = XXH3_createState();
  XXH3_64bits_reset(h);
  std::vector<char> buf(kEdgeBytes);
  bool ok = true;
  for (;;) {
    const ssize_t r = ::read(fd, buf.data(), buf.size());
    if (r < 0) ok = false;
    if (r <= 0) break;
    XXH3_64bits_update(h, buf.data(), static_cast<size_t>(r));
  }
  const uint64_t v = XXH3_64bits_digest(h);
  XXH3_freeState(h);
  ::close(fd);
  return ok ? hex(v) : "unreadable";
}

bool is_label_file(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e == ".txt" || e == ".csv" || e == ".json";
}

nlohmann::json folder_entry(const fs::path& dir, const fs::path& exclude, int rules) {
  std::vector<std::pair<std::string, uint64_t>> files;
  std::vector<std::string> label_paths;  // parallel to files: the path of a label file, else empty
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(dir, ec);
  // The run's output folder inside the data folder is left out (other runs' results there do not
  // change the frames); when the data is inside the output folder (--out . or the data folder itself)
  // only the run's own files are, which the name rule below covers.
  const bool skip_exclude = exclude.empty() || under(base, exclude);
  fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    const fs::directory_entry& e = *it;
    std::error_code fe;
    if (e.is_directory(fe) && e.path().filename().string()[0] == '.') {
      it.disable_recursion_pending();  // hidden folders (staging folders of pvm's own outputs)
      continue;
    }
    if (!e.is_regular_file(fe) || !is_data_file(e.path())) continue;
    // Logs and stage records of training runs, and hidden files (staging folders, "._" files), are not
    // data.
    const std::string name = e.path().filename().string();
    if (name == "train_log.csv" || name == "stage.json" || name[0] == '.') continue;
    const fs::path canon = fs::weakly_canonical(e.path(), fe);
    if (!skip_exclude && under(canon, exclude)) continue;
    const uint64_t size = e.file_size(fe);
    files.emplace_back(fs::relative(canon, base, fe).generic_string(), fe ? 0 : size);
    label_paths.push_back(rules >= 3 && is_label_file(e.path()) ? e.path().string() : std::string());
  }
  std::vector<size_t> order(files.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return files[a] < files[b]; });
  XXH3_state_t* h = XXH3_createState();
  XXH3_64bits_reset(h);
  uint64_t total = 0;
  for (size_t i : order) {
    const auto& [name, size] = files[i];
    XXH3_64bits_update(h, name.data(), name.size() + 1);  // with the terminating 0: names cannot run together
    XXH3_64bits_update(h, &size, sizeof size);
    if (!label_paths[i].empty()) {
      // Rules 3 hashed a label file's first and last 64 KiB, rules 4 all of it.
      const std::string content = rules >= 4 ? whole_file_hash(label_paths[i])
                                             : file_entry(label_paths[i]).value("hash", std::string("unreadable"));
      XXH3_64bits_update(h, content.data(), content.size() + 1);
    }
    total += size;
  }
  const uint64_t v = XXH3_64bits_digest(h);
  XXH3_freeState(h);
  return {{"kind", "folder"}, {"files", files.size()}, {"bytes", total}, {"hash", hex(v)}};
}

std::string size_text(uint64_t b) {
  if (b >= 10ull << 20) return fmt::format("{} MB", b >> 20);
  if (b >= 10ull << 10) return fmt::format("{} KB", b >> 10);
  return fmt::format("{} bytes", b);
}

}  // namespace

nlohmann::json data_fingerprint(const std::vector<std::string>& paths, int64_t frames_per_cycle,
                                const std::string& exclude_dir, int rules) {
  std::error_code ec;
  const fs::path exclude = exclude_dir.empty() ? fs::path() : fs::weakly_canonical(exclude_dir, ec);
  nlohmann::json entries = nlohmann::json::array();
  for (const std::string& p : paths) {
    if (p.rfind("camera:", 0) == 0) {
      entries.push_back({{"kind", "camera"}});
      continue;
    }
    std::error_code e;
    if (fs::is_directory(p, e)) {
      entries.push_back(folder_entry(p, exclude, rules));
    } else {
      entries.push_back(file_entry(p));
    }
  }
  // "rules" 2 (18 December 2026): which files of a folder count changed (a training log never, an
  // output folder holding the data no longer hides it). 3 (the same day): a folder's label files count
  // by their content too (first and last 64 KiB); 4 (the same day): by all of it.
  return {{"frames_per_cycle", frames_per_cycle}, {"entries", entries}, {"rules", rules}};
}

nlohmann::json data_fingerprint_as(const nlohmann::json& before, const std::vector<std::string>& paths,
                                   int64_t frames_per_cycle, const std::string& exclude_dir) {
  const int r = before.is_object() ? before.value("rules", 1) : 4;
  return data_fingerprint(paths, frames_per_cycle, exclude_dir, r == 2 || r == 3 ? r : 4);
}

std::string data_fingerprint_change(const nlohmann::json& before, const nlohmann::json& now,
                                    const std::vector<std::string>& paths) {
  if (before == now) return "";
  const nlohmann::json& a = before["entries"];
  const nlohmann::json& b = now["entries"];
  // Folders counted by other rules (snapshots of an older pvm) cannot be compared: they are not checked.
  const bool same_rules = before.value("rules", 1) == now.value("rules", 1);
  for (size_t i = 0; i < a.size() && i < b.size() && i < paths.size(); ++i) {
    if (a[i] == b[i]) continue;
    if (!same_rules && a[i].value("kind", "") == "folder" && b[i].value("kind", "") == "folder") continue;
    const std::string name = "'" + paths[i] + "'";
    const std::string ka = a[i].value("kind", ""), kb = b[i].value("kind", "");
    if (ka != kb) {
      if (kb == "unreadable") return name + " cannot be read now";
      return fmt::format("{} is a {} now, a {} when the snapshot was written", name, kb, ka);
    }
    if (ka == "folder" && a[i].value("files", 0) != b[i].value("files", 0))
      return fmt::format("{} holds {} frame, video and label files now, {} when the snapshot was written", name,
                         b[i].value("files", 0), a[i].value("files", 0));
    if (a[i].value("bytes", uint64_t{0}) != b[i].value("bytes", uint64_t{0})) {
      const uint64_t nb = b[i].value("bytes", uint64_t{0}), ob = a[i].value("bytes", uint64_t{0});
      // Sizes that round alike are given in bytes ("1402 KB now, 1402 KB when" said nothing).
      const bool alike = size_text(nb) == size_text(ob);
      return fmt::format("{} is {} now, {} when the snapshot was written", name,
                         alike ? fmt::format("{} bytes", nb) : size_text(nb),
                         alike ? fmt::format("{} bytes", ob) : size_text(ob));
    }
    return ka == "folder" ? name + ": files were renamed or replaced, or labels edited, since the snapshot was written"
                          : name + ": its content differs from when the snapshot was written";
  }
  const int64_t fa = before.value("frames_per_cycle", int64_t{0}), fb = now.value("frames_per_cycle", int64_t{0});
  if (fa != fb)
    return fmt::format("the data yields {} frames a cycle now, {} when the snapshot was written", fb, fa);
  if (!same_rules) return "";
  return "the data differs from when the snapshot was written";
}

bool is_data_fingerprint(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("entries") || !j["entries"].is_array()) return false;
  if (!j.contains("frames_per_cycle") || !j["frames_per_cycle"].is_number_integer()) return false;
  for (const auto& e : j["entries"]) {
    if (!e.is_object() || !e.contains("kind") || !e["kind"].is_string()) return false;
    for (const char* k : {"bytes", "files"})
      if (e.contains(k) && !e[k].is_number_unsigned()) return false;
    if (e.contains("hash") && !e["hash"].is_string()) return false;
  }
  return true;
}

}  // namespace pvm
