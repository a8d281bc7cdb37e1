// Label-file parsers of the dataset formats (OTB, VOT, TLD, the reference's zip export, CSV). Each
// parser converts boxes to pvm's convention (0-based, x,y,w,h, nullopt = absent) and records every
// unusable line with its number instead of stopping, so that `pvm data check` can list them all.
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "io/dataset_internal.h"
#include "pvm/errors.h"

namespace pvm::dataset_detail {
namespace {

std::string trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool is_nan_token(const std::string& t) { return lower(t) == "nan"; }

// A line as it is quoted in a message: control bytes (a NUL would end the message) as \xNN, and at most
// 200 characters.
std::string quoted(const std::string& line) {
  std::string out;
  for (unsigned char ch : line.substr(0, 200)) {
    if (ch < 0x20 && ch != '\t') out += fmt::format("\\x{:02x}", static_cast<unsigned>(ch));
    else out += static_cast<char>(ch);
  }
  return line.size() > 200 ? out + "..." : out;
}

// A number written in decimal (locale-independent); NaN tokens are handled by the callers. A coordinate
// beyond ten million pixels is no coordinate (and would not fit the int of a box).
constexpr double kMaxCoordinate = 1e7;

bool parse_number(const std::string& t, double& v) {
  if (t.empty()) return false;
  const char* b = t.data();
  const char* e = t.data() + t.size();
  if (*b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, v);
  return ec == std::errc() && p == e && std::isfinite(v) && std::fabs(v) <= kMaxCoordinate;
}

bool parse_int(const std::string& t, int& v) {
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return ec == std::errc() && p == t.data() + t.size() && !t.empty();
}

// The lines of a file without their line ends ("\n" or "\r\n"); a final line end does not start a line.
std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t nl = text.find('\n', start);
    size_t end = nl == std::string::npos ? text.size() : nl;
    std::string line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(std::move(line));
    if (nl == std::string::npos) break;
    start = nl + 1;
  }
  return lines;
}

// Fields of a dataset label line: comma separated when it has a comma (empty fields kept, so that
// "1,,2,3" is not read as three numbers), otherwise separated by runs of tabs / spaces.
std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> out;
  if (line.find(',') != std::string::npos) {
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, ',')) out.push_back(trim(f));
    // getline drops the empty field after a final comma, so "1,2,3,4," reads as 4 fields (seen in
    // some OTB exports); "1,2,3," still has an empty 4th field and does not parse.
  } else {
    std::stringstream ss(line);
    std::string f;
    while (ss >> f) out.push_back(f);
  }
  return out;
}

// Result of reading the numbers of one line: all NaN (absent), all numbers, or neither.
enum class Numbers { kValues, kAllNan, kBad };

Numbers read_numbers(const std::vector<std::string>& fields, size_t n, std::vector<double>& v) {
  v.assign(n, 0.0);
  size_t nans = 0;
  for (size_t i = 0; i < n; ++i) {
    if (is_nan_token(fields[i])) {
      ++nans;
    } else if (!parse_number(fields[i], v[i])) {
      return Numbers::kBad;
    }
  }
  if (nans == n) return Numbers::kAllNan;
  return nans == 0 ? Numbers::kValues : Numbers::kBad;
}

int round_px(double v) { return static_cast<int>(std::lround(v)); }

const char* absent_hint(LabelFormat f) {
  switch (f) {
    case LabelFormat::kZip:
      return "'-1, -1, -1, -1'";
    case LabelFormat::kCsv:
      return "empty fields (e.g. '12,,,,' or ',,,')";
    default:
      return "'NaN,NaN,NaN,NaN'";
  }
}

const char* expected_text(LabelFormat f) {
  switch (f) {
    case LabelFormat::kOtb:
      return "4 numbers x,y,w,h (1-based, comma, tab or space separated)";
    case LabelFormat::kVot:
      return "8 numbers x1,y1,...,x4,y4 (a polygon; any even count from 6 is a polygon of half that many corners) or 4 "
             "numbers x,y,w,h, or NaN for an absent target";
    case LabelFormat::kTld:
      return "x1,y1,x2,y2 (an optional 5th number, a confidence, is ignored) or NaN,NaN,NaN,NaN";
    case LabelFormat::kZip:
      return "'x, y, w, h' or '-1, -1, -1, -1'";
    case LabelFormat::kCsv:
      return "frame,x,y,w,h or x,y,w,h (empty fields or 'absent' when the target is absent)";
  }
  return "";
}

// One line of a line-per-frame format into a box; false when it does not parse.
bool parse_line_box(LabelFormat format, const std::vector<std::string>& f, MaybeBox& box) {
  std::vector<double> v;
  switch (format) {
    case LabelFormat::kOtb: {
      if (f.size() != 4) return false;
      Numbers r = read_numbers(f, 4, v);
      if (r == Numbers::kBad) return false;
      if (r == Numbers::kAllNan) {
        box.reset();
      } else {
        // OTB counts pixels from 1 (MATLAB): the top-left pixel is (1,1).
        box = Box{round_px(v[0]) - 1, round_px(v[1]) - 1, round_px(v[2]), round_px(v[3])};
      }
      return true;
    }
    case LabelFormat::kVot: {
      if (f.size() != 4 && (f.size() < 6 || f.size() % 2 != 0)) return false;
      Numbers r = read_numbers(f, f.size(), v);
      if (r == Numbers::kBad) return false;
      if (r == Numbers::kAllNan) {
        box.reset();
        return true;
      }
      double x0, y0, x1, y1;
      if (f.size() == 4) {
        x0 = v[0], y0 = v[1], x1 = v[0] + v[2], y1 = v[1] + v[3];
      } else {
        // The axis-aligned box covering the (rotated) polygon: floor of the minimum, ceil of the maximum.
        x0 = y0 = std::numeric_limits<double>::infinity();
        x1 = y1 = -std::numeric_limits<double>::infinity();
        for (size_t i = 0; i < v.size(); i += 2) {
          x0 = std::min(x0, v[i]), x1 = std::max(x1, v[i]);
          y0 = std::min(y0, v[i + 1]), y1 = std::max(y1, v[i + 1]);
        }
      }
      int bx = static_cast<int>(std::floor(x0)), by = static_cast<int>(std::floor(y0));
      box = Box{bx, by, static_cast<int>(std::ceil(x1)) - bx, static_cast<int>(std::ceil(y1)) - by};
      return true;
    }
    case LabelFormat::kTld: {
      if (f.size() != 4 && f.size() != 5) return false;
      if (f.size() == 5) {
        double conf;
        if (!parse_number(f[4], conf) && !is_nan_token(f[4])) return false;
      }
      Numbers r = read_numbers(f, 4, v);
      if (r == Numbers::kBad) return false;
      if (r == Numbers::kAllNan) {
        box.reset();
      } else {
        int x = round_px(v[0]), y = round_px(v[1]);
        box = Box{x, y, round_px(v[2]) - x, round_px(v[3]) - y};
      }
      return true;
    }
    case LabelFormat::kZip: {
      if (f.size() != 4) return false;
      if (read_numbers(f, 4, v) != Numbers::kValues) return false;
      Box b{round_px(v[0]), round_px(v[1]), round_px(v[2]), round_px(v[3])};
      // The reference writes -1,-1,-1,-1 for an absent target and treats any negative size as empty.
      if (b.w < 0 || b.h < 0) {
        box.reset();
      } else {
        box = b;
      }
      return true;
    }
    case LabelFormat::kCsv:
      break;
  }
  return false;
}

bool is_absent_word(const std::string& t) {
  std::string l = lower(t);
  return l == "absent" || l == "nan" || l == "none" || l == "-";
}

// x,y,w,h fields of a CSV row (after the frame column, if any).
bool parse_csv_box(const std::vector<std::string>& f, size_t first, MaybeBox& box) {
  size_t n = f.size() - first;
  bool all_empty = true;
  for (size_t i = first; i < f.size(); ++i) all_empty = all_empty && f[i].empty();
  if (n == 0 || (all_empty && n <= 4)) {
    box.reset();
    return true;
  }
  if (n == 1 ||
      (n == 4 && std::all_of(f.begin() + first, f.end(), [](const std::string& t) { return is_nan_token(t); }))) {
    if (!is_absent_word(f[first])) return false;
    box.reset();
    return true;
  }
  if (n != 4) return false;
  std::vector<double> v(4);
  for (size_t i = 0; i < 4; ++i) {
    if (!parse_number(f[first + i], v[i])) return false;
  }
  box = Box{round_px(v[0]), round_px(v[1]), round_px(v[2]), round_px(v[3])};
  return true;
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string f;
  std::stringstream ss(line);
  while (std::getline(ss, f, ',')) out.push_back(trim(f));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

bool looks_like_header(const std::vector<std::string>& f) {
  double v;
  return !f.empty() && !f[0].empty() && !parse_number(f[0], v) && !is_absent_word(f[0]);
}

// CSV labels: an optional header on the first line ("frame,x,y,w,h" or "x,y,w,h"), then either
// frame-indexed rows (5 fields, or 2 as in "7,absent") or one x,y,w,h row a frame in frame order.
void parse_csv(const std::vector<std::string>& lines, ParsedLabels& out) {
  int start = 0;
  bool mode_known = false;
  if (out.label_lines > 0) {
    std::vector<std::string> f = split_csv(trim(lines[0]));
    if (looks_like_header(f)) {
      start = 1;
      mode_known = true;
      std::string first = lower(f[0]);
      out.frame_indexed = first == "frame";
      bool known = (out.frame_indexed && f.size() == 5) || (first == "x" && f.size() == 4);
      if (!known) {
        out.problems.push_back(
            {1, fmt::format("header '{}' not understood — write 'frame,x,y,w,h' (or 'x,y,w,h' for one line a "
                            "frame in frame order)",
                            quoted(trim(lines[0])))});
      }
    }
  }
  std::map<int, int> seen;  // frame -> line
  for (int i = start; i < out.label_lines; ++i) {
    const int line_no = i + 1;
    const std::string text = trim(lines[i]);
    if (text.empty()) {
      if (!out.frame_indexed) {
        out.problems.push_back({line_no, fmt::format("blank line between labels — line i labels frame i; write {} "
                                                     "for a frame without the target",
                                                     absent_hint(LabelFormat::kCsv))});
      }
      continue;
    }
    std::vector<std::string> f = split_csv(text);
    if (!mode_known) {
      mode_known = true;
      out.frame_indexed = f.size() == 5 || f.size() == 2;
    }
    MaybeBox box;
    if (out.frame_indexed) {
      int frame = -1;
      if (!parse_int(f[0], frame) || frame < 0 || !parse_csv_box(f, 1, box)) {
        out.problems.push_back({line_no, fmt::format("cannot read '{}' — expected frame,x,y,w,h with a 0-based frame "
                                                     "number (empty x,y,w,h fields when the target is absent)",
                                                     quoted(text))});
        continue;
      }
      auto [it, fresh] = seen.emplace(frame, line_no);
      if (!fresh) {
        out.problems.push_back(
            {line_no,
             fmt::format("frame {} is labeled twice (also on line {}) — keep one line a frame", frame, it->second)});
        continue;
      }
      out.rows.push_back({line_no, frame, text, box});
    } else {
      if (!parse_csv_box(f, 0, box)) {
        out.problems.push_back(
            {line_no, fmt::format("cannot read '{}' — expected {}", quoted(text), expected_text(LabelFormat::kCsv))});
        continue;
      }
      out.rows.push_back({line_no, i - start, text, box});
    }
  }
  out.label_lines -= start;
}

}  // namespace

bool read_text_file(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return true;
}

std::string box_text(const Box& b) { return fmt::format("{},{},{},{}", b.x, b.y, b.w, b.h); }

ParsedLabels parse_labels(LabelFormat format, const std::string& file, const std::string& text) {
  ParsedLabels out;
  out.file = file;
  // A byte-order mark (editors on Windows write one) is not part of the first label.
  const bool bom = text.size() >= 3 && text.compare(0, 3, "\xEF\xBB\xBF") == 0;
  std::vector<std::string> lines = split_lines(bom ? text.substr(3) : text);
  int last = static_cast<int>(lines.size());
  while (last > 0 && trim(lines[last - 1]).empty()) --last;
  out.label_lines = last;
  if (format == LabelFormat::kCsv) {
    parse_csv(lines, out);
    return out;
  }
  for (int i = 0; i < last; ++i) {
    const std::string t = trim(lines[i]);
    if (t.empty()) {
      out.problems.push_back({i + 1, fmt::format("blank line between labels — line i labels frame i; write {} for a "
                                                 "frame without the target",
                                                 absent_hint(format))});
      continue;
    }
    MaybeBox box;
    if (!parse_line_box(format, split_fields(t), box)) {
      out.problems.push_back({i + 1, fmt::format("cannot read '{}' — expected {}", quoted(t), expected_text(format))});
      continue;
    }
    out.rows.push_back({i + 1, i, t, box});
  }
  return out;
}

}  // namespace pvm::dataset_detail

namespace pvm {

std::vector<MaybeBox> read_tld_boxes(const std::string& file, int expected_frames) {
  using namespace dataset_detail;
  std::string text;
  if (!read_text_file(file, text)) {
    throw DataError(fmt::format("cannot read {} — check that the file exists and is readable", file));
  }
  ParsedLabels p = parse_labels(LabelFormat::kTld, file, text);
  if (!p.problems.empty()) {
    throw DataError(fmt::format("{}:{}: {}", file, p.problems.front().line, p.problems.front().message));
  }
  if (expected_frames >= 0 && p.label_lines > expected_frames) {
    throw DataError(fmt::format(
        "{} has {} lines but the sequence has {} frames — line i is frame i; is this the output for another video?",
        file, p.label_lines, expected_frames));
  }
  std::vector<MaybeBox> boxes(expected_frames >= 0 ? expected_frames : p.label_lines);
  for (const LabelRow& r : p.rows) {
    if (r.box && r.box->w > 0 && r.box->h > 0) boxes[r.frame] = r.box;
  }
  return boxes;
}

}  // namespace pvm
