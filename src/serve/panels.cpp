// Drawing the paper's panels (serve_panels.h) from a Capture.
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "pvm/serve_panels.h"
#include "track/heatmap.h"

namespace pvm {

namespace {

int hidden_side(const Topology& topo) {
  int s = static_cast<int>(std::lround(std::sqrt(static_cast<double>(topo.hidden_size))));
  return s * s == topo.hidden_size ? s : topo.hidden_size;  // a row when H is not a square
}

// Layer l's units as a grid of hb × hb tiles (floats in [0,1] expected), one-pixel gaps.
cv::Mat layer_mosaic(const Topology& topo, int l, const std::vector<std::vector<float>>& per_unit_h) {
  const int hb = hidden_side(topo);
  const int hr = topo.hidden_size / hb;
  const LayerTopology& L = topo.layers[l];
  const int gap = L.side > 1 ? 1 : 0;
  cv::Mat img(L.side * (hr + gap) - gap, L.side * (hb + gap) - gap, CV_32F, cv::Scalar(0.0f));
  for (int i = 0; i < L.unit_count; ++i) {
    const int u = L.first_unit + i;
    const UnitTopology& ut = topo.units[u];
    if (u >= static_cast<int>(per_unit_h.size()) || per_unit_h[u].size() < static_cast<size_t>(topo.hidden_size))
      continue;
    const float* h = per_unit_h[u].data();
    for (int r = 0; r < hr; ++r)
      for (int c = 0; c < hb; ++c) img.at<float>(ut.row * (hr + gap) + r, ut.col * (hb + gap) + c) = h[r * hb + c];
  }
  return img;
}

// The frame layer 0 sees, assembled from per-unit signal-sized vectors (values 0..1) at the tiles.
cv::Mat tile_image(const Topology& topo, const ModelSpec& spec, const std::vector<std::vector<float>>& v,
                   bool absolute_diff_of = false, const std::vector<std::vector<float>>* other = nullptr) {
  const int side = topo.input_size, ch = topo.input_channels, b = spec.input_block_size;
  cv::Mat img(side, side, ch == 3 ? CV_32FC3 : CV_32F, cv::Scalar::all(0));
  const LayerTopology& L0 = topo.layers[0];
  for (int i = 0; i < L0.unit_count; ++i) {
    const int u = L0.first_unit + i;
    const UnitTopology& ut = topo.units[u];
    if (u >= static_cast<int>(v.size()) || v[u].size() < static_cast<size_t>(b * b * ch)) continue;
    if (absolute_diff_of && (u >= static_cast<int>(other->size()) || (*other)[u].size() < v[u].size())) continue;
    int k = 0;
    for (int r = 0; r < b; ++r) {
      float* row = img.ptr<float>(ut.tile_row + r) + static_cast<size_t>(ut.tile_col) * ch;
      for (int c = 0; c < b * ch; ++c, ++k) row[c] = absolute_diff_of ? std::fabs(v[u][k] - (*other)[u][k]) : v[u][k];
    }
  }
  return img;
}

// Layer l as layer l+1 predicts it (or |actual − predicted| of it): the upper units' outputs laid at
// their signal units' positions. With overlapping fan-ins the last writer wins (as the reference).
cv::Mat predicted_layer(const Topology& topo, int l, const std::vector<std::vector<float>>& pred,
                        const std::vector<std::vector<float>>* actual) {
  std::vector<std::vector<float>> per_unit(topo.units.size());
  const int H = topo.hidden_size;
  const LayerTopology& U = topo.layers[l + 1];
  for (int i = 0; i < U.unit_count; ++i) {
    const int p = U.first_unit + i;
    if (p >= static_cast<int>(pred.size())) continue;
    const UnitTopology& ut = topo.units[p];
    if (pred[p].size() < static_cast<size_t>(ut.signal_size)) continue;
    if (actual && ((*actual)[p].size() < static_cast<size_t>(ut.signal_size))) continue;
    for (size_t k = 0; k < ut.signal_units.size(); ++k) {
      auto& dst = per_unit[ut.signal_units[k]];
      dst.assign(H, 0.0f);
      for (int j = 0; j < H; ++j) {
        const float y = pred[p][k * H + j];
        dst[j] = actual ? std::fabs((*actual)[p][k * H + j] - y) : y;
      }
    }
  }
  return layer_mosaic(topo, l, per_unit);
}

cv::Mat to_u8(const cv::Mat& f, double scale = 255.0) {
  cv::Mat u;
  f.convertTo(u, f.channels() == 3 ? CV_8UC3 : CV_8U, scale);
  if (u.channels() == 1) cv::cvtColor(u, u, cv::COLOR_GRAY2BGR);
  return u;
}

cv::Mat heat_color(const cv::Mat& f) {
  cv::Mat u, c;
  cv::Mat clipped;
  cv::min(cv::max(f, 0.0), 1.0, clipped);
  clipped.convertTo(u, CV_8U, 255.0);
  cv::applyColorMap(u, c, cv::COLORMAP_JET);
  return c;
}

void put_cell(cv::Mat& canvas, int row, int col, int cell, int title_h, const cv::Mat& img, const std::string& title) {
  const cv::Rect r(col * cell, row * (cell + title_h), cell, cell + title_h);
  cv::putText(canvas, title, {r.x + 3, r.y + title_h - 4}, cv::FONT_HERSHEY_SIMPLEX, 0.36, {230, 230, 230}, 1,
              cv::LINE_AA);
  if (img.empty()) return;
  cv::Mat big;
  // Nearest keeps single units visible as blocks; keep the aspect ratio inside the square.
  const double s = std::min(static_cast<double>(cell - 4) / img.cols, static_cast<double>(cell - 4) / img.rows);
  const int w = std::max(1, static_cast<int>(img.cols * s)), h = std::max(1, static_cast<int>(img.rows * s));
  cv::resize(img, big, {w, h}, 0, 0, cv::INTER_NEAREST);
  big.copyTo(canvas(cv::Rect(r.x + (cell - w) / 2, r.y + title_h + (cell - h) / 2, w, h)));
}

}  // namespace

void copy_predictions(const Network& net, std::vector<std::vector<float>>& out) {
  const size_t n = net.topology().units.size();
  out.resize(n);
  for (size_t u = 0; u < n; ++u) {
    auto p = net.prediction(static_cast<int>(u));
    out[u].assign(p.begin(), p.end());
  }
}

Capture capture_network(const Network& net, const uint8_t* frame,
                        const std::vector<std::vector<float>>* prev_prediction) {
  const Topology& topo = net.topology();
  const ModelSpec& spec = net.spec();
  Capture c;
  c.step = net.steps_done();
  const int side = topo.input_size, ch = topo.input_channels;
  if (frame) {
    c.frame = cv::Mat(side, side, ch == 3 ? CV_8UC3 : CV_8U, const_cast<uint8_t*>(frame)).clone();
  } else {
    c.frame = cv::Mat(side, side, ch == 3 ? CV_8UC3 : CV_8U, cv::Scalar::all(0));
  }
  const size_t n = topo.units.size();
  c.hidden.resize(n);
  c.signal.resize(n);
  for (size_t u = 0; u < n; ++u) {
    auto h = net.hidden(static_cast<int>(u));
    c.hidden[u].assign(h.begin(), h.end());
    // After a step the unit's `past` holds the signal that step saw (§2.2: past <- S_t).
    const UnitLayout& L = net.layouts()[u];
    const auto& st = net.state();
    const size_t len = static_cast<size_t>(topo.units[u].signal_size);
    if (L.past + len <= st.size()) c.signal[u].assign(st.begin() + L.past, st.begin() + L.past + len);
  }
  copy_predictions(net, c.prediction);
  if (prev_prediction && prev_prediction->size() == n) c.prev_prediction = *prev_prediction;
  std::vector<float> buf;
  c.heatmaps.resize(topo.layers.size());
  for (size_t l = 0; l < topo.layers.size(); ++l) {
    if (topo.layers[l].readout_side == 0) continue;
    net.layer_heatmap(static_cast<int>(l), buf, /*previous=*/true);
    const int s = topo.layers[l].heatmap_side;
    c.heatmaps[l] = cv::Mat(s, s, CV_32F, buf.data()).clone();
  }
  c.combined = combine_heatmaps_float(c.heatmaps, side, side, side);
  c.box = heatmap_to_box(heat_to_u8(c.combined, spec.compat_uint8_wrap), spec.bbox_contour);
  return c;
}

cv::Mat render_panels(const Topology& topo, const ModelSpec& spec, const Capture& cap, int cell) {
  const int nl = static_cast<int>(topo.layers.size());
  const int cols = nl + 2, rows = 4, title_h = 14;
  cv::Mat canvas(rows * (cell + title_h), cols * cell, CV_8UC3, cv::Scalar(32, 32, 32));
  const bool aligned = !cap.prev_prediction.empty();

  // Row 0: input, hidden mosaics, superimposed.
  put_cell(canvas, 0, 0, cell, title_h, cap.frame.channels() == 1 ? to_u8(cap.frame, 1.0) : cap.frame, "input");
  for (int l = 0; l < nl; ++l)
    put_cell(canvas, 0, l + 1, cell, title_h, to_u8(layer_mosaic(topo, l, cap.hidden)),
             fmt::format("L{} state", l));
  cv::Mat heat8;
  if (!cap.combined.empty()) {
    cv::Mat base = cap.frame.channels() == 1 ? to_u8(cap.frame, 1.0) : cap.frame;
    cv::Mat h;
    cv::min(cv::max(cap.combined, 0.0), 1.0, h);
    cv::Mat h3;
    cv::cvtColor(h, h3, cv::COLOR_GRAY2BGR);
    cv::Mat bf;
    base.convertTo(bf, CV_32FC3);
    cv::Mat sup;
    cv::multiply(bf, h3, sup);
    sup.convertTo(sup, CV_8UC3);
    put_cell(canvas, 0, cols - 1, cell, title_h, sup, "superimposed");
  }

  // Row 1: predictions.
  put_cell(canvas, 1, 0, cell, title_h, to_u8(tile_image(topo, spec, cap.prediction)), "predicted input");
  for (int l = 0; l + 1 < nl; ++l)
    put_cell(canvas, 1, l + 1, cell, title_h, to_u8(predicted_layer(topo, l, cap.prediction, nullptr)),
             fmt::format("L{} pred. by L{}", l, l + 1));
  if (!cap.combined.empty()) put_cell(canvas, 1, cols - 1, cell, title_h, heat_color(cap.combined), "combined readout");

  // Row 2: |actual − predicted| (the prediction made for the signal the last step saw).
  if (aligned) {
    put_cell(canvas, 2, 0, cell, title_h, to_u8(tile_image(topo, spec, cap.signal, true, &cap.prev_prediction)),
             "|input error|");
    for (int l = 0; l + 1 < nl; ++l)
      put_cell(canvas, 2, l + 1, cell, title_h, to_u8(predicted_layer(topo, l, cap.prev_prediction, &cap.signal)),
               fmt::format("L{} |error|", l));
  } else {
    put_cell(canvas, 2, 0, cell, title_h, cv::Mat(), "|error|: next step");
  }
  if (!cap.combined.empty()) {
    cv::Mat h = cv::max(cap.combined - 0.4, 0.0) / 0.6;
    cv::Mat c = heat_color(h);
    const int up = std::max(1, cell / std::max(1, c.cols));
    cv::resize(c, c, {c.cols * up, c.rows * up}, 0, 0, cv::INTER_NEAREST);
    if (cap.box)
      cv::rectangle(c, cv::Rect(cap.box->x * up, cap.box->y * up, cap.box->w * up, cap.box->h * up), {255, 255, 255},
                    2);
    put_cell(canvas, 2, cols - 1, cell, title_h, c, cap.box ? "tracking" : "tracking: none");
  }

  // Row 3: info text, per-layer readouts.
  {
    const cv::Rect r(0, 3 * (cell + title_h), cell, cell + title_h);
    int y = r.y + 12;
    for (const auto& line : cap.info) {
      cv::putText(canvas, line, {r.x + 3, y}, cv::FONT_HERSHEY_SIMPLEX, 0.33, {200, 255, 200}, 1, cv::LINE_AA);
      y += 12;
      if (y > r.y + r.height) break;
    }
  }
  for (int l = 0; l < nl; ++l)
    if (l < static_cast<int>(cap.heatmaps.size()) && !cap.heatmaps[l].empty())
      put_cell(canvas, 3, l + 1, cell, title_h, heat_color(cap.heatmaps[l]), fmt::format("L{} readout", l));
  return canvas;
}

}  // namespace pvm
