// Discriminative-iterative AAM fitting: the learnt regression cascade applied
// to an image (docs/method.md, section 4, "Fitting"). The model holds the
// learnt data; the classes here hold only what is derived from it and per-fit
// buffers.
#pragma once

#include <map>
#include <memory>
#include <tuple>
#include <vector>

#include "aam/image_view.h"
#include "aam/model.h"
#include "aam/working_image.h"

namespace aam {

// Where the model is on the image: pose (reference frame → image) and shape
// parameters. The shape is pose(s̄ + Φ p).
struct FitState {
  Similarity2 pose;
  Eigen::VectorXd params;
};

Shape shape_in_image(const Model& model, const FitState& state);
// Pose and parameters of a shape given in image coordinates.
FitState state_of_shape(const Model& model, const Shape& image_shape);

// The whole factor that shrinks a face of this pose to about `working_width`
// pixels (between 1 and 2 times it).
int shrink_factor(double pose_scale, double reference_width, double working_width);

// The shape with a ring of points around it: its outline pushed out from the
// centre by `margin` (a fraction of each point's distance), so that fitting
// features see the edge of the face and not only its inside.
Shape extend_outline(const Shape& shape, const std::vector<int>& outline, double margin);

// The frame fitting features are sampled in: the extended reference shape,
// scaled so that the face itself is `face_width` pixels wide.
std::unique_ptr<TextureFrame> make_feature_frame(const Shape& reference, const LandmarkScheme& scheme, double face_width,
                                                 double outline_margin);

// Where each pixel of a feature frame puts its gradient in the cells of a
// FeatureKind::Gradient feature (fitting_data.h): its neighbours in the frame,
// and the four cells nearest it with their weights.
class GradientLayout {
 public:
  GradientLayout(const TextureFrame& frame, int cell, int bins);
  int cell_count() const { return cell_count_; }
  int bins() const { return bins_; }
  int count() const { return cell_count_ * bins_; }
  // The histograms of the grey values `grey` (one per frame pixel) into
  // `out` (count() values, not normalised); `scratch` is resized as needed.
  void histograms(const float* grey, float* out, std::vector<float>& scratch) const;

 private:
  // Kept apart (not one struct per pixel) so that the gradient arithmetic
  // between gathering the neighbours and spreading into the cells runs on
  // whole runs of pixels at once, in SIMD lanes.
  struct Neighbours {
    std::vector<int> left, right, up, down;  // pixel indices (the pixel itself where there is none)
  };
  struct Spread {
    int cells[4];  // feature cell indices (cell_count_: a cell left out)
    float weights[4];
  };
  Neighbours neighbours_;
  std::vector<Spread> spread_;
  int cell_count_ = 0;
  int bins_ = 8;
};

// Fitting features (FeatureSpec): grey values sampled at a shape in a texture
// frame of the extended shape whose face is a given width, from the pyramid
// level of the working image where the face is closest to that width, and
// what is made of them.
class FeatureSampler {
 public:
  // Samples grey features at each of `feature_widths`, and also the gradient
  // features of `specs` at each of them.
  FeatureSampler(const Model& model, const std::vector<double>& feature_widths, double working_face_width,
                 double outline_margin, const std::vector<FeatureSpec>& specs = {});

  // The working image for a fit starting at `start`: the region around the
  // start shape, in grey, shrunk so the face is about the working width.
  // Returns false if the region misses the frame.
  bool prepare(const cv::Mat& frame, const PixelLayout& layout, const FitState& start, WorkingImage& wi) const;
  // The same on any frame: its grey (on Y'CbCr, its luma plane as it is).
  bool prepare(const ImageView& frame, const FitState& start, WorkingImage& wi) const;

  // Grey features at `state`; false (and zeros) where the image is flat.
  bool sample(WorkingImage& wi, const FitState& state, double feature_width, float* out) const;
  // Features of `spec` at `state`; false (and zeros) where the image is flat.
  bool sample(WorkingImage& wi, const FitState& state, double feature_width, const FeatureSpec& spec,
              float* out) const;
  int count(double feature_width) const { return feature_frame(feature_width).pixel_count(); }
  int count(double feature_width, const FeatureSpec& spec) const;
  int max_count() const { return max_count_; }
  // The feature frame of a stage (or the quality model) of this width.
  const TextureFrame& feature_frame(double width) const;
  double reference_width() const { return reference_width_; }

 private:
  const GradientLayout& gradient_layout(double width, const FeatureSpec& spec) const;

  const Model& model_;
  std::map<double, std::unique_ptr<TextureFrame>> feature_frames_;
  std::map<std::tuple<double, int, int>, std::unique_ptr<GradientLayout>> gradient_layouts_;
  double reference_width_ = 1;
  double working_face_width_ = 80;
  double outline_margin_ = 0;
  int max_count_ = 0;
};

// The number of features of `spec` in a frame (fitting_data.h), without
// building a sampler; for checking stored stages.
int feature_count(const TextureFrame& frame, const FeatureSpec& spec);

// Buffers of quality_of_features, kept from frame to frame.
struct QualityBuffers {
  Eigen::VectorXf centred, coeffs, reconstruction;
};

// Runs a model's learnt cascade and measures fit quality.
class Fitter {
 public:
  // Throws std::invalid_argument if the model has no (consistent) fitting data.
  explicit Fitter(std::shared_ptr<const Model> model);

  const Model& model() const { return *model_; }
  const FeatureSampler& sampler() const { return sampler_; }

  bool prepare(const cv::Mat& frame, const PixelLayout& layout, const FitState& start, WorkingImage& wi) const {
    return sampler_.prepare(frame, layout, start, wi);
  }
  bool prepare(const ImageView& frame, const FitState& start, WorkingImage& wi) const {
    return sampler_.prepare(frame, start, wi);
  }

  // Runs stages [first, last) of the cascade (all by default) from `state`.
  void run(WorkingImage& wi, FitState& state, int first = 0, int last = -1);
  // Fit quality in [0, 1] at `state` (see QualityModel).
  double quality(WorkingImage& wi, const FitState& state);

 private:
  std::shared_ptr<const Model> model_;
  FeatureSampler sampler_;
  Eigen::VectorXd limits_;
  Eigen::VectorXf feature_, delta_;
  QualityBuffers quality_buffers_;
};

// One regression step: features → update of `state` (pose composed, shape
// parameters added and kept within ±limits).
void apply_update(const Eigen::VectorXf& delta, const Eigen::VectorXd& limits, FitState& state);

// A stage's parameter update for features sampled at its frame width,
// W [f; 1], into `delta` (allocated only the first time).
void regression_update(const RegressionStage& stage, const Eigen::Ref<const Eigen::VectorXf>& features,
                       Eigen::VectorXf& delta);

// Stages [first, last) of a cascade from `state`: sample, regress, update.
// `features` must hold sampler.max_count() values.
void run_stages(const FeatureSampler& sampler, const std::vector<RegressionStage>& stages,
                const Eigen::VectorXd& limits, WorkingImage& wi, FitState& state, Eigen::VectorXf& features,
                Eigen::VectorXf& delta, int first, int last);

// Fit quality of features under a quality model, in [0, 1].
double quality_of_features(const QualityModel& q, const Eigen::Ref<const Eigen::VectorXf>& features);
// The same with buffers kept from call to call (no allocation per frame).
double quality_of_features(const QualityModel& q, const Eigen::Ref<const Eigen::VectorXf>& features,
                           QualityBuffers& buffers);

}  // namespace aam
