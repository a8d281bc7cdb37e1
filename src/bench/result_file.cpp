// Per-sequence result files: a tracker's output box (or "absent") and track() time per frame, as plain
// text any tool can write or score.
#include <fmt/format.h>
#include <xxhash.h>

#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "pvm/errors.h"
#include "pvm/scoring.h"

namespace pvm {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> parts;
  size_t start = 0;
  for (;;) {
    const size_t p = s.find(sep, start);
    parts.push_back(trim(s.substr(start, p == std::string_view::npos ? std::string_view::npos : p - start)));
    if (p == std::string_view::npos) return parts;
    start = p + 1;
  }
}

template <typename T>
bool parse_number(std::string_view s, T& v) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

constexpr const char* kFormatHint =
    "expected 'x,y,w,h,seconds' (integers, w and h >= 0, seconds >= 0) or 'absent,seconds'";

}  // namespace

std::string sanitize_file_name(const std::string& name) {
  std::string s = name;
  for (char& c : s) {
    const unsigned char u = static_cast<unsigned char>(c);
    const bool ok = u >= 0x80 || std::isalnum(u) || c == '.' || c == '_' || c == '-';
    if (!ok) c = '_';
  }
  if (s.empty() || s == "." || s == "..") s = "_" + s;
  constexpr size_t kKeep = 100, kMax = 120;
  if (s.size() > kMax) {
    size_t cut = kKeep;
    while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;  // not inside a character
    s = s.substr(0, cut) + fmt::format("-{:08x}", static_cast<uint32_t>(XXH3_64bits(name.data(), name.size())));
  }
  return s;
}

namespace {
// A name on one header line: control characters (a newline in a folder name) shown as \xNN.
std::string header_safe(const std::string& s) {
  std::string out;
  for (unsigned char c : s) out += c < 32 || c == 127 ? fmt::format("\\x{:02x}", c) : std::string(1, static_cast<char>(c));
  return out;
}
}  // namespace

void write_sequence_result(const std::string& path, const SequenceRun& run) {
  std::ofstream f(path);
  if (!f) throw UsageError("cannot write the result file '" + path + "'; check that its folder exists and is writable");
  f << "# pvm sequence result: one line per frame, x,y,w,h,seconds or absent,seconds\n";
  f << "# tracker: " << header_safe(run.tracker) << "\n";
  f << "# sequence: " << header_safe(run.sequence) << "\n";
  f << "# size: " << run.width << "x" << run.height << "\n";
  f << "# first_frame: " << run.first_frame << "\n";
  for (const FrameResult& r : run.frames) {
    if (r.out) {
      f << fmt::format("{},{},{},{},{}\n", r.out->x, r.out->y, r.out->w, r.out->h, r.seconds);
    } else {
      f << fmt::format("absent,{}\n", r.seconds);
    }
  }
  f.flush();
  if (!f) throw UsageError("writing the result file '" + path + "' failed (disk full?)");
}

SequenceRun read_sequence_result(const std::string& path, const std::string& tracker, const std::string& sequence) {
  std::ifstream f(path);
  if (!f) throw DataError("cannot read the result file '" + path + "'; check the path (run the tracker first)");
  SequenceRun run;
  run.tracker = tracker;
  run.sequence = sequence;
  std::string line;
  int line_no = 0;
  int blank_line = 0;  // a blank line is only allowed after the last frame
  auto fail = [&](int at, const std::string& what) { throw DataError(path + ":" + std::to_string(at) + ": " + what); };
  while (std::getline(f, line)) {
    ++line_no;
    const std::string_view s = trim(line);
    if (s.empty()) {
      if (blank_line == 0) blank_line = line_no;
      continue;
    }
    if (blank_line != 0) fail(blank_line, "blank line between frames; remove it (one line per frame)");
    if (s.front() == '#') {
      const std::string_view body = trim(s.substr(1));
      const size_t colon = body.find(':');
      if (colon == std::string_view::npos) continue;
      const std::string_view key = trim(body.substr(0, colon));
      const std::string_view value = trim(body.substr(colon + 1));
      if (key == "size") {
        const size_t x = value.find('x');
        int w = 0, h = 0;
        if (x == std::string_view::npos || !parse_number(value.substr(0, x), w) ||
            !parse_number(value.substr(x + 1), h) || w < 0 || h < 0) {
          fail(line_no, "bad size '" + std::string(value) + "'; write '# size: WIDTHxHEIGHT', e.g. '# size: 96x96'");
        }
        run.width = w;
        run.height = h;
      } else if (key == "first_frame") {
        int ff = 0;
        if (!parse_number(value, ff) || ff < 0) {
          fail(line_no, "bad first_frame '" + std::string(value) + "'; write a frame index >= 0");
        }
        run.first_frame = ff;
      }
      continue;
    }
    const std::vector<std::string_view> parts = split(s, ',');
    FrameResult r;
    if (parts.size() == 2 && parts[0] == "absent") {
      r.out = std::nullopt;
    } else if (parts.size() == 5) {
      Box b;
      if (!parse_number(parts[0], b.x) || !parse_number(parts[1], b.y) || !parse_number(parts[2], b.w) ||
          !parse_number(parts[3], b.h)) {
        fail(line_no, "bad box in '" + std::string(s) + "'; " + kFormatHint);
      }
      if (b.w < 0 || b.h < 0) fail(line_no, "negative box size in '" + std::string(s) + "'; write 'absent,seconds'");
      r.out = b;
    } else {
      fail(line_no, "cannot parse '" + std::string(s) + "'; " + kFormatHint);
    }
    if (!parse_number(parts.back(), r.seconds) || !std::isfinite(r.seconds) || r.seconds < 0) {
      fail(line_no, "bad seconds '" + std::string(parts.back()) + "'; " + kFormatHint);
    }
    run.frames.push_back(r);
  }
  if (f.bad()) throw DataError("reading the result file '" + path + "' failed");
  return run;
}

}  // namespace pvm
