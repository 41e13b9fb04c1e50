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

Eigen::Vector2d eye_axis(const Shape& shape, int corner_a, int corner_b) {
  const Eigen::Vector2d along = (shape.row(corner_b) - shape.row(corner_a)).transpose();
  const double length = along.norm();
  return length > 0 ? Eigen::Vector2d(along / length) : Eigen::Vector2d(1, 0);
}

Eigen::Vector2d lid_normal(const Eigen::Vector2d& axis) {
  const Eigen::Vector2d n(-axis.y(), axis.x());
  return n.y() < 0 ? Eigen::Vector2d(-n) : n;
}

double lid_gap(const Shape& shape, const int* upper, const int* lower, size_t count, int corner_a, int corner_b) {
  const Eigen::Vector2d along = (shape.row(corner_b) - shape.row(corner_a)).transpose();
  const double length = along.norm();
  if (count == 0 || !(length > 0)) return 0;
  const Eigen::Vector2d down = lid_normal(along / length);
  double sum = 0;
  for (size_t k = 0; k < count; ++k) sum += (shape.row(lower[k]) - shape.row(upper[k])).dot(down.transpose());
  return sum / static_cast<double>(count);
}

double eyes_opening(const Shape& shape, const EyelidPoints& lids) {
  const double span = eye_span(shape, lids);
  if (!(span > 0)) return 0;
  double sum = 0;
  for (size_t eye = 0; eye < kEyelidPoints; eye += 4) {
    // eyelid_points' order: the two upper-lid points, then the lower-lid
    // points facing them in reverse.
    const int upper[2] = {lids[eye].point, lids[eye + 1].point};
    const int lower[2] = {lids[eye + 3].point, lids[eye + 2].point};
    sum += lid_gap(shape, upper, lower, 2, lids[eye].corner_a, lids[eye].corner_b);
  }
  return sum / 2 / span;
}

bool EyeRegion::build(const cv::Mat& grey, const PixelLayout& layout, const Shape& landmarks,
                      const EyelidPoints& lids) {
  const double span = eye_span(landmarks, lids);
  if (!std::isfinite(span) || span < 8) return false;
  // Every sample of every stage lies within (normal + stage ranges +
  // lateral) samples of the eye's points: a quarter of the span is more.
  double x0 = landmarks(lids[0].point, 0), x1 = x0, y0 = landmarks(lids[0].point, 1), y1 = y0;
  for (const EyelidPoint& l : lids)
    for (int i : {l.point, l.corner_a, l.corner_b}) {
      if (!landmarks.row(i).allFinite()) return false;
      x0 = std::min(x0, landmarks(i, 0)), x1 = std::max(x1, landmarks(i, 0));
      y0 = std::min(y0, landmarks(i, 1)), y1 = std::max(y1, landmarks(i, 1));
    }
  const double grow = 0.25 * span;
  // Points far outside any frame (a diverged fit) would overflow the box.
  constexpr double kFar = 1 << 20;
  if (!(x0 > -kFar && y0 > -kFar && x1 < kFar && y1 < kFar)) return false;
  const cv::Rect frame(0, 0, grey.cols, grey.rows);
  const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(std::floor(x0 - grow)), static_cast<int>(std::floor(y0 - grow))),
                                cv::Point(static_cast<int>(std::ceil(x1 + grow)) + 1, static_cast<int>(std::ceil(y1 + grow)) + 1)) &
                       frame;
  factor_ = std::max(1, static_cast<int>(std::floor(span / L::shrink_unit)));
  if (roi.width < 4 * factor_ || roi.height < 4 * factor_) return false;
  origin_ = roi.tl();
  span_ = span;
  shrink_to_grey(grey, layout, roi, factor_, shrunk_);
  // Blurred into floats in one pass (cv::GaussianBlur's kernel and border,
  // without a float copy first).
  const double sigma = std::max(0.3, 0.5 * L::spacing * span / factor_);
  const int size = std::max(3, cvRound(sigma * 8 + 1) | 1);
  if (kernel_.rows != size || kernel_sigma_ != sigma) {
    kernel_ = cv::getGaussianKernel(size, sigma, CV_32F);
    kernel_sigma_ = sigma;
  }
  cv::sepFilter2D(shrunk_, blurred_, CV_32F, kernel_, kernel_, cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
  return true;
}

float EyeRegion::at(double x, double y) const {
  x = std::min(std::max(x, 0.0), blurred_.cols - 1.001);
  y = std::min(std::max(y, 0.0), blurred_.rows - 1.001);
  return at_inside(x, y);
}

float EyeRegion::at_inside(double x, double y) const {
  const int ix = static_cast<int>(x), iy = static_cast<int>(y);
  const float fx = static_cast<float>(x - ix), fy = static_cast<float>(y - iy);
  const float* r0 = blurred_.ptr<float>(iy) + ix;
  const float* r1 = r0 + blurred_.step1();
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

void EyeRegion::features(const Shape& landmarks, const EyelidPoint& lid, float* out, Eigen::Vector2d& normal,
                         double& spacing) const {
  const Eigen::Vector2d along = eye_axis(landmarks, lid);
  normal = lid_normal(along);
  // Spaced by the span of both eyes, not this eye's own width, so that a
  // turned head's nearer and farther eye are sampled alike.
  spacing = this->spacing();
  features_at(landmarks.row(lid.point).transpose(), along, spacing, out);
}

void EyeRegion::features_at(const Eigen::Vector2d& centre, const Eigen::Vector2d& along, double spacing,
                            float* out) const {
  // In the shrunk region's coordinates (a shrunk pixel is the mean of a
  // factor × factor block): the grid's first sample, and its steps along
  // and across the lid.
  const Eigen::Vector2d normal = lid_normal(along);
  const Eigen::Vector2d origin(origin_.x - 0.5, origin_.y - 0.5);
  const Eigen::Vector2d across = normal * (spacing / factor_);
  const Eigen::Vector2d sideways = along * (L::lateral_spread * spacing / factor_);
  const Eigen::Vector2d first = (centre - origin) / factor_ - Eigen::Vector2d(0.5, 0.5) -
                                L::lateral_samples * sideways - L::normal_samples * across;
  // Samples are read without clamping where the whole grid lies inside
  // (every frame but one at the image's edge): its corners say.
  bool inside = true;
  for (int a : {0, 2 * L::lateral_samples})
    for (int b : {0, 2 * L::normal_samples}) {
      const Eigen::Vector2d q = first + a * sideways + b * across;
      inside = inside && q.x() >= 0 && q.y() >= 0 && q.x() <= blurred_.cols - 1.001 && q.y() <= blurred_.rows - 1.001;
    }
  float* f = out;
  double sum = 0;
  for (int a = 0; a <= 2 * L::lateral_samples; ++a) {
    const Eigen::Vector2d line = first + a * sideways;
    float previous = 0;
    for (int b = 0; b <= 2 * L::normal_samples; ++b) {
      const Eigen::Vector2d q = line + b * across;
      const float v = inside ? at_inside(q.x(), q.y()) : at(q.x(), q.y());
      if (b > 0) {
        *f = v - previous;
        sum += std::abs(*f++);
      }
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
