// dlib's HOG face detector (dlib::get_frontal_face_detector: five HOG
// filters for frontal and slightly turned faces, 80 × 80 pixels at the
// smallest), on a grey frame shrunk by a whole factor. Built only when dlib
// is found (Debian libdlib-dev); dlib's headers stay inside hog_detector.cpp.
#pragma once

#include <memory>

#include "aam/detector.h"

namespace aam {

class HogFaceDetector : public ScoringFaceDetector {
 public:
  explicit HogFaceDetector(const DetectorCalibration& settings);
  ~HogFaceDetector() override;
  std::vector<Detection> detect_scored(const cv::Mat& frame, const PixelLayout& layout) override;
  // Searches only the region, shrunk so the face is about 100 pixels wide.
  std::vector<cv::Rect> detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                    double face_width) override;
  std::string name() const override { return settings_.detector; }

 private:
  struct Impl;
  // Detections in `small_` (the region shrunk by `factor`), in frame coordinates.
  std::vector<Detection> run(const cv::Rect& region, int factor);

  DetectorCalibration settings_;
  std::unique_ptr<Impl> impl_;
  cv::Mat small_;
};

}  // namespace aam
