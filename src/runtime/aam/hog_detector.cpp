#include "aam/hog_detector.h"

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>

#include <algorithm>
#include <cmath>

#include "aam/working_image.h"

namespace aam {

struct HogFaceDetector::Impl {
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
  std::vector<dlib::rect_detection> found;
};

HogFaceDetector::HogFaceDetector(const DetectorCalibration& settings)
    : settings_(settings), impl_(std::make_unique<Impl>()) {}

HogFaceDetector::~HogFaceDetector() = default;

std::vector<Detection> HogFaceDetector::run(const cv::Rect& region, int factor) {
  std::vector<Detection> out;
  // dlib's detector scans windows of 80 × 80 pixels: nothing smaller is a face.
  if (small_.cols < 80 || small_.rows < 80) return out;
  impl_->found.clear();
  impl_->detector(dlib::cv_image<unsigned char>(small_), impl_->found, settings_.score_threshold);
  for (const auto& d : impl_->found) {
    const dlib::rectangle& r = d.rect;
    out.push_back({cv::Rect(region.x + static_cast<int>(r.left()) * factor, region.y + static_cast<int>(r.top()) * factor,
                            static_cast<int>(r.width()) * factor, static_cast<int>(r.height()) * factor),
                   d.detection_confidence});
  }
  sort_largest_first(out);
  return out;
}

std::vector<Detection> HogFaceDetector::detect_scored(const cv::Mat& frame, const PixelLayout& layout) {
  const int factor = std::max(1, static_cast<int>(std::ceil(frame.cols / settings_.detection_width)));
  const cv::Rect all(0, 0, frame.cols, frame.rows);
  shrink_to_grey(frame, layout, all, factor, small_);
  return run(all, factor);
}

std::vector<cv::Rect> HogFaceDetector::detect_near(const cv::Mat& frame, const PixelLayout& layout,
                                                   const cv::Rect& region, double face_width) {
  std::vector<cv::Rect> near;
  const cv::Rect roi = region & cv::Rect(0, 0, frame.cols, frame.rows);
  if (roi.empty()) return near;
  const int factor = std::max(1, static_cast<int>(face_width / 100.0));
  shrink_to_grey(frame, layout, roi, factor, small_);
  for (const auto& d : run(roi, factor))
    if (d.box.width > 0.4 * face_width && d.box.width < 2.5 * face_width) near.push_back(d.box);
  return near;
}

}  // namespace aam
