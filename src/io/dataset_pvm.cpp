// Writing pvm's own sequence format (docs/datasets.md): frames/%06d.png, boxes.csv, sequence.json.
// The sequence is written into "<dir>.tmp" and renamed into place, so a crash never leaves half a
// sequence under the real name (and the dataset scan skips *.tmp folders).
#include <fmt/format.h>

#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <system_error>
#include <vector>

#include "pvm/dataset.h"
#include "pvm/errors.h"

namespace fs = std::filesystem;

namespace pvm {
namespace {

// Now, or SOURCE_DATE_EPOCH when set (the reproducible-builds convention: a dataset written twice from
// one seed is then the same bytes).
std::string utc_now() {
  std::time_t t = std::time(nullptr);
  if (const char* e = std::getenv("SOURCE_DATE_EPOCH")) {
    char* end = nullptr;
    const long long v = std::strtoll(e, &end, 10);
    if (end != e && *end == '\0' && v >= 0) t = static_cast<std::time_t>(v);
  }
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) {
    throw DataError(fmt::format("{}: cannot be written — check free disk space and permissions", file.string()));
  }
}

void validate(const std::string& dir, const std::vector<cv::Mat>& frames, const std::vector<MaybeBox>& boxes) {
  if (frames.empty()) {
    throw DataError(fmt::format("write_pvm_sequence({}): no frames given — a sequence needs at least one frame", dir));
  }
  if (!boxes.empty() && boxes.size() != frames.size()) {
    throw DataError(
        fmt::format("write_pvm_sequence({}): {} boxes for {} frames — give one box (or std::nullopt for "
                    "an absent target) per frame, or no boxes for an unlabeled sequence",
                    dir, boxes.size(), frames.size()));
  }
  const cv::Size size = frames.front().size();
  for (size_t i = 0; i < frames.size(); ++i) {
    const cv::Mat& f = frames[i];
    if (f.empty() || f.depth() != CV_8U || (f.channels() != 1 && f.channels() != 3)) {
      throw DataError(
          fmt::format("write_pvm_sequence({}): frame {} is {} — frames must be non-empty 8-bit BGR or grey "
                      "images",
                      dir, i, f.empty() ? "empty" : "not 8-bit with 1 or 3 channels"));
    }
    if (f.size() != size) {
      throw DataError(
          fmt::format("write_pvm_sequence({}): frame {} is {}x{} but frame 0 is {}x{} — all frames of a "
                      "sequence must have one size",
                      dir, i, f.cols, f.rows, size.width, size.height));
    }
  }
  for (size_t i = 0; i < boxes.size(); ++i) {
    if (boxes[i] && (boxes[i]->w <= 0 || boxes[i]->h <= 0)) {
      throw DataError(
          fmt::format("write_pvm_sequence({}): box {} of frame {} has no area — use std::nullopt for an "
                      "absent target",
                      dir, fmt::format("{},{},{},{}", boxes[i]->x, boxes[i]->y, boxes[i]->w, boxes[i]->h), i));
    }
  }
}

}  // namespace

void write_pvm_sequence(const std::string& dir, const std::string& name, const std::vector<cv::Mat>& frames,
                        const std::vector<MaybeBox>& boxes) {
  validate(dir, frames, boxes);
  fs::path target = fs::path(dir).lexically_normal();
  if (!target.has_filename() && target.has_parent_path()) target = target.parent_path();
  std::error_code ec;
  if (fs::exists(target, ec)) {
    bool replaceable =
        fs::is_directory(target, ec) && (fs::exists(target / "sequence.json", ec) || fs::is_empty(target, ec));
    if (!replaceable) {
      throw DataError(fmt::format("{}: exists and is not a pvm sequence — choose another folder or remove it first",
                                  target.string()));
    }
  }
  const fs::path tmp = target.string() + ".tmp";
  const fs::path old = target.string() + ".old";
  try {
    fs::remove_all(tmp);
    fs::create_directories(tmp / "frames");
    for (size_t i = 0; i < frames.size(); ++i) {
      fs::path f = tmp / "frames" / fmt::format("{:06d}.png", i);
      // Encoded in memory and written by us, so that a short write (a full disk, a file size limit) is
      // an error: imwrite reported success for PNGs cut off part way.
      bool ok = false;
      try {
        std::vector<uchar> png;
        if (cv::imencode(".png", frames[i], png)) {
          std::ofstream out(f, std::ios::binary | std::ios::trunc);
          out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
          out.close();
          ok = static_cast<bool>(out);
        }
      } catch (const cv::Exception&) {
        ok = false;
      }
      if (!ok) {
        throw DataError(fmt::format("{}: cannot be written — check free disk space and permissions", f.string()));
      }
    }
    if (!boxes.empty()) {
      std::string csv = "frame,x,y,w,h\n";
      for (size_t i = 0; i < boxes.size(); ++i) {
        const MaybeBox& b = boxes[i];
        csv += b ? fmt::format("{},{},{},{},{}\n", i, b->x, b->y, b->w, b->h) : fmt::format("{},,,,\n", i);
      }
      write_text(tmp / "boxes.csv", csv);
    }
    nlohmann::json j = {{"format", "pvm-sequence"},
                        {"version", 1},
                        {"name", name},
                        {"frames", frames.size()},
                        {"width", frames.front().cols},
                        {"height", frames.front().rows},
                        {"labeled", !boxes.empty()},
                        {"created", utc_now()},
                        {"created_by", std::string("pvm ") + PVM_VERSION}};
    write_text(tmp / "sequence.json", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
    // Swap in: the old sequence (if any) moves aside first, so some complete version always exists.
    fs::remove_all(old);
    if (fs::exists(target)) fs::rename(target, old);
    fs::rename(tmp, target);
    fs::remove_all(old);
  } catch (const fs::filesystem_error& e) {
    fs::remove_all(tmp, ec);
    throw DataError(fmt::format("{}: cannot write the sequence ({}) — check free disk space and permissions",
                                target.string(), e.what()));
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

}  // namespace pvm
