#include "pictures.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "render.h"

namespace aamtool {

cv::Mat mode_strip(const aam::Model& m, const std::function<std::pair<aam::Shape, Eigen::VectorXf>(double)>& at,
                   double sd, double zoom, const std::string& label) {
  std::vector<cv::Mat> panels;
  for (double k : {-2.5, 0.0, 2.5}) {
    auto [shape, texture] = at(k * sd);
    cv::Mat p = aam::render_instance(m, shape, texture, zoom);
    aam::put_caption(p, k == 0 ? "mean" : (k < 0 ? "-2.5 sd" : "+2.5 sd"));
    panels.push_back(p);
  }
  cv::Mat strip = aam::hconcat_images(panels);
  cv::Mat out(strip.rows + 24, strip.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  strip.copyTo(out(cv::Rect(0, 24, strip.cols, strip.rows)));
  cv::putText(out, label, cv::Point(4, 17), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return out;
}

cv::Mat appearance_mode_strip(const aam::Model& m, int k, double zoom) {
  const Eigen::VectorXd zero_c = Eigen::VectorXd::Zero(m.combined.modes());
  auto at = [&](double v) {
    Eigen::VectorXd c = zero_c;
    c[k] = v;
    return std::make_pair(m.shape_instance(c), m.texture_instance(c));
  };
  return mode_strip(m, at, std::sqrt(m.combined.variances[k]), zoom, "appearance mode " + std::to_string(k + 1));
}

cv::Mat montage_grid(const std::vector<cv::Mat>& cells, int columns, const std::string& title) {
  columns = std::max(1, columns);
  std::vector<cv::Mat> rows;
  for (size_t i = 0; i < cells.size(); i += columns)
    rows.push_back(aam::hconcat_images(
        std::vector<cv::Mat>(cells.begin() + i, cells.begin() + std::min(cells.size(), i + columns))));
  int width = 0, total = 0;
  for (const auto& r : rows) width = std::max(width, r.cols), total += r.rows + 4;
  const int title_height = title.empty() ? 0 : 30;
  cv::Mat out(std::max(1, total - 4 + title_height), std::max(1, width), CV_8UC3, cv::Scalar(255, 255, 255));
  if (title_height) {
    // Shrunk to fit the width of the grid.
    int baseline = 0;
    const cv::Size text = cv::getTextSize(title, cv::FONT_HERSHEY_SIMPLEX, 0.6, 1, &baseline);
    const double scale = std::min(0.6, 0.6 * (width - 12) / std::max(1, text.width));
    cv::putText(out, title, cv::Point(6, 21), cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  int y = title_height;
  for (const auto& r : rows) {
    r.copyTo(out(cv::Rect(0, y, r.cols, r.rows)));
    y += r.rows + 4;
  }
  return out;
}

cv::Mat model_overview(const aam::Model& m, int modes, const std::string& title, double zoom) {
  std::vector<cv::Mat> strips;
  for (int k = 0; k < std::min(modes, m.combined.modes()); ++k) strips.push_back(appearance_mode_strip(m, k, zoom));
  return montage_grid(strips, 2, title);
}

}  // namespace aamtool
