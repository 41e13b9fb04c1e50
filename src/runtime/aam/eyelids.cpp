#include "aam/eyelids.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aam/working_image.h"

namespace aam {

bool eyelid_points(const LandmarkScheme& scheme, EyelidPoints& out) {
  size_t k = 0;
  for (const char* name : {"right_eye", "left_eye"}) {
    const LandmarkGroup* eye = scheme.group(name);
    if (!eye || !eye->closed || eye->points.size() != 6) return false;
    const std::vector<int>& p = eye->points;
    // Corner, upper lid (two), corner, lower lid (two).
    for (int i : {1, 2, 4, 5}) out[k++] = {p[static_cast<size_t>(i)], p[0], p[3]};
  }
  return true;
}

namespace {

using L = EyelidLayout;

// The outer eye-corner distance: the eyes' scale, for the sample spacing.
double eye_span(const Shape& s, const EyelidPoints& lids) {
  return (s.row(lids[0].corner_a) - s.row(lids[kEyelidPoints - 1].corner_b)).norm();
}

}  // namespace

bool EyeRegion::build(const cv::Mat& grey, const PixelLayout& layout, const Shape& landmarks,
                      const EyelidPoints& lids) {
  const double span = eye_span(landmarks, lids);
  if (!std::isfinite(span) || span < 8) return false;
  // Every sample of every stage lies within (normal + stage ranges +
  // lateral) samples of the eye's points: a quarter of the span is more.
  double x0 = landmarks(lids[0].point, 0), x1 = x0, y0 = landmarks(lids[0].point, 1), y1 = y0;
  for (const EyelidPoint& l : lids)
    for (int i : {l.point, l.corner_a, l.corner_b}) {
      x0 = std::min(x0, landmarks(i, 0)), x1 = std::max(x1, landmarks(i, 0));
      y0 = std::min(y0, landmarks(i, 1)), y1 = std::max(y1, landmarks(i, 1));
    }
  const double grow = 0.25 * span;
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(std::floor(x0 - grow)), static_cast<int>(std::floor(y0 - grow))),
                                cv::Point(static_cast<int>(std::ceil(x1 + grow)) + 1, static_cast<int>(std::ceil(y1 + grow)) + 1)) &
                       frame;
  factor_ = std::max(1, static_cast<int>(std::floor(span / L::shrink_unit)));
  if (roi.width < 4 * factor_ || roi.height < 4 * factor_) return false;
  origin_ = roi.tl();
  span_ = span;
  shrink_to_grey(grey, layout, roi, factor_, shrunk_);
  shrunk_.convertTo(blurred_, CV_32F);
  const double sigma = std::max(0.3, 0.5 * L::spacing * span / factor_);
  cv::GaussianBlur(blurred_, blurred_, cv::Size(0, 0), sigma);
  return true;
}

float EyeRegion::at(double x, double y) const {
  // Image coordinates → the shrunk region's (a shrunk pixel is the mean of a
  // factor × factor block).
  x = (x - origin_.x + 0.5) / factor_ - 0.5;
  y = (y - origin_.y + 0.5) / factor_ - 0.5;
  x = std::min(std::max(x, 0.0), blurred_.cols - 1.001);
  y = std::min(std::max(y, 0.0), blurred_.rows - 1.001);
  const int ix = static_cast<int>(x), iy = static_cast<int>(y);
  const float fx = static_cast<float>(x - ix), fy = static_cast<float>(y - iy);
  const float* r0 = blurred_.ptr<float>(iy) + ix;
  const float* r1 = blurred_.ptr<float>(iy + 1) + ix;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

namespace {

Eigen::Vector2d normal_of(const Eigen::Vector2d& along) {
  const Eigen::Vector2d n(-along.y(), along.x());
  return n.y() < 0 ? Eigen::Vector2d(-n) : n;  // down the face, whichever eye
}

}  // namespace

void EyeRegion::features(const Shape& landmarks, const EyelidPoint& lid, float* out, Eigen::Vector2d& normal,
                         double& spacing) const {
  Eigen::Vector2d along = (landmarks.row(lid.corner_b) - landmarks.row(lid.corner_a)).transpose();
  const double length = along.norm();
  along = length > 0 ? Eigen::Vector2d(along / length) : Eigen::Vector2d(1, 0);
  normal = normal_of(along);
  // Spaced by the span of both eyes, not this eye's own width, so that a
  // turned head's nearer and farther eye are sampled alike.
  spacing = this->spacing();
  features_at(landmarks.row(lid.point).transpose(), along, spacing, out);
}

void EyeRegion::features_at(const Eigen::Vector2d& centre, const Eigen::Vector2d& along, double spacing,
                            float* out) const {
  const Eigen::Vector2d normal = normal_of(along);
  float* f = out;
  double sum = 0;
  for (int a = -L::lateral_samples; a <= L::lateral_samples; ++a) {
    const Eigen::Vector2d line = centre + along * (a * L::lateral_spread * spacing);
    Eigen::Vector2d q = line - normal * (L::normal_samples * spacing);
    float previous = at(q.x(), q.y());
    for (int b = 1 - L::normal_samples; b <= L::normal_samples; ++b) {
      q = line + normal * (b * spacing);
      const float v = at(q.x(), q.y());
      *f = v - previous;
      sum += std::abs(*f++);
      previous = v;
    }
  }
  // Unit absolute sum: the lid's contrast does not count, only its profile.
  if (sum > 1e-9)
    for (float* g = out; g != f; ++g) *g = static_cast<float>(*g / sum);
}

EyelidRefiner::EyelidRefiner(const EyelidModel& model, const LandmarkScheme& scheme) : model_(&model) {
  enabled_ = !model.empty() && eyelid_points(scheme, lids_);
  features_.resize(L::features + 1);
  if (enabled_)
    for (const auto& stage : model.stages)
      if (stage.weights.rows() != kEyelidPoints || stage.weights.cols() != L::features + 1)
        throw std::invalid_argument("eyelid regression of the wrong size");
}


bool EyelidRefiner::refine(const ImageView& frame, Shape& landmarks) {
  if (!enabled_) return false;
  frame.grey_source(grey_, layout_);
  return refine(grey_, layout_, landmarks);
}

bool EyelidRefiner::refine(const cv::Mat& grey, const PixelLayout& layout, Shape& landmarks) {
  if (!enabled_ || landmarks.rows() == 0 || !region_.build(grey, layout, landmarks, lids_)) return false;
  Eigen::Vector2d normal;
  double spacing = 0;
  for (const EyelidModel::Stage& stage : model_->stages)
    for (int k = 0; k < kEyelidPoints; ++k) {
      const EyelidPoint& lid = lids_[static_cast<size_t>(k)];
      region_.features(landmarks, lid, features_.data(), normal, spacing);
      features_(L::features) = 1;
      const double step = std::clamp(static_cast<double>(stage.weights.row(k).dot(features_)), -stage.range, stage.range);
      landmarks.row(lid.point) += (step * spacing) * normal.transpose();
    }
  return true;
}

}  // namespace aam
