// Eyelid refinement (docs/method.md, "Eyelids"): after the cascade, each
// eyelid point is moved across its lid by a learnt linear regression on grey
// gradients sampled across the lid. The cascade sees the whole face in one
// feature frame, where an eyelid moves by under a pixel; its regression
// learns the lids' motion as noise and keeps them near the mean (on the
// webcam clip the shipped generic model's eye opening follows dlib's at
// 0.27, slope 0.20). A regression of each lid point's own profile, at the
// image's own resolution, follows them at 0.89 (docs/results.md, "Eyelids").
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "aam/image_view.h"
#include "aam/scheme.h"
#include "aam/shape.h"

namespace aam {

// An eyelid point and the corners of its eye: the point moves along the
// normal of the corner-to-corner axis.
struct EyelidPoint {
  int point = 0;
  int corner_a = 0, corner_b = 0;
};
constexpr int kEyelidPoints = 8;
using EyelidPoints = std::array<EyelidPoint, kEyelidPoints>;

// The eyelid points of a scheme whose eyes are 6-point contours (corner, two
// upper-lid points, corner, two lower-lid points, as iBUG 68's): false for
// a scheme without them. Per eye: its two upper-lid points, then the two
// lower-lid points facing them in reverse order (out[2] faces out[1],
// out[3] faces out[0]).
bool eyelid_points(const LandmarkScheme& scheme, EyelidPoints& out);

// The unit axis from an eye's corner a to its corner b in `shape`, or (1, 0)
// where they coincide.
Eigen::Vector2d eye_axis(const Shape& shape, int corner_a, int corner_b);
inline Eigen::Vector2d eye_axis(const Shape& shape, const EyelidPoint& lid) {
  return eye_axis(shape, lid.corner_a, lid.corner_b);
}
// The direction an eyelid moves in: `axis` (a unit vector) turned a quarter
// towards the bottom of the image, whichever eye it belongs to.
Eigen::Vector2d lid_normal(const Eigen::Vector2d& axis);
// How open one eye of `shape` is, in the shape's own units: the mean
// distance along the lid normal of its corner_a-to-corner_b axis from each
// of the `count` upper-lid points down to the lower-lid point facing it
// (`lower` in the same order); negative where the lids have crossed, 0
// where the corners coincide.
double lid_gap(const Shape& shape, const int* upper, const int* lower, size_t count, int corner_a, int corner_b);
// How open the eyes of `shape` are: both eyes' lid_gap averaged, over the
// outer eye-corner distance (0 for a shape whose eye corners coincide).
double eyes_opening(const Shape& shape, const EyelidPoints& lids);

// How the features are sampled (fixed: a model stores them to be checked).
// Samples are `spacing` of the outer eye-corner distance apart; across the
// lid 2·normal_samples + 1 of them, their differences (the gradient across
// the lid), at 2·lateral_samples + 1 positions along it, `lateral_spread`
// samples apart. The image is first shrunk by the whole factor
// ⌊w / shrink_unit⌋ (at least 1) of the outer eye-corner distance w, so that
// it is 64 to 128 pixels there, and blurred by half a sample (at least 0.3
// pixels).
struct EyelidLayout {
  static constexpr double spacing = 0.01;
  static constexpr int normal_samples = 10;
  static constexpr int lateral_samples = 2;
  static constexpr double lateral_spread = 1.5;
  static constexpr double shrink_unit = 64;
  static constexpr int features = (2 * lateral_samples + 1) * 2 * normal_samples;
};

// The learnt regressions: each stage moves every eyelid point by
// w·[f; 1] samples across its lid, at most `range` samples.
struct EyelidModel {
  struct Stage {
    double range = 0;
    Eigen::MatrixXf weights;  // kEyelidPoints × (EyelidLayout::features + 1); the last column is the bias
  };
  std::vector<Stage> stages;
  bool empty() const { return stages.empty(); }
};

// The grey region around a face's eyes, shrunk and blurred as the features
// need it, and the features sampled in it.
class EyeRegion {
 public:
  // From a frame's grey (ImageView::grey_source) around `landmarks`' eyes;
  // false if they lie outside the frame or are too small to sample.
  bool build(const cv::Mat& grey, const PixelLayout& layout, const Shape& landmarks, const EyelidPoints& lids);
  // The features of `lid` at `landmarks` (EyelidLayout::features values,
  // normalised to unit absolute sum), and the unit normal it moves along
  // (image coordinates, pointing down the face) and the sample spacing in
  // pixels.
  void features(const Shape& landmarks, const EyelidPoint& lid, float* out, Eigen::Vector2d& normal,
                double& spacing) const;
  // The same about any point, along any axis, at any spacing (training
  // samples them off the true lid); the normal is the axis turned a quarter
  // towards the image's bottom.
  void features_at(const Eigen::Vector2d& centre, const Eigen::Vector2d& along, double spacing, float* out) const;
  // The sample spacing (pixels) of the eyes the region was built for.
  double spacing() const { return EyelidLayout::spacing * span_; }

 private:
  // Bilinear, in the shrunk region's coordinates: clamped to it, or for a
  // point known to be inside.
  float at(double x, double y) const;
  float at_inside(double x, double y) const;

  cv::Mat shrunk_, blurred_;
  cv::Mat kernel_;  // the blur's, kept while its sigma stays
  double kernel_sigma_ = 0;
  cv::Point origin_;
  int factor_ = 1;
  double span_ = 0;  // outer eye-corner distance, image pixels
};

// Applies a model's eyelid regressions to fitted landmarks.
class EyelidRefiner {
 public:
  // Does nothing (enabled() false) for an empty model or a scheme without
  // 6-point eyes; throws std::invalid_argument for regressions of the wrong
  // size. Keeps a reference to `model`.
  EyelidRefiner(const EyelidModel& model, const LandmarkScheme& scheme);
  bool enabled() const { return enabled_; }
  // Moves the eyelid points of `landmarks` (image coordinates); false, with
  // `landmarks` as they were, where the eyes cannot be sampled.
  bool refine(const ImageView& frame, Shape& landmarks);
  bool refine(const cv::Mat& grey, const PixelLayout& layout, Shape& landmarks);

 private:
  const EyelidModel* model_ = nullptr;
  EyelidPoints lids_{};
  bool enabled_ = false;
  EyeRegion region_;
  cv::Mat grey_;  // a header on the frame's grey source
  PixelLayout layout_;
  Eigen::VectorXf features_;
};

}  // namespace aam
