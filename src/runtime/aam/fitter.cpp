#include "aam/fitter.h"
#include "aam/warp.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace aam {
namespace {

// Margin (in face sizes) of the working region around the start shape: room
// for the fit to move within one frame.
constexpr double kRegionMargin = 0.35;

std::vector<double> widths_of(const FittingData& fd) {
  std::vector<double> w;
  for (const auto& s : fd.stages) w.push_back(s.feature_width);
  w.push_back(fd.quality.feature_width);
  return w;
}

}  // namespace

Shape shape_in_image(const Model& model, const FitState& state) {
  return state.pose.apply(model.shape.instance(state.params));
}

FitState state_of_shape(const Model& model, const Shape& image_shape) {
  const Similarity2 to_ref = alignment_to_reference(model.reference_frame, image_shape);
  FitState s;
  s.pose = to_ref.inverse();
  s.params = model.shape.project(to_ref.apply(image_shape));
  return s;
}

int shrink_factor(double pose_scale, double reference_width, double working_width) {
  const double face = pose_scale * reference_width;
  if (!std::isfinite(face) || face <= 0) return 1;
  return std::max(1, static_cast<int>(std::floor(face / working_width)));
}

Shape extend_outline(const Shape& shape, const std::vector<int>& outline, double margin) {
  if (margin <= 0) return shape;
  Shape out(shape.rows() + static_cast<Eigen::Index>(outline.size()), 2);
  out.topRows(shape.rows()) = shape;
  const Eigen::RowVector2d centre = shape.colwise().mean();
  for (size_t i = 0; i < outline.size(); ++i)
    out.row(shape.rows() + static_cast<Eigen::Index>(i)) = centre + (1.0 + margin) * (shape.row(outline[i]) - centre);
  return out;
}

std::unique_ptr<TextureFrame> feature_frame(const Shape& reference, const LandmarkScheme& scheme, double face_width,
                                            double outline_margin) {
  const Shape extended = extend_outline(reference, scheme.outline, outline_margin);
  const double ref_width = reference.col(0).maxCoeff() - reference.col(0).minCoeff();
  const double extended_width = extended.col(0).maxCoeff() - extended.col(0).minCoeff();
  return std::make_unique<TextureFrame>(extended, delaunay_triangulation(extended), face_width * extended_width / ref_width);
}

FeatureSampler::FeatureSampler(const Model& model, const std::vector<double>& feature_widths, double working_face_width,
                               double outline_margin)
    : model_(model), working_face_width_(working_face_width), outline_margin_(outline_margin) {
  const Shape& ref = model.reference_frame.reference_shape;
  reference_width_ = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
  for (double w : feature_widths) {
    if (!feature_frames_.count(w)) feature_frames_[w] = aam::feature_frame(ref, *model.scheme, w, outline_margin_);
    max_count_ = std::max(max_count_, feature_frames_[w]->pixel_count());
  }
}

const TextureFrame& FeatureSampler::feature_frame(double width) const {
  auto it = feature_frames_.find(width);
  if (it == feature_frames_.end()) throw std::logic_error("no feature frame of that width");
  return *it->second;
}

bool FeatureSampler::prepare(const cv::Mat& frame, const PixelLayout& layout, const FitState& start,
                             WorkingImage& wi) const {
  const cv::Rect roi = region_around(shape_in_image(model_, start), frame.size(), kRegionMargin);
  if (roi.width < 8 || roi.height < 8) return false;
  wi.build(frame, layout, roi, shrink_factor(start.pose.scale, reference_width_, working_face_width_));
  return !wi.empty();
}

bool FeatureSampler::prepare(const ImageView& frame, const FitState& start, WorkingImage& wi) const {
  cv::Mat grey;
  PixelLayout layout;
  frame.grey_source(grey, layout);
  return prepare(grey, layout, start, wi);
}

bool FeatureSampler::sample(WorkingImage& wi, const FitState& state, double feature_width, float* out) const {
  const TextureFrame& tf = feature_frame(feature_width);
  const double face = state.pose.scale * reference_width_ / wi.factor();
  const int wanted = face > 0 ? std::max(0, static_cast<int>(std::lround(std::log2(face / feature_width)))) : 0;
  const int level = wi.prepare(wanted);
  const Shape at = extend_outline(shape_in_image(model_, state), model_.scheme->outline, outline_margin_);
  sample_grey(tf, wi.to_level(at, level), wi.level(level), out);
  Eigen::Map<Eigen::VectorXf> f(out, tf.pixel_count());
  f.array() -= f.mean();
  const float sd = std::sqrt(f.squaredNorm() / static_cast<float>(f.size()));
  if (!(sd > 0.5f)) {  // less than half a grey level of contrast: nothing to fit
    f.setZero();
    return false;
  }
  f /= sd;
  return true;
}

void apply_update(const Eigen::VectorXf& delta, const Eigen::VectorXd& limits, FitState& state) {
  if (!delta.allFinite()) return;
  state.pose = state.pose.compose(similarity_from_params(delta.head<4>().cast<double>()));
  state.params += delta.tail(delta.size() - 4).cast<double>();
  state.params = state.params.cwiseMax(-limits).cwiseMin(limits);
}

double quality_of_features(const QualityModel& q, const Eigen::Ref<const Eigen::VectorXf>& f) {
  QualityBuffers buffers;
  return quality_of_features(q, f, buffers);
}

double quality_of_features(const QualityModel& q, const Eigen::Ref<const Eigen::VectorXf>& f,
                           QualityBuffers& buffers) {
  buffers.centred = f - q.mean;
  buffers.coeffs.noalias() = q.basis.transpose() * buffers.centred;
  buffers.reconstruction.noalias() = q.basis * buffers.coeffs;
  const double residual = (buffers.centred - buffers.reconstruction).squaredNorm();
  return std::clamp(1.0 - residual / static_cast<double>(f.size()), 0.0, 1.0);
}

Fitter::Fitter(std::shared_ptr<const Model> model)
    : model_(model ? std::move(model) : throw std::invalid_argument("no model")),
      sampler_(*model_,
               model_->fitting ? widths_of(*model_->fitting)
                               : throw std::invalid_argument("the model has no fitting data (train it with aamtool train)"),
               model_->fitting->working_face_width, model_->fitting->outline_margin) {
  const FittingData& fd = *model_->fitting;
  for (const auto& s : fd.stages)
    if (s.weights.rows() != 4 + model_->shape.modes() || s.weights.cols() != sampler_.count(s.feature_width) + 1)
      throw std::invalid_argument("a fitting stage does not match the model's shape modes or its frame");
  if (fd.quality.mean.size() != sampler_.count(fd.quality.feature_width) ||
      fd.quality.basis.rows() != fd.quality.mean.size())
    throw std::invalid_argument("the fit-quality model does not match its frame");
  feature_.resize(sampler_.max_count());
  limits_ = fd.shape_limit * model_->shape.variances.cwiseSqrt();
}

void regression_update(const RegressionStage& stage, const Eigen::Ref<const Eigen::VectorXf>& features,
                       Eigen::VectorXf& delta) {
  const Eigen::Index n = stage.weights.cols() - 1;
  delta.noalias() = stage.weights.leftCols(n) * features.head(n);
  delta += stage.weights.col(n);
}

void run_stages(const FeatureSampler& sampler, const std::vector<RegressionStage>& stages,
                const Eigen::VectorXd& limits, WorkingImage& wi, FitState& state, Eigen::VectorXf& features,
                Eigen::VectorXf& delta, int first, int last) {
  if (last < 0 || last > static_cast<int>(stages.size())) last = static_cast<int>(stages.size());
  for (int s = first; s < last; ++s) {
    sampler.sample(wi, state, stages[s].feature_width, features.data());
    regression_update(stages[s], features, delta);
    apply_update(delta, limits, state);
  }
}

void Fitter::run(WorkingImage& wi, FitState& state, int first, int last) {
  run_stages(sampler_, model_->fitting->stages, limits_, wi, state, feature_, delta_, first, last);
}

double Fitter::quality(WorkingImage& wi, const FitState& state) {
  const QualityModel& q = model_->fitting->quality;
  const int n = sampler_.count(q.feature_width);
  if (!sampler_.sample(wi, state, q.feature_width, feature_.data())) return 0.0;
  return quality_of_features(q, feature_.head(n), quality_buffers_);
}

}  // namespace aam
