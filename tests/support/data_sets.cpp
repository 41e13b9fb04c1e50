#include "data_sets.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "aam/dataset.h"
#include "aam/landmark_io.h"
#include "aam/training_pipeline.h"

namespace testing_support {

std::vector<aam::TrainingImage> load_annotated(const std::string& images, const std::string& annotations,
                                               const aam::LandmarkScheme& scheme) {
  std::vector<aam::TrainingImage> out;
  for (const auto& a : aam::list_dataset(images, annotations).annotated) {
    int w = 0, h = 0;
    if (scheme.file_format == aam::PointFileFormat::Asf) {
      const cv::Mat img = cv::imread(a.image);
      w = img.cols, h = img.rows;
    }
    out.push_back({a.image, aam::read_landmarks(a.annotation, scheme, w, h)});
  }
  if (out.empty()) throw std::runtime_error(images + ": no annotated images");
  return out;
}

aam::Model train_tracking_model(const aam::LandmarkScheme& scheme, const std::vector<aam::TrainingImage>& images,
                                const aam::FitterTrainingOptions& fitting, int shape_modes, bool mirror) {
  aam::ModelTrainingOptions o;
  o.appearance.mirror = mirror;
  o.appearance.texture_modes = aam::ModeSelection{60, 0.98};
  o.fitter = fitting;
  o.fitter.mirror = mirror;
  o.choose_shape_modes = shape_modes <= 0;
  if (shape_modes > 0) o.appearance.shape_modes = aam::ModeSelection::count(shape_modes);
  return aam::train_model(scheme, images, o).model;
}

SequenceResult track_sequence(aam::Tracker& tracker, const std::vector<aam::TrainingImage>& frames) {
  SequenceResult r;
  const aam::LandmarkScheme& scheme = *tracker.model().scheme;
  for (const auto& f : frames) {
    const cv::Mat img = cv::imread(f.image_path, cv::IMREAD_COLOR);
    if (img.empty()) throw std::runtime_error(f.image_path + ": cannot read");
    const bool was_tracking = tracker.tracking();
    const auto t0 = std::chrono::steady_clock::now();
    const aam::TrackResult& t = tracker.track(img, aam::PixelLayout::bgr());
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++r.frames;
    if (t.fit_ms > 0) r.fit_ms.push_back(t.fit_ms);
    if (t.detect_ms > 0) r.detect_ms.push_back(t.detect_ms);
    if (was_tracking && t.tracked && t.detect_ms == 0) r.step_ms.push_back(ms);
    if (t.tracked)
      r.errors.push_back(aam::normalised_error(scheme, t.landmarks, f.shape));
    else
      ++r.lost;
  }
  return r;
}

StillsResult fit_stills(aam::Tracker& tracker, const std::vector<aam::TrainingImage>& stills) {
  StillsResult r;
  const aam::Model& model = tracker.model();
  for (const auto& im : stills) {
    const cv::Mat img = cv::imread(im.image_path, cv::IMREAD_COLOR);
    if (img.empty()) throw std::runtime_error(im.image_path + ": cannot read");
    const auto boxes = tracker.detector().detect(img, aam::PixelLayout::bgr());
    const cv::Rect* box = aam::box_of_face(boxes, im.shape);
    if (!box) {
      ++r.misses;
      r.per_image.push_back(-1);
      continue;
    }
    const aam::TrackResult& t = tracker.fit_box(img, aam::PixelLayout::bgr(), *box);
    r.errors.push_back(aam::normalised_error(*model.scheme, aam::shape_in_image(model, t.state), im.shape));
    r.per_image.push_back(r.errors.back());
  }
  return r;
}

double head_yaw_degrees(const aam::Shape& s, cv::Size size) {
  if (s.rows() != 68) throw std::invalid_argument("head yaw needs 68 iBUG points");
  // A generic head, in millimetre-like units, y up, z towards the camera.
  const std::vector<cv::Point3d> head{{0, 0, 0},        {0, -330, -65},     {-225, 170, -135},
                                      {225, 170, -135}, {-150, -150, -125}, {150, -150, -125}};
  std::vector<cv::Point2d> image;
  for (int k : {30, 8, 36, 45, 48, 54}) image.emplace_back(s(k, 0), s(k, 1));
  const double f = size.width;
  const cv::Matx33d camera(f, 0, 0.5 * size.width, 0, f, 0.5 * size.height, 0, 0, 1);
  cv::Vec3d rotation, translation;
  cv::solvePnP(head, image, camera, cv::noArray(), rotation, translation);
  cv::Matx33d r;
  cv::Rodrigues(rotation, r);
  return std::asin(std::clamp(-r(2, 0), -1.0, 1.0)) * 180 / M_PI;
}

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / v.size();
}

}  // namespace testing_support
