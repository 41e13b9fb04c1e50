#include "aam/detector.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "aam/version.h"
#include "aam/working_image.h"

namespace aam {

std::string default_cascade_dir() {
  const char* env = std::getenv("AAM_CASCADE_DIR");
  return env && *env ? env : AAM_CASCADE_DIR;
}

std::string find_cascade(const std::string& cascade_dir, const std::string& name) {
  namespace fs = std::filesystem;
  if (fs::path(name).is_absolute()) return name;
  for (const char* sub : {"haarcascades", "lbpcascades", ""}) {
    const fs::path p = fs::path(cascade_dir) / sub / name;
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  return (fs::path(cascade_dir) / name).string();
}

CascadeDetector::CascadeDetector(const DetectorCalibration& settings, const std::string& cascade_dir)
    : settings_(settings) {
  const std::string path = find_cascade(cascade_dir, settings.cascade);
  bool ok = false;
  try {
    ok = classifier_.load(path);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || classifier_.empty())
    throw std::runtime_error("cannot load the face detector cascade " + path +
                             " (install Debian's opencv-data, or set AAM_CASCADE_DIR)");
}

std::vector<cv::Rect> CascadeDetector::detect(const cv::Mat& frame, const PixelLayout& layout) {
  const int factor = std::max(1, static_cast<int>(std::ceil(frame.cols / settings_.detection_width)));
  shrink_to_grey(frame, layout, cv::Rect(0, 0, frame.cols, frame.rows), factor, small_);
  std::vector<cv::Rect> found;
  if (small_.empty()) return found;
  const int min_side = std::max(12, static_cast<int>(settings_.min_face_fraction * small_.cols));
  classifier_.detectMultiScale(small_, found, settings_.scale_factor, settings_.min_neighbours, 0,
                               cv::Size(min_side, min_side));
  for (auto& r : found) r = cv::Rect(r.x * factor, r.y * factor, r.width * factor, r.height * factor);
  std::sort(found.begin(), found.end(), [](const cv::Rect& a, const cv::Rect& b) { return a.area() > b.area(); });
  return found;
}

std::vector<cv::Rect> FaceDetector::detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                                double face_width) {
  std::vector<cv::Rect> near;
  for (const auto& b : detect(frame, layout)) {
    const cv::Point c(b.x + b.width / 2, b.y + b.height / 2);
    if (region.contains(c) && b.width > 0.4 * face_width && b.width < 2.5 * face_width) near.push_back(b);
  }
  return near;
}

std::vector<cv::Rect> CascadeDetector::detect_near(const cv::Mat& frame, const PixelLayout& layout,
                                                   const cv::Rect& region, double face_width) {
  const cv::Rect roi = region & cv::Rect(0, 0, frame.cols, frame.rows);
  // The cascade's own window is 20-24 pixels: shrink the face to about 40.
  const int factor = std::max(1, static_cast<int>(face_width / 40.0));
  shrink_to_grey(frame, layout, roi, factor, small_);
  std::vector<cv::Rect> found;
  if (small_.cols < 24 || small_.rows < 24) return found;
  const double w = face_width / factor;
  const int lo = std::max(16, static_cast<int>(0.5 * w)), hi = std::max(lo + 1, static_cast<int>(2.0 * w));
  classifier_.detectMultiScale(small_, found, settings_.scale_factor, settings_.min_neighbours, 0, cv::Size(lo, lo),
                               cv::Size(hi, hi));
  for (auto& r : found) r = cv::Rect(roi.x + r.x * factor, roi.y + r.y * factor, r.width * factor, r.height * factor);
  return found;
}

const cv::Rect* box_of_face(const std::vector<cv::Rect>& boxes, const Shape& shape) {
  const double x0 = shape.col(0).minCoeff(), x1 = shape.col(0).maxCoeff();
  const double y0 = shape.col(1).minCoeff(), y1 = shape.col(1).maxCoeff();
  const Eigen::Vector2d centre(0.5 * (x0 + x1), 0.5 * (y0 + y1));
  const double size = std::max(x1 - x0, y1 - y0);
  const cv::Rect* best = nullptr;
  double best_d = 1e300;
  for (const auto& b : boxes) {
    const Eigen::Vector2d c(b.x + 0.5 * b.width, b.y + 0.5 * b.height);
    const double d = (c - centre).norm();
    if (d > 0.35 * size || b.width < 0.4 * size || b.width > 2.0 * size) continue;
    if (d < best_d) best_d = d, best = &b;
  }
  return best;
}

FitState state_from_box(const Model& model, const DetectorCalibration& c, const cv::Rect& box) {
  FitState s;
  s.pose.scale = box.width * c.scale_ratio;
  s.pose.translation << box.x + 0.5 * box.width + box.width * c.offset_x, box.y + 0.5 * box.height + box.width * c.offset_y;
  s.params = Eigen::VectorXd::Zero(model.shape.modes());
  return s;
}

}  // namespace aam
