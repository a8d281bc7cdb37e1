// Teaching heatmaps (see teaching.h).
#include "pvm/teaching.h"

#include <opencv2/imgproc.hpp>

namespace pvm {

std::vector<std::vector<float>> teaching_maps(const ModelSpec& spec, const Topology& topo, int native_w, int native_h,
                                              const MaybeBox& box) {
  std::vector<std::vector<float>> out(topo.layers.size());
  const int base = topo.layers.at(0).heatmap_side > 0 ? topo.layers[0].heatmap_side : 16;
  cv::Mat m16;
  const bool present = box.has_value();
  if (present) {
    cv::Mat mask(native_h, native_w, CV_8UC1, cv::Scalar(0));
    if (box->w > 0 && box->h > 0)
      cv::rectangle(mask, cv::Point(box->x, box->y), cv::Point(box->x + box->w, box->y + box->h), cv::Scalar(255),
                    cv::FILLED);
    cv::resize(mask, m16, cv::Size(base, base), 0, 0, cv::INTER_CUBIC);
  }
  const float bg = static_cast<float>(spec.readout_background);
  const float fg = static_cast<float>(spec.readout_target_value);
  const float absent = static_cast<float>(spec.readout_absent_value);
  for (size_t l = 0; l < topo.layers.size(); ++l) {
    const int side = topo.layers[l].heatmap_side;
    if (topo.layers[l].readout_side == 0 || side == 0) continue;
    std::vector<float>& v = out[l];
    v.resize(static_cast<size_t>(side) * side);
    if (!present) {
      std::fill(v.begin(), v.end(), absent);
      continue;
    }
    cv::Mat ml;
    if (side == base) {
      ml = m16;
    } else {
      cv::resize(m16, ml, cv::Size(side, side), 0, 0, cv::INTER_LINEAR);
    }
    for (int r = 0; r < side; ++r)
      for (int c = 0; c < side; ++c)
        v[static_cast<size_t>(r) * side + c] = bg + (fg - bg) * (static_cast<float>(ml.at<uint8_t>(r, c)) / 255.0f);
  }
  return out;
}

}  // namespace pvm
