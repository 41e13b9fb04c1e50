// Face detection to start tracking and to recover after a loss: OpenCV's
// cascade detectors (Debian package opencv-data) on a shrunk grey frame.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/objdetect.hpp>
#include <string>
#include <vector>

#include "aam/fitter.h"
#include "aam/fitting_data.h"
#include "aam/warp.h"

namespace aam {

class FaceDetector {
 public:
  virtual ~FaceDetector() = default;
  // Boxes of the faces in `frame`, in frame coordinates, largest first.
  virtual std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) = 0;
  // Boxes of faces about `face_width` wide within `region` (to confirm a
  // tracked face cheaply). By default, detect() filtered to the region.
  virtual std::vector<cv::Rect> detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                            double face_width);
};

// The cascade folder: $AAM_CASCADE_DIR if set, else the one configured at
// build time (/usr/share/opencv4 on Debian).
std::string default_cascade_dir();
// Full path of a cascade file: tries haarcascades/ and lbpcascades/.
std::string find_cascade(const std::string& cascade_dir, const std::string& name);

class CascadeDetector : public FaceDetector {
 public:
  // Throws std::runtime_error naming the file if the cascade cannot be loaded.
  explicit CascadeDetector(const DetectorCalibration& settings, const std::string& cascade_dir = default_cascade_dir());
  std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout& layout) override;
  // Searches only the region, shrunk so the face is small, over a narrow
  // range of sizes: a fraction of the cost of a full detection.
  std::vector<cv::Rect> detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                    double face_width) override;

 private:
  DetectorCalibration settings_;
  cv::CascadeClassifier classifier_;
  cv::Mat small_;
};

// The detector box that belongs to an annotated face (centre within a third
// of the face size, width between 0.4 and 2 face sizes), or null.
const cv::Rect* box_of_face(const std::vector<cv::Rect>& boxes, const Shape& face);

// The starting state the calibration predicts for a detector box: the mean
// shape, upright, scaled and placed relative to the box.
FitState state_from_box(const Model& model, const DetectorCalibration& calibration, const cv::Rect& box);

}  // namespace aam
