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

// The gradient features a model's stages use (none without fitting data).
std::vector<FeatureSpec> specs_of(const Model& model) {
  std::vector<FeatureSpec> specs;
  if (!model.fitting) return specs;
  for (const auto& s : model.fitting->stages)
    if (s.features.has_gradient() && std::find(specs.begin(), specs.end(), s.features) == specs.end())
      specs.push_back(s.features);
  return specs;
}

// Zero mean and unit variance; false (and zeros) where the spread is under
// `least_sd`.
bool standardise(float* v, int n, float least_sd) {
  Eigen::Map<Eigen::VectorXf> f(v, n);
  f.array() -= f.mean();
  const float sd = std::sqrt(f.squaredNorm() / static_cast<float>(std::max(n, 1)));
  if (!(sd > least_sd)) {
    f.setZero();
    return false;
  }
  f /= sd;
  return true;
}

// Grey values under this spread (half a grey level) have nothing to fit.
constexpr float kLeastGreySd = 0.5f;
// Gradient histograms whose spread is under this are treated as flat.
constexpr float kLeastGradientSd = 1e-3f;
// A cell is kept when the face covers at least this share of it.
constexpr double kLeastCellCover = 0.5;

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

std::unique_ptr<TextureFrame> make_feature_frame(const Shape& reference, const LandmarkScheme& scheme, double face_width,
                                                 double outline_margin) {
  const Shape extended = extend_outline(reference, scheme.outline, outline_margin);
  const double ref_width = reference.col(0).maxCoeff() - reference.col(0).minCoeff();
  const double extended_width = extended.col(0).maxCoeff() - extended.col(0).minCoeff();
  return std::make_unique<TextureFrame>(extended, delaunay_triangulation(extended), face_width * extended_width / ref_width);
}

GradientLayout::GradientLayout(const TextureFrame& frame, int cell, int bins) : bins_(bins) {
  if (cell < kMinFeatureCell || cell > kMaxFeatureCell || bins < kMinFeatureBins || bins > kMaxFeatureBins)
    throw std::invalid_argument("gradient feature cells of 1 to 16 pixels and 2 to 36 bins");
  const int w = frame.width(), h = frame.height();
  const int cx = (w + cell - 1) / cell, cy = (h + cell - 1) / cell;
  // Where a frame position's grey comes from: an inside pixel, or the inside
  // pixel a border pixel copies, or none (-1).
  std::vector<int> source(static_cast<size_t>(w) * h, -1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) source[static_cast<size_t>(y) * w + x] = frame.index_at(x, y);
  for (const auto& b : frame.border_fill()) source[static_cast<size_t>(b.y) * w + b.x] = b.source_pixel;
  const auto at = [&](int x, int y, int self) {
    if (x < 0 || y < 0 || x >= w || y >= h) return self;
    const int s = source[static_cast<size_t>(y) * w + x];
    return s >= 0 ? s : self;
  };
  const auto& pixels = frame.pixels();
  std::vector<double> cover(static_cast<size_t>(cx) * cy, 0.0);
  std::vector<Spread> spread(pixels.size());
  for (size_t k = 0; k < pixels.size(); ++k) {
    const double u = (pixels[k].x + 0.5) / cell - 0.5, v = (pixels[k].y + 0.5) / cell - 0.5;
    const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
    const float fx = static_cast<float>(u - x0), fy = static_cast<float>(v - y0);
    for (int j = 0; j < 4; ++j) {
      const int gx = x0 + (j & 1), gy = y0 + (j >> 1);
      const float wt = ((j & 1) ? fx : 1 - fx) * ((j >> 1) ? fy : 1 - fy);
      const bool in = gx >= 0 && gy >= 0 && gx < cx && gy < cy;
      spread[k].cells[j] = in ? gy * cx + gx : -1;  // a grid cell for now
      spread[k].weights[j] = wt;
      if (in) cover[static_cast<size_t>(gy) * cx + gx] += wt;
    }
  }
  std::vector<int> index(cover.size(), -1);
  for (size_t g = 0; g < cover.size(); ++g)
    if (cover[g] >= kLeastCellCover * cell * cell) index[g] = cell_count_++;
  for (Spread& sp : spread)
    for (int& c : sp.cells) c = c >= 0 && index[c] >= 0 ? index[c] : cell_count_;
  spread_ = std::move(spread);
  const size_t n = pixels.size();
  for (auto* v : {&neighbours_.left, &neighbours_.right, &neighbours_.up, &neighbours_.down}) v->resize(n);
  for (size_t k = 0; k < n; ++k) {
    const int self = static_cast<int>(k), x = pixels[k].x, y = pixels[k].y;
    neighbours_.left[k] = at(x - 1, y, self);
    neighbours_.right[k] = at(x + 1, y, self);
    neighbours_.up[k] = at(x, y - 1, self);
    neighbours_.down[k] = at(x, y + 1, self);
  }
}

void GradientLayout::histograms(const float* grey, float* out, std::vector<float>& scratch) const {
  // Runs of kRun pixels: their gradients are gathered, turned into magnitude
  // and orientation bin in SIMD lanes (loops without branches, which GCC
  // vectorises, and Eigen's square root), then spread into the cells one
  // pixel at a time.
  constexpr int kRun = 256;
  const size_t hist_size = static_cast<size_t>(cell_count_ + 1) * bins_;
  // Only the histograms start from zero; the run buffers are written before
  // they are read.
  if (scratch.size() < hist_size + 4 * kRun) scratch.resize(hist_size + 4 * kRun);
  float* hist = scratch.data();
  std::fill(hist, hist + hist_size, 0.0f);
  float* const gx = hist + hist_size;
  float* const gy = gx + kRun;
  float* const m0 = gy + kRun;
  float* const m1 = m0 + kRun;
  alignas(16) int b0[kRun];
  const float to_bin = static_cast<float>(bins_) / (2 * static_cast<float>(M_PI));
  const int n = static_cast<int>(spread_.size());
  for (int first = 0; first < n; first += kRun) {
    const int run = std::min(kRun, n - first);
    const int* left = neighbours_.left.data() + first;
    const int* right = neighbours_.right.data() + first;
    const int* up = neighbours_.up.data() + first;
    const int* down = neighbours_.down.data() + first;
    for (int i = 0; i < run; ++i) {
      gx[i] = grey[right[i]] - grey[left[i]];
      gy[i] = grey[down[i]] - grey[up[i]];
    }
    // atan2(y, x) to within 2e-4 rad, some ten times quicker than std::atan2
    // (a gradient angle per frame pixel and stage): a polynomial in the
    // ratio of the smaller component to the larger, folded into its octant.
    for (int i = 0; i < run; ++i) {
      const float ax = std::fabs(gx[i]), ay = std::fabs(gy[i]);
      const float mx = ax < ay ? ay : ax, mn = ax < ay ? ax : ay;
      const float a = mn / (mx + 1e-30f);
      const float s = a * a;
      // Choices between values, not branches: built with -fno-trapping-math
      // (meson.build), GCC makes them SIMD selects.
      const float r0 = ((-0.0464964749f * s + 0.15931422f) * s - 0.327622764f) * s * a + a;
      const float steep = 1.57079637f - r0;
      const float r1 = ay > ax ? steep : r0;
      const float back = 3.14159274f - r1;
      const float r2 = gx[i] < 0 ? back : r1;
      const float r = gy[i] < 0 ? -r2 : r2;
      const float b = (r + static_cast<float>(M_PI)) * to_bin;
      b0[i] = static_cast<int>(b);
      m1[i] = b - static_cast<float>(b0[i]);  // the upper bin's share, for now
    }
    const Eigen::Map<const Eigen::ArrayXf> x(gx, run), y(gy, run);
    Eigen::Map<Eigen::ArrayXf> lower_share(m0, run), upper_share(m1, run);
    lower_share = (x * x + y * y).sqrt();  // the magnitude, for now
    upper_share *= lower_share;
    lower_share -= upper_share;
    for (int i = 0; i < run; ++i) {
      int lower = b0[i];
      if (lower >= bins_) lower -= bins_;
      const int upper = lower + 1 == bins_ ? 0 : lower + 1;
      const Spread& sp = spread_[static_cast<size_t>(first + i)];
      const float to_lower = m0[i], to_upper = m1[i];
      for (int j = 0; j < 4; ++j) {
        float* c = hist + sp.cells[j] * bins_;
        c[lower] += sp.weights[j] * to_lower;
        c[upper] += sp.weights[j] * to_upper;
      }
    }
  }
  std::copy(hist, hist + static_cast<size_t>(cell_count_) * bins_, out);
}

std::string feature_kind_name(FeatureKind kind) {
  switch (kind) {
    case FeatureKind::Grey:
      return "grey";
    case FeatureKind::Gradient:
      return "gradient";
    case FeatureKind::GreyGradient:
      return "grey+gradient";
  }
  return "unknown";
}

bool parse_feature_kind(const std::string& name, FeatureKind& kind) {
  for (FeatureKind k : {FeatureKind::Grey, FeatureKind::Gradient, FeatureKind::GreyGradient})
    if (name == feature_kind_name(k)) {
      kind = k;
      return true;
    }
  return false;
}

std::string feature_spec_text(const FeatureSpec& spec) {
  const std::string cells =
      "gradient histograms (" + std::to_string(spec.cell) + " px cells, " + std::to_string(spec.bins) + " bins)";
  switch (spec.kind) {
    case FeatureKind::Grey:
      return "grey values";
    case FeatureKind::Gradient:
      return cells;
    case FeatureKind::GreyGradient:
      return "grey values and " + cells;
  }
  return "unknown";
}

int feature_count(const TextureFrame& frame, const FeatureSpec& spec) {
  const int grey = spec.kind == FeatureKind::Gradient ? 0 : frame.pixel_count();
  return grey + (spec.has_gradient() ? GradientLayout(frame, spec.cell, spec.bins).count() : 0);
}

FeatureSampler::FeatureSampler(const Model& model, const std::vector<double>& feature_widths, double working_face_width,
                               double outline_margin, const std::vector<FeatureSpec>& specs)
    : model_(model), working_face_width_(working_face_width), outline_margin_(outline_margin) {
  const Shape& ref = model.reference_frame.reference_shape;
  reference_width_ = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
  for (double w : feature_widths) {
    if (!feature_frames_.count(w)) feature_frames_[w] = aam::make_feature_frame(ref, *model.scheme, w, outline_margin_);
    max_count_ = std::max(max_count_, feature_frames_[w]->pixel_count());
    for (const FeatureSpec& spec : specs) {
      if (!spec.has_gradient()) continue;
      auto& layout = gradient_layouts_[{w, spec.cell, spec.bins}];
      if (!layout) layout = std::make_unique<GradientLayout>(*feature_frames_[w], spec.cell, spec.bins);
      max_count_ = std::max(max_count_, count(w, spec));
    }
  }
}

const GradientLayout& FeatureSampler::gradient_layout(double width, const FeatureSpec& spec) const {
  auto it = gradient_layouts_.find({width, spec.cell, spec.bins});
  if (it == gradient_layouts_.end()) throw std::logic_error("no gradient layout of that width and spec");
  return *it->second;
}

int FeatureSampler::count(double feature_width, const FeatureSpec& spec) const {
  const int grey = spec.kind == FeatureKind::Gradient ? 0 : count(feature_width);
  return grey + (spec.has_gradient() ? gradient_layout(feature_width, spec).count() : 0);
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
  return standardise(out, tf.pixel_count(), kLeastGreySd);
}

bool FeatureSampler::sample(WorkingImage& wi, const FitState& state, double feature_width, const FeatureSpec& spec,
                            float* out) const {
  if (!spec.has_gradient()) return sample(wi, state, feature_width, out);
  const GradientLayout& layout = gradient_layout(feature_width, spec);
  const int n_grey = count(feature_width);
  thread_local std::vector<float> grey, scratch;
  // The grey values go first, where the kind keeps them.
  float* g = out;
  if (spec.kind == FeatureKind::Gradient) {
    grey.resize(static_cast<size_t>(n_grey));
    g = grey.data();
  }
  float* hist = spec.kind == FeatureKind::Gradient ? out : out + n_grey;
  const bool textured = sample(wi, state, feature_width, g);
  if (textured) layout.histograms(g, hist, scratch);
  if (!textured || !standardise(hist, layout.count(), kLeastGradientSd)) {
    std::fill(out, out + count(feature_width, spec), 0.0f);
    return false;
  }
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
               model_->fitting->working_face_width, model_->fitting->outline_margin, specs_of(*model_)) {
  const FittingData& fd = *model_->fitting;
  for (const auto& s : fd.stages)
    if (s.weights.rows() != 4 + model_->shape.modes() || s.weights.cols() != sampler_.count(s.feature_width, s.features) + 1)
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
    sampler.sample(wi, state, stages[s].feature_width, stages[s].features, features.data());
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
