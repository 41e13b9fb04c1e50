#include "aam/cnn_detector.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace aam {

std::vector<Detection> decode_face_boxes(const cv::Mat& scores, const cv::Mat& boxes, const cv::Rect& area,
                                         double threshold) {
  const cv::Mat s = scores.reshape(1, static_cast<int>(scores.total() / 2));
  const cv::Mat b = boxes.reshape(1, static_cast<int>(boxes.total() / 4));
  if (s.type() != CV_32F || b.type() != CV_32F || s.rows != b.rows)
    throw std::invalid_argument("face scores and boxes do not match (" + std::to_string(s.rows) + " scores, " +
                                std::to_string(b.rows) + " boxes)");
  std::vector<Detection> out;
  for (int i = 0; i < s.rows; ++i) {
    const float p = s.at<float>(i, 1);
    if (!(p >= threshold)) continue;
    const float* q = b.ptr<float>(i);
    const double x1 = area.x + q[0] * area.width, y1 = area.y + q[1] * area.height;
    const double x2 = area.x + q[2] * area.width, y2 = area.y + q[3] * area.height;
    if (!(x2 > x1 && y2 > y1)) continue;
    // A square of the same area and centre: its size and place follow the
    // face more closely than the width and height alone (measured on HELEN:
    // the spread of the face's scale about the box's falls from 0.070 to 0.056).
    const double side = std::sqrt((x2 - x1) * (y2 - y1));
    const int n = std::max(1, static_cast<int>(std::lround(side)));
    out.push_back({cv::Rect(static_cast<int>(std::lround(0.5 * (x1 + x2) - 0.5 * side)),
                            static_cast<int>(std::lround(0.5 * (y1 + y2) - 0.5 * side)), n, n),
                   p});
  }
  return out;
}

std::vector<cv::Rect> detection_areas(cv::Size frame, int n) {
  std::vector<cv::Rect> areas{cv::Rect(0, 0, frame.width, frame.height)};
  if (n <= 1) return areas;
  const int w = std::min(frame.width, static_cast<int>(std::ceil(1.25 * frame.width / n)));
  const int h = std::min(frame.height, static_cast<int>(std::ceil(1.25 * frame.height / n)));
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      areas.emplace_back((frame.width - w) * i / (n - 1), (frame.height - h) * j / (n - 1), w, h);
  return areas;
}

CnnFaceDetector::CnnFaceDetector(const DetectorCalibration& settings, const std::string& path)
    : settings_(settings), path_(path) {
  try {
    net_ = cv::dnn::readNetFromONNX(path);
  } catch (const cv::Exception& e) {
    throw DetectorUnavailable("cannot read the face detector network " + path + " (" + e.err + ")");
  }
  if (net_.empty()) throw DetectorUnavailable("cannot read the face detector network " + path);
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  // One pass on a grey picture: checks the outputs are what this detector reads.
  blob_.create(std::vector<int>{1, 3, kInputHeight, kInputWidth}, CV_32F);
  blob_.setTo(0);
  try {
    net_.setInput(blob_, "input");
    net_.forward(outputs_, output_names_);
  } catch (const cv::Exception& e) {
    throw DetectorUnavailable(path + " is not the fr_detect.onnx face detector (" + e.err + ")");
  }
  if (outputs_.size() != 2 || outputs_[0].total() % 2 != 0 || outputs_[1].total() != 2 * outputs_[0].total())
    throw DetectorUnavailable(path + " is not the fr_detect.onnx face detector (unexpected output sizes)");
}

std::vector<Detection> CnnFaceDetector::run(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& area) {
  cv::resize(frame(area), resized_, cv::Size(kInputWidth, kInputHeight), 0, 0, cv::INTER_LINEAR);
  // Planar RGB, (x − 127) / 128, whatever the frame's layout.
  const int plane = kInputWidth * kInputHeight, step = layout.channels;
  float* r = blob_.ptr<float>();
  float* g = r + plane;
  float* b = g + plane;
  for (int y = 0; y < kInputHeight; ++y) {
    const uint8_t* p = resized_.ptr<uint8_t>(y);
    for (int x = 0; x < kInputWidth; ++x, p += step) {
      const int k = y * kInputWidth + x;
      r[k] = (p[layout.r] - 127.0f) * (1.0f / 128);
      g[k] = (p[layout.g] - 127.0f) * (1.0f / 128);
      b[k] = (p[layout.b] - 127.0f) * (1.0f / 128);
    }
  }
  net_.setInput(blob_, "input");
  net_.forward(outputs_, output_names_);
  return decode_face_boxes(outputs_[0], outputs_[1], area, settings_.score_threshold);
}

std::vector<Detection> CnnFaceDetector::detect_scored(const cv::Mat& frame, const PixelLayout& layout) {
  std::vector<Detection> found;
  if (frame.empty()) return found;
  if (frame.type() != CV_8UC(layout.channels))
    throw std::invalid_argument("the face detector needs 8-bit frames of " + std::to_string(layout.channels) +
                                " channels");
  const std::vector<cv::Rect> areas = detection_areas(frame.size(), settings_.tiles);
  for (size_t a = 0; a < areas.size(); ++a) {
    std::vector<Detection> in_area = run(frame, layout, areas[a]);
    if (a > 0) {
      // A tile adds only faces small in it (the whole-frame pass sees the
      // large ones), and none cut by its edge inside the frame.
      const cv::Rect& t = areas[a];
      const int margin = std::max(2, t.width / 50);
      in_area.erase(std::remove_if(in_area.begin(), in_area.end(),
                                   [&](const Detection& d) {
                                     const cv::Rect& b = d.box;
                                     const bool cut = (t.x > 0 && b.x < t.x + margin) ||
                                                      (t.y > 0 && b.y < t.y + margin) ||
                                                      (t.x + t.width < frame.cols && b.br().x > t.br().x - margin) ||
                                                      (t.y + t.height < frame.rows && b.br().y > t.br().y - margin);
                                     return cut || b.width > t.width / 4;
                                   }),
                    in_area.end());
    }
    found.insert(found.end(), in_area.begin(), in_area.end());
  }
  found = suppress_overlaps(found, settings_.overlap_threshold);
  sort_largest_first(found);
  return found;
}

std::vector<cv::Rect> CnnFaceDetector::detect_near(const cv::Mat& frame, const PixelLayout& layout,
                                                   const cv::Rect& region, double face_width) {
  std::vector<cv::Rect> near;
  const cv::Rect area = region & cv::Rect(0, 0, frame.cols, frame.rows);
  if (area.width < 8 || area.height < 8) return near;
  std::vector<Detection> found = suppress_overlaps(run(frame, layout, area), settings_.overlap_threshold);
  sort_largest_first(found);
  for (const auto& d : found)
    if (d.box.width > 0.4 * face_width && d.box.width < 2.5 * face_width) near.push_back(d.box);
  return near;
}

}  // namespace aam
