// The report of `pvm bench`: CSV and JSON tables, a self-contained HTML page with inline SVG plots,
// and the same plots as PNG files drawn with OpenCV. One plot description feeds both renderers.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>
#include <vector>

#include "pvm/errors.h"
#include "pvm/scoring.h"

namespace pvm {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------------
// Plot descriptions

struct Rgb {
  int r, g, b;
  std::string hex() const { return fmt::format("#{:02x}{:02x}{:02x}", r, g, b); }
  cv::Scalar bgr() const { return cv::Scalar(b, g, r); }
};

// One colour per tracker (matplotlib's tab10, distinct on screen and in print).
const Rgb kPalette[] = {{31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
                        {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
Rgb palette(size_t i) { return kPalette[i % (sizeof(kPalette) / sizeof(kPalette[0]))]; }

struct Series {
  std::string label;
  Rgb colour;
  std::vector<double> x, y;
};

struct LinePlot {
  std::string title, x_label, y_label;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  std::vector<double> x_ticks, y_ticks;
  bool large_numbers = false;  // tick labels as 10k / 2.5M
  bool markers = false;        // a dot at every point (few points, lines that may coincide)
  std::vector<Series> series;
};

struct Slice {
  std::string label;
  Rgb colour;
  long count = 0;
};

struct PiePlot {
  std::string title;
  std::vector<Slice> slices;
};

// Layout shared by SVG and PNG so both look the same.
constexpr int kWidth = 860, kHeight = 420;
constexpr int kLeft = 70, kRight = 640, kTop = 40, kBottom = 360;  // plot area
constexpr int kLegendX = 655;
constexpr size_t kMaxLabel = 34;

std::string shorten(const std::string& s) {
  if (s.size() <= kMaxLabel) return s;
  size_t cut = kMaxLabel - 3;
  while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;  // not inside a UTF-8 character
  return s.substr(0, cut) + "...";
}

std::string tick_label(double v, bool large) {
  if (std::abs(v) < 1e-12) return "0";
  if (large) {
    if (std::abs(v) >= 1e6) return fmt::format("{:g}M", v / 1e6);
    if (std::abs(v) >= 1e3) return fmt::format("{:g}k", v / 1e3);
  }
  return fmt::format("{:g}", v);
}

// Ticks at 1, 2 or 5 × 10^k covering [lo, hi].
std::vector<double> nice_ticks(double lo, double hi, int target = 5) {
  const double span = hi - lo;
  if (!(span > 0)) return {lo};
  const double raw = span / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double f : {1.0, 2.0, 5.0, 10.0}) {
    step = f * mag;
    if (step >= raw) break;
  }
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + step * 1e-9; v += step)
    t.push_back(std::abs(v) < step * 1e-9 ? 0 : v);
  return t;
}

std::vector<double> range_ticks(double lo, double hi, double step) {
  std::vector<double> t;
  const int n = static_cast<int>(std::round((hi - lo) / step));
  for (int i = 0; i <= n; ++i) t.push_back(lo + i * step);
  return t;
}

// A plot over x in [0, x1] and y in [0, 1].
LinePlot unit_plot(const std::string& title, const std::string& x_label, const std::string& y_label, double x1,
                   double x_step) {
  LinePlot p;
  p.title = title;
  p.x_label = x_label;
  p.y_label = y_label;
  p.x1 = x1;
  p.x_ticks = range_ticks(0, x1, x_step);
  p.y_ticks = range_ticks(0, 1, 0.1);
  return p;
}

double px_x(const LinePlot& p, double x) { return kLeft + (x - p.x0) / (p.x1 - p.x0) * (kRight - kLeft); }
double px_y(const LinePlot& p, double y) { return kBottom - (y - p.y0) / (p.y1 - p.y0) * (kBottom - kTop); }

// The points of a series inside the x range (curves are stored over wider ranges than plotted).
std::vector<std::pair<double, double>> visible(const LinePlot& p, const Series& s) {
  std::vector<std::pair<double, double>> pts;
  const size_t n = std::min(s.x.size(), s.y.size());
  const double eps = (p.x1 - p.x0) * 1e-9;
  for (size_t i = 0; i < n; ++i) {
    if (s.x[i] < p.x0 - eps || s.x[i] > p.x1 + eps) continue;
    pts.emplace_back(px_x(p, s.x[i]), px_y(p, std::clamp(s.y[i], p.y0, p.y1)));
  }
  return pts;
}

// ---------------------------------------------------------------------------------------------------
// SVG

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      case '\'':
        o += "&#39;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

std::string svg_text(double x, double y, const std::string& s, const char* anchor = "start", int size = 12,
                     const std::string& extra = "") {
  return fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"{}\" text-anchor=\"{}\"{}>{}</text>\n", x, y, size,
                     anchor, extra, xml_escape(s));
}

std::string svg_line_plot(const LinePlot& p) {
  std::string o = fmt::format(
      "<svg class=\"plot\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" font-family=\"sans-serif\" "
      "role=\"img\" aria-label=\"{}\">\n",
      kWidth, kHeight, kWidth, kHeight, xml_escape(p.title));
  o += fmt::format("<rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"white\"/>\n", kWidth, kHeight);
  o += svg_text((kLeft + kRight) / 2.0, 22, p.title, "middle", 15, " font-weight=\"bold\"");
  for (double t : p.x_ticks) {
    const double x = px_x(p, t);
    o += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2}\" stroke=\"#e4e4e4\"/>\n", x, kTop,
                     kBottom);
    o += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2}\" stroke=\"black\"/>\n", x, kBottom,
                     kBottom + 5);
    o += svg_text(x, kBottom + 19, tick_label(t, p.large_numbers), "middle", 11);
  }
  for (double t : p.y_ticks) {
    const double y = px_y(p, t);
    o += fmt::format("<line x1=\"{1}\" y1=\"{0:.1f}\" x2=\"{2}\" y2=\"{0:.1f}\" stroke=\"#e4e4e4\"/>\n", y, kLeft,
                     kRight);
    o += fmt::format("<line x1=\"{1}\" y1=\"{0:.1f}\" x2=\"{2}\" y2=\"{0:.1f}\" stroke=\"black\"/>\n", y, kLeft - 5,
                     kLeft);
    o += svg_text(kLeft - 8, y + 4, tick_label(t, false), "end", 11);
  }
  o += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>\n", kLeft, kTop,
                   kRight - kLeft, kBottom - kTop);
  o += svg_text((kLeft + kRight) / 2.0, kBottom + 40, p.x_label, "middle", 13);
  o += svg_text(18, (kTop + kBottom) / 2.0, p.y_label, "middle", 13,
                fmt::format(" transform=\"rotate(-90 18 {:.1f})\"", (kTop + kBottom) / 2.0));
  for (size_t k = 0; k < p.series.size(); ++k) {
    const Series& s = p.series[k];
    const auto pts = visible(p, s);
    std::string points;
    for (const auto& [x, y] : pts) points += fmt::format("{:.2f},{:.2f} ", x, y);
    if (p.markers || pts.size() == 1) {
      for (const auto& [x, y] : pts) {
        o += fmt::format("<circle cx=\"{:.2f}\" cy=\"{:.2f}\" r=\"3.5\" fill=\"{}\"/>\n", x, y, s.colour.hex());
      }
    }
    if (pts.size() > 1) {
      o += fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" points=\"{}\"/>\n", s.colour.hex(),
                       points);
    }
    const double ly = kTop + 12 + 20.0 * k;
    o += fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"3\"/>\n",
                     kLegendX, ly - 4, kLegendX + 22, ly - 4, s.colour.hex());
    o += svg_text(kLegendX + 28, ly, shorten(s.label), "start", 12);
  }
  o += "</svg>\n";
  return o;
}

constexpr int kPieSize = 300, kPieR = 90, kPieCx = 150, kPieCy = 130;

long pie_total(const PiePlot& p) {
  long t = 0;
  for (const Slice& s : p.slices) t += s.count;
  return t;
}

std::string svg_pie(const PiePlot& p) {
  std::string o = fmt::format(
      "<svg class=\"pie\" width=\"{0}\" height=\"{1}\" viewBox=\"0 0 {0} {1}\" font-family=\"sans-serif\" "
      "role=\"img\" aria-label=\"{2}\">\n",
      kPieSize, kPieSize, xml_escape(p.title));
  o += fmt::format("<rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"white\"/>\n", kPieSize, kPieSize);
  o += svg_text(kPieSize / 2.0, 22, shorten(p.title), "middle", 14, " font-weight=\"bold\"");
  const long total = pie_total(p);
  double a0 = 0;  // radians from 12 o'clock, clockwise
  for (const Slice& s : p.slices) {
    if (total <= 0 || s.count <= 0) continue;
    const double f = static_cast<double>(s.count) / total;
    if (f >= 1.0) {
      o += fmt::format("<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{}\"/>\n", kPieCx, kPieCy, kPieR, s.colour.hex());
      continue;
    }
    const double a1 = a0 + f * 2 * std::numbers::pi;
    o += fmt::format(
        "<path d=\"M {0} {1} L {2:.2f} {3:.2f} A {4} {4} 0 {5} 1 {6:.2f} {7:.2f} Z\" fill=\"{8}\" stroke=\"white\"/>\n",
        kPieCx, kPieCy, kPieCx + kPieR * std::sin(a0), kPieCy - kPieR * std::cos(a0), kPieR, f > 0.5 ? 1 : 0,
        kPieCx + kPieR * std::sin(a1), kPieCy - kPieR * std::cos(a1), s.colour.hex());
    a0 = a1;
  }
  if (total <= 0) {
    o += fmt::format("<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"none\" stroke=\"#999\"/>\n", kPieCx, kPieCy, kPieR);
  }
  for (size_t k = 0; k < p.slices.size(); ++k) {
    const Slice& s = p.slices[k];
    const double x = 20 + 140.0 * (k % 2), y = kPieCy + kPieR + 30 + 22.0 * (k / 2);
    const double pct = total > 0 ? 100.0 * s.count / total : 0.0;
    o += fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"12\" height=\"12\" fill=\"{}\"/>\n", x, y - 11,
                     s.colour.hex());
    o += svg_text(x + 17, y, fmt::format("{} {} ({:.1f}%)", s.label, s.count, pct), "start", 12);
  }
  o += "</svg>\n";
  return o;
}

// ---------------------------------------------------------------------------------------------------
// PNG (OpenCV)

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

void put_text(cv::Mat& img, const std::string& s, double x, double y, double scale, const char* anchor = "start",
              int thickness = 1) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, thickness, &base);
  double left = x;
  if (std::string(anchor) == "middle") left = x - sz.width / 2.0;
  if (std::string(anchor) == "end") left = x - sz.width;
  cv::putText(img, s, cv::Point(static_cast<int>(std::lround(left)), static_cast<int>(std::lround(y))), kFont, scale,
              cv::Scalar(0, 0, 0), thickness, cv::LINE_AA);
}

// Text turned 90° counter-clockwise, centred on (cx, cy).
void put_vertical_text(cv::Mat& img, const std::string& s, int cx, int cy, double scale) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  cv::Mat strip(sz.height + base + 4, sz.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(strip, s, cv::Point(2, sz.height + 2), kFont, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::Mat turned;
  cv::rotate(strip, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect r(cx - turned.cols / 2, cy - turned.rows / 2, turned.cols, turned.rows);
  r &= cv::Rect(0, 0, img.cols, img.rows);
  if (r.area() > 0) turned(cv::Rect(0, 0, r.width, r.height)).copyTo(img(r));
}

cv::Point pt(double x, double y) {
  return cv::Point(static_cast<int>(std::lround(x)), static_cast<int>(std::lround(y)));
}

cv::Mat png_line_plot(const LinePlot& p) {
  cv::Mat img(kHeight, kWidth, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar black(0, 0, 0), grid(228, 228, 228);
  for (double t : p.x_ticks) {
    const double x = px_x(p, t);
    cv::line(img, pt(x, kTop), pt(x, kBottom), grid, 1);
  }
  for (double t : p.y_ticks) {
    const double y = px_y(p, t);
    cv::line(img, pt(kLeft, y), pt(kRight, y), grid, 1);
  }
  for (double t : p.x_ticks) {
    const double x = px_x(p, t);
    cv::line(img, pt(x, kBottom), pt(x, kBottom + 5), black, 1);
    put_text(img, tick_label(t, p.large_numbers), x, kBottom + 20, 0.4, "middle");
  }
  for (double t : p.y_ticks) {
    const double y = px_y(p, t);
    cv::line(img, pt(kLeft - 5, y), pt(kLeft, y), black, 1);
    put_text(img, tick_label(t, false), kLeft - 8, y + 4, 0.4, "end");
  }
  cv::rectangle(img, pt(kLeft, kTop), pt(kRight, kBottom), black, 1);
  put_text(img, p.title, (kLeft + kRight) / 2.0, 24, 0.6, "middle", 2);
  put_text(img, p.x_label, (kLeft + kRight) / 2.0, kBottom + 42, 0.5, "middle");
  put_vertical_text(img, p.y_label, 18, (kTop + kBottom) / 2, 0.5);
  for (size_t k = 0; k < p.series.size(); ++k) {
    const Series& s = p.series[k];
    const auto vis = visible(p, s);
    std::vector<cv::Point> pts;
    for (const auto& [x, y] : vis) pts.push_back(pt(x, y));
    if (p.markers || pts.size() == 1) {
      for (const cv::Point& q : pts) cv::circle(img, q, 4, s.colour.bgr(), cv::FILLED, cv::LINE_AA);
    }
    if (pts.size() > 1) cv::polylines(img, pts, false, s.colour.bgr(), 2, cv::LINE_AA);
    const double ly = kTop + 12 + 20.0 * k;
    cv::line(img, pt(kLegendX, ly - 4), pt(kLegendX + 22, ly - 4), s.colour.bgr(), 3, cv::LINE_AA);
    put_text(img, shorten(s.label), kLegendX + 28, ly, 0.4);
  }
  return img;
}

cv::Mat png_pie(const PiePlot& p) {
  cv::Mat img(kPieSize, kPieSize, CV_8UC3, cv::Scalar(255, 255, 255));
  put_text(img, shorten(p.title), kPieSize / 2.0, 24, 0.55, "middle", 2);
  const long total = pie_total(p);
  double a0 = -90;  // OpenCV angles: degrees, clockwise from 3 o'clock
  for (const Slice& s : p.slices) {
    if (total <= 0 || s.count <= 0) continue;
    const double a1 = a0 + 360.0 * s.count / total;
    cv::ellipse(img, cv::Point(kPieCx, kPieCy), cv::Size(kPieR, kPieR), 0, a0, a1, s.colour.bgr(), cv::FILLED,
                cv::LINE_AA);
    a0 = a1;
  }
  if (total <= 0) cv::circle(img, cv::Point(kPieCx, kPieCy), kPieR, cv::Scalar(153, 153, 153), 1, cv::LINE_AA);
  for (size_t k = 0; k < p.slices.size(); ++k) {
    const Slice& s = p.slices[k];
    const double x = 20 + 140.0 * (k % 2), y = kPieCy + kPieR + 30 + 22.0 * (k / 2);
    const double pct = total > 0 ? 100.0 * s.count / total : 0.0;
    cv::rectangle(img, pt(x, y - 11), pt(x + 12, y + 1), s.colour.bgr(), cv::FILLED);
    put_text(img, fmt::format("{} {} ({:.1f}%)", s.label, s.count, pct), x + 17, y, 0.4);
  }
  return img;
}

// ---------------------------------------------------------------------------------------------------
// The report's content

const char* protocol_name(Protocol p) { return p == Protocol::kPvm ? "pvm" : "otb"; }

nlohmann::json metrics_json(const Metrics& m) {
  return {{"frames", m.frames},
          {"present", m.present},
          {"auc", m.auc},
          {"precision_at_20", m.precision_at_20},
          {"rel_precision_at_0.2", m.rel_precision_at_02},
          {"accuracy_at_1", m.accuracy_at_1},
          {"tp", m.tp},
          {"tn", m.tn},
          {"fp", m.fp},
          {"fn", m.fn},
          {"presence_score", m.presence_score},
          {"mean_distance_px", m.mean_distance_px},
          {"mean_distance_rel", m.mean_distance_rel},
          {"mean_seconds_per_frame", m.mean_seconds_per_frame},
          {"mean_seconds_per_pixel", m.mean_seconds_per_pixel},
          {"success", {{"thresholds", m.success_thresholds}, {"values", m.success}}},
          {"precision", {{"thresholds", m.precision_thresholds}, {"values", m.precision}}},
          {"rel_precision", {{"thresholds", m.rel_precision_thresholds}, {"values", m.rel_precision}}},
          {"accuracy", {{"thresholds", m.accuracy_thresholds}, {"values", m.accuracy}}}};
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) {
    if (c == '"') o += '"';
    o += c;
  }
  return o + "\"";
}

std::string csv_numbers(const Metrics& m, long training_steps) {
  return fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}", m.frames, m.present, m.auc, m.precision_at_20,
                     m.accuracy_at_1, m.tp, m.tn, m.fp, m.fn, m.presence_score, 1000.0 * m.mean_seconds_per_frame,
                     training_steps);
}

constexpr const char* kCsvColumns =
    "frames,present,auc,precision_at_20,accuracy_at_1,tp,tn,fp,fn,presence_score,mean_ms_per_frame,training_steps";

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  if (!f) throw UsageError("cannot write '" + path.string() + "'; check that the report folder is writable");
  f << text;
  f.flush();
  if (!f) throw UsageError("writing '" + path.string() + "' failed (disk full?)");
}

void write_png(const fs::path& path, const cv::Mat& img) {
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), img);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) throw UsageError("cannot write '" + path.string() + "'; check that the report folder is writable");
}

std::string html_table_row(const std::vector<std::string>& cells, bool header = false) {
  std::string o = "<tr>";
  for (const std::string& c : cells) o += (header ? "<th>" : "<td>") + xml_escape(c) + (header ? "</th>" : "</td>");
  return o + "</tr>\n";
}

std::vector<std::string> table_numbers(const Metrics& m) {
  return {std::to_string(m.frames),
          std::to_string(m.present),
          fmt::format("{:.4f}", m.auc),
          fmt::format("{:.4f}", m.precision_at_20),
          fmt::format("{:.4f}", m.accuracy_at_1),
          std::to_string(m.tp),
          std::to_string(m.tn),
          std::to_string(m.fp),
          std::to_string(m.fn),
          fmt::format("{:.2f}", m.presence_score),
          fmt::format("{:.3f}", m.mean_distance_px),
          fmt::format("{:.3f}", 1000.0 * m.mean_seconds_per_frame)};
}

const std::vector<std::string> kTableHeader = {"frames", "present", "AUC", "P@20",     "A@1",          "TP",
                                               "TN",     "FP",      "FN",  "presence", "mean dist px", "ms/frame"};

}  // namespace

void write_report(const std::string& dir, const std::vector<TrackerReport>& reports, Protocol protocol,
                  int resolution) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw UsageError("cannot create the report folder '" + dir + "' (" + ec.message() + "); pick a writable path");
  }
  const fs::path out(dir);
  const bool otb = protocol == Protocol::kOtb;

  // Per-sequence metrics: taken from the report when it has one per run, else computed.
  std::vector<std::vector<Metrics>> per_seq(reports.size());
  for (size_t k = 0; k < reports.size(); ++k) {
    const TrackerReport& r = reports[k];
    if (r.per_sequence.size() == r.runs.size()) {
      per_seq[k] = r.per_sequence;
    } else {
      for (const SequenceRun& run : r.runs) per_seq[k].push_back(score_runs({run}, protocol));
    }
  }

  // --- CSV
  std::string csv = std::string("tracker,") + kCsvColumns + "\n";
  std::string per_csv = std::string("tracker,sequence,") + kCsvColumns + "\n";
  for (size_t k = 0; k < reports.size(); ++k) {
    const TrackerReport& r = reports[k];
    csv += csv_field(r.tracker) + "," + csv_numbers(r.total, r.training_steps) + "\n";
    for (size_t s = 0; s < r.runs.size(); ++s) {
      per_csv += csv_field(r.tracker) + "," + csv_field(r.runs[s].sequence) + "," +
                 csv_numbers(per_seq[k][s], r.training_steps) + "\n";
    }
  }
  write_text(out / "summary.csv", csv);
  write_text(out / "per_sequence.csv", per_csv);

  // --- JSON
  nlohmann::json j;
  j["protocol"] = protocol_name(protocol);
  j["metric_definitions"] = metric_definitions(protocol, resolution);
  j["trackers"] = nlohmann::json::array();
  for (size_t k = 0; k < reports.size(); ++k) {
    const TrackerReport& r = reports[k];
    nlohmann::json t;
    t["tracker"] = r.tracker;
    t["training_steps"] = r.training_steps;
    t["total"] = metrics_json(r.total);
    t["per_sequence"] = nlohmann::json::array();
    for (size_t s = 0; s < r.runs.size(); ++s) {
      nlohmann::json ps = metrics_json(per_seq[k][s]);
      ps["sequence"] = r.runs[s].sequence;
      ps["width"] = r.runs[s].width;
      ps["height"] = r.runs[s].height;
      t["per_sequence"].push_back(ps);
    }
    j["trackers"].push_back(t);
  }
  write_text(out / "summary.json", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");

  // --- plots
  LinePlot success = unit_plot("Success", "overlap threshold", "fraction of frames with the target", 1, 0.1);
  LinePlot precision =
      unit_plot("Precision", otb ? "centre error threshold (px, native)"
                    : fmt::format("centre error threshold (px at {}x{})", resolution, resolution),
                "fraction of frames with the target", 50, 5);
  LinePlot accuracy =
      unit_plot("Accuracy", "phi (2|rel| <= phi; 1 = centre inside the GT box)", "fraction of all frames", 2, 0.2);
  std::vector<PiePlot> pies;
  for (size_t k = 0; k < reports.size(); ++k) {
    const TrackerReport& r = reports[k];
    const Metrics& m = r.total;
    success.series.push_back(
        {fmt::format("{} (AUC {:.3f})", r.tracker, m.auc), palette(k), m.success_thresholds, m.success});
    precision.series.push_back({fmt::format("{} (P@20 {:.3f})", r.tracker, m.precision_at_20), palette(k),
                                m.precision_thresholds, m.precision});
    accuracy.series.push_back(
        {fmt::format("{} (A@1 {:.3f})", r.tracker, m.accuracy_at_1), palette(k), m.accuracy_thresholds, m.accuracy});
    pies.push_back({r.tracker,
                    {{"TP", {44, 160, 44}, m.tp},
                     {"TN", {31, 119, 180}, m.tn},
                     {"FP", {214, 39, 40}, m.fp},
                     {"FN", {255, 127, 14}, m.fn}}});
  }

  // Performance against training: the reports that come from snapshots, in step order.
  std::vector<const TrackerReport*> trained;
  for (const TrackerReport& r : reports) {
    if (r.training_steps >= 0) trained.push_back(&r);
  }
  std::stable_sort(trained.begin(), trained.end(), [](const TrackerReport* a, const TrackerReport* b) {
    return a->training_steps < b->training_steps;
  });
  const bool have_training = trained.size() >= 2;
  LinePlot training = unit_plot("Performance vs training", "training steps", "metric value", 1, 0.1);
  training.large_numbers = true;
  training.markers = true;
  if (have_training) {
    const double lo = static_cast<double>(trained.front()->training_steps);
    double hi = static_cast<double>(trained.back()->training_steps);
    if (hi <= lo) hi = lo + 1;
    training.x0 = lo;
    training.x1 = hi;
    training.x_ticks = nice_ticks(lo, hi);
    Series auc{"AUC (success)", palette(0), {}, {}}, p20{"P@20 (precision)", palette(1), {}, {}},
        a1{"A@1 (accuracy)", palette(2), {}, {}}, pres{"presence score / 100", palette(3), {}, {}};
    for (const TrackerReport* r : trained) {
      const double x = static_cast<double>(r->training_steps);
      for (Series* s : {&auc, &p20, &a1, &pres}) s->x.push_back(x);
      auc.y.push_back(r->total.auc);
      p20.y.push_back(r->total.precision_at_20);
      a1.y.push_back(r->total.accuracy_at_1);
      pres.y.push_back(r->total.presence_score / 100.0);
    }
    training.series = {auc, p20, a1, pres};
  }

  write_png(out / "success.png", png_line_plot(success));
  write_png(out / "precision.png", png_line_plot(precision));
  write_png(out / "accuracy.png", png_line_plot(accuracy));
  std::vector<std::string> pie_files;
  std::set<std::string> used;
  for (const PiePlot& p : pies) {
    std::string base = "presence_" + sanitize_file_name(p.title);
    std::string name = base;
    for (int n = 2; used.count(name); ++n) name = base + "_" + std::to_string(n);  // distinct trackers, distinct files
    used.insert(name);
    pie_files.push_back(name + ".png");
    write_png(out / pie_files.back(), png_pie(p));
  }
  if (have_training) write_png(out / "training.png", png_line_plot(training));

  // --- HTML
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>pvm benchmark report</title>\n";
  h += "<style>body{font-family:sans-serif;margin:24px;color:#222}table{border-collapse:collapse;margin:8px 0 20px}"
       "th,td{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#f0f0f0}"
       "td:first-child,td.name{text-align:left}svg{margin:4px;border:1px solid #ddd}"
       ".defs p{max-width:60em}</style>\n</head>\n<body>\n";
  h += "<h1>pvm benchmark report</h1>\n";
  h += fmt::format("<p>Protocol: <b>{}</b> ({}). Trackers: {}.</p>\n", protocol_name(protocol),
                   otb ? std::string("OTB one-pass evaluation at native resolution")
                       : fmt::format("PVM_SPEC.md 6.1/6.2 at {}x{}", resolution, resolution),
                   reports.size());

  h += "<h2>Summary</h2>\n<table>\n";
  std::vector<std::string> head = {"tracker"};
  head.insert(head.end(), kTableHeader.begin(), kTableHeader.end());
  head.push_back("training steps");
  h += html_table_row(head, true);
  for (const TrackerReport& r : reports) {
    std::vector<std::string> row = {r.tracker};
    const auto nums = table_numbers(r.total);
    row.insert(row.end(), nums.begin(), nums.end());
    row.push_back(r.training_steps >= 0 ? std::to_string(r.training_steps) : "-");
    h += html_table_row(row);
  }
  h += "</table>\n";

  h += "<h2>Success</h2>\n" + svg_line_plot(success) + "<p><a href=\"success.png\">success.png</a></p>\n";
  h += "<h2>Precision</h2>\n" + svg_line_plot(precision) + "<p><a href=\"precision.png\">precision.png</a></p>\n";
  h += "<h2>Accuracy</h2>\n" + svg_line_plot(accuracy) +
       "<p>Plotted for phi from 0 to 2; summary.json holds the curve up to 10. "
       "<a href=\"accuracy.png\">accuracy.png</a></p>\n";
  h += "<h2>Presence</h2>\n<div>\n";
  for (size_t k = 0; k < pies.size(); ++k) h += svg_pie(pies[k]);
  h += "</div>\n<p>";
  for (size_t k = 0; k < pie_files.size(); ++k) {
    h += fmt::format("{}<a href=\"{}\">{}</a>", k ? " " : "", xml_escape(pie_files[k]), xml_escape(pie_files[k]));
  }
  h += "</p>\n";
  if (have_training) {
    h += "<h2>Performance vs training</h2>\n" + svg_line_plot(training) +
         "<p>Each headline metric of the trackers that carry a training step count (PVM snapshots). "
         "<a href=\"training.png\">training.png</a></p>\n";
  }

  h += "<h2>Per sequence</h2>\n<table>\n";
  head = {"tracker", "sequence"};
  head.insert(head.end(), kTableHeader.begin(), kTableHeader.end());
  h += html_table_row(head, true);
  for (size_t k = 0; k < reports.size(); ++k) {
    for (size_t s = 0; s < reports[k].runs.size(); ++s) {
      std::vector<std::string> row = {reports[k].tracker, reports[k].runs[s].sequence};
      const auto nums = table_numbers(per_seq[k][s]);
      row.insert(row.end(), nums.begin(), nums.end());
      h += html_table_row(row);
    }
  }
  h += "</table>\n";

  h += "<h2>Metric definitions</h2>\n<div class=\"defs\">\n";
  const std::string defs = metric_definitions(protocol, resolution);
  size_t pos = 0;
  while (pos < defs.size()) {
    size_t end = defs.find("\n\n", pos);
    if (end == std::string::npos) end = defs.size();
    std::string para = defs.substr(pos, end - pos);
    while (!para.empty() && para.back() == '\n') para.pop_back();
    if (!para.empty()) h += "<p>" + xml_escape(para) + "</p>\n";
    pos = end + 2;
  }
  h += "</div>\n</body>\n</html>\n";
  write_text(out / "report.html", h);
}

}  // namespace pvm
