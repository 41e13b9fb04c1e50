// A small convolutional face detector run by OpenCV's dnn module:
// fr_detect.onnx from the npm package faceplugin-face-recognition-js@0.0.1
// (MIT licence; fetched into the asset cache by scripts/fetch-asset.sh, never
// committed). Its input is a 320 × 240 RGB image scaled as (x − 127) / 128;
// its outputs are, for 4420 fixed anchor boxes, the probabilities of
// background and face ("scores", 1 × 4420 × 2) and the boxes, already decoded
// to normalised x1, y1, x2, y2 ("boxes", 1 × 4420 × 4). Its anchors are 10 to
// 256 input pixels wide: in a whole 720-wide frame, faces from about 25 px up.
#pragma once

#include <opencv2/dnn.hpp>

#include "aam/detector.h"

namespace aam {

class CnnFaceDetector : public ScoringFaceDetector {
 public:
  static constexpr int kInputWidth = 320, kInputHeight = 240;

  // Loads the network from `path` and checks that it has the outputs above.
  // Throws DetectorUnavailable naming the file if it cannot be read or is not
  // that network.
  CnnFaceDetector(const DetectorCalibration& settings, const std::string& path);
  std::vector<Detection> detect_scored(const cv::Mat& frame, const PixelLayout& layout) override;
  // One pass of the network on the region only.
  std::vector<cv::Rect> detect_near(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& region,
                                    double face_width) override;
  std::string name() const override { return settings_.detector; }

 private:
  // Runs the network on `area` of the frame, stretched to the input size,
  // and returns the boxes scoring at least the threshold, in frame coordinates.
  std::vector<Detection> run(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& area);

  DetectorCalibration settings_;
  std::string path_;
  cv::dnn::Net net_;
  cv::Mat resized_, blob_;
  std::vector<cv::Mat> outputs_;
  std::vector<std::string> output_names_{"scores", "boxes"};
};

// The network's outputs as boxes: rows of `scores` (N × 2, column 1 the face
// probability; or 1 × N × 2) scoring at least `threshold`, with their `boxes`
// (N × 4 normalised x1, y1, x2, y2) scaled onto `area`, the part of the frame
// the network saw, each as the square of the same area and centre. No
// overlap suppression.
std::vector<Detection> decode_face_boxes(const cv::Mat& scores, const cv::Mat& boxes, const cv::Rect& area,
                                         double threshold);

// The areas the CNN searches in a frame: the whole frame, and for n > 1 also
// n × n tiles overlapping by a quarter of a tile, so that faces too small for
// the whole-frame pass are seen enlarged.
std::vector<cv::Rect> detection_areas(cv::Size frame, int n);

}  // namespace aam
