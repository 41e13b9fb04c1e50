#include "aam/fitter_training.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aam/parallel.h"
#include "aam/pca.h"
#include "aam/statistics.h"

namespace aam {
namespace {

using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// ---------------------------------------------------------------------------
// The training's constants, and why they have the values they have. Sizes
// are in face widths (the reference shape's width at the pose), angles in
// radians, scales as natural logarithms, errors as normalised_error().

// Simulated starts like the previous frame of a track: 3 % of the face in
// scale and position and 0.03 rad (under 2°) of turn, a small error next to
// a detection's, so that the later stages learn the fine corrections a
// tracked face needs from frame to frame.
constexpr double kTrackingStartPoseSd = 0.03;
// ... and each shape parameter off by 0.3 of its standard deviation: the
// previous frame's shape is near this one's, not equal to it (docs/method.md,
// "Fitting").
constexpr double kTrackingStartShapeSd = 0.3;

// Simulated starts like a detection are spread as widely as the detectors
// are (widest_spread), kept within these bounds: at least a little spread
// even for a detector that framed every training face alike (unseen faces
// will not be framed so alike), and no more than a fifth of a face in scale
// and position (0.3 rad in turn), so that a calibration learnt from a few odd
// boxes cannot send the training starts off the face.
struct SpreadBounds {
  double min, max;
};
constexpr SpreadBounds kDetectionScaleSd{0.04, 0.2};
constexpr SpreadBounds kDetectionOffsetSd{0.04, 0.2};
constexpr SpreadBounds kDetectionRotationSd{0.05, 0.3};

// The similarity's four parameters (a, b, tx, ty: similarity_params) lead
// every row of a stage's update, before the shape parameters.
constexpr int kPoseParams = 4;

// Each crop keeps this many face sizes around the landmarks' box: room for
// every simulated start, the farthest of which (a wrong start, 1.05 faces
// off, see below) still has its face inside.
constexpr double kCropMargin = 1.2;
// Extra training resolutions must lie in (kMinResolution, 1): shrunk further,
// a face of the usual training size is a few pixels wide.
constexpr double kMinResolution = 0.05;

// A detector whose box is on fewer training faces than this is calibrated on
// the landmarks' bounding square instead: medians and spreads of fewer boxes
// say little (synthetic renderings, for one, are seldom detected).
constexpr long kMinCalibrationDetections = 5;
// The median absolute deviation of a normal distribution times this is its
// standard deviation: the spreads are measured robustly, so that the few
// faces a detector frames oddly do not widen them.
constexpr double kMadToSd = 1.4826;

// Fits the cascade left within this error are good fits: the qualities that
// the threshold must keep. It is about the error at which the generic model
// tracks unseen faces (docs/method.md, "Known limits": 0.04–0.07).
constexpr double kGoodFitError = 0.05;
// Fits still further off than this after the cascade are wrong fits: the
// qualities that the threshold must reject. From 0.15 on a fit is on the
// wrong place: docs/method.md ("Detection", "Several faces") counts such fits
// as the wrong ones that must not be pasted.
constexpr double kWrongFitError = 0.15;
// Wrong fits come from starts far off each training face: this many per crop,
// ...
constexpr int kWrongStartsPerCrop = 3;
// ... each between 0.45 and 1.05 faces away, in any direction (far enough
// that the feature frame starts mostly off the face), turned by up to
// ±0.125 rad and scaled by up to e^±0.4: a fit of the wrong place at a
// plausible size and tilt.
constexpr double kWrongStartNearest = 0.45;
constexpr double kWrongStartDistanceRange = 0.6;
constexpr double kWrongStartTurnRange = 0.25;
constexpr double kWrongStartLogScaleRange = 0.8;
// With fewer wrong fits than this (a set the cascade fits from anywhere) there
// is nothing to weigh the good fits against: the threshold is then set under
// nearly all good fits, 0.9 of the quality at their 1st percentile ...
constexpr size_t kMinWrongFits = 10;
constexpr size_t kLowPercentileDivisor = 100;  // good[size / 100]: the 1st percentile
constexpr double kShareOfLowGoodQuality = 0.9;
// ... and without any good fit, at the middle of the quality's range.
constexpr double kThresholdWithoutGoodFits = 0.5;
// Costs this close are equal (they are sums of a few fractions).
constexpr double kCostTolerance = 1e-12;
// Of the thresholds that judge equally well, the one a quarter of the way up
// from the wrong fits: faces of other resolutions and lighting score lower
// than the training frames.
constexpr double kThresholdPlacement = 0.25;

// Validation runs the cascade from this many starts per held-out image (one
// like a detection, one like a track), drawn from their own seed (the
// training's + 1), so that they are not the training's starts.
constexpr int kValidationStartsPerCrop = 2;
constexpr unsigned kValidationSeedOffset = 1;

// Choosing shape modes compares counts with one another, not the final
// model: each candidate learns from a third of the samples (at least 4) and
// without the quality model, ...
constexpr int kShapeChoiceSampleDivisor = 3;
constexpr int kShapeChoiceMinSamples = 4;
// ... and the smallest count whose validation error is within 3 % of the best
// wins: fewer modes fit faster, and differences that small between counts
// are not worth modes the training images may not support.
constexpr double kShapeChoiceTolerance = 1.03;
// ---------------------------------------------------------------------------

void report_progress(const FitterTrainingOptions& options, const std::string& stage, int done, int total) {
  if (options.progress) options.progress(stage, done, total);
}

// A simulated fit: the crop it is on, its current state and working image.
struct Sample {
  int crop = 0;
  FitState state;
  WorkingImage wi;
  bool usable = true;
};

// A box match: the truth's pose relative to a detector box.
struct BoxRelation {
  double ratio, offset_x, offset_y, rotation;
};

double robust_sd(const std::vector<double>& v) {
  const double m = median(v);
  std::vector<double> d;
  for (double x : v) d.push_back(std::abs(x - m));
  return kMadToSd * median(d);
}

double reference_width(const Model& model) {
  const Shape& ref = model.reference_frame.reference_shape;
  return ref.col(0).maxCoeff() - ref.col(0).minCoeff();
}

BoxRelation relate(const FitState& truth, const cv::Rect& box) {
  const double w = box.width;
  return {truth.pose.scale / w, (truth.pose.translation.x() - (box.x + 0.5 * box.width)) / w,
          (truth.pose.translation.y() - (box.y + 0.5 * box.height)) / w,
          std::atan2(truth.pose.rotation(1, 0), truth.pose.rotation(0, 0))};
}

cv::Rect bounding_square(const Shape& s) {
  const double x0 = s.col(0).minCoeff(), x1 = s.col(0).maxCoeff();
  const double y0 = s.col(1).minCoeff(), y1 = s.col(1).maxCoeff();
  const double side = std::max(x1 - x0, y1 - y0);
  return cv::Rect(static_cast<int>(std::lround(0.5 * (x0 + x1) - 0.5 * side)),
                  static_cast<int>(std::lround(0.5 * (y0 + y1) - 0.5 * side)), static_cast<int>(std::lround(side)),
                  static_cast<int>(std::lround(side)));
}

// Ridge regression Y ≈ [X 1] Wᵀ, returned as the (outputs × (features + 1))
// weight matrix the fitter applies.
Eigen::MatrixXf ridge_regression(const RowMatrixF& X, const RowMatrixF& Y, double ridge) {
  const Eigen::RowVectorXf xm = X.colwise().mean();
  const Eigen::RowVectorXf ym = Y.colwise().mean();
  const RowMatrixF Xc = X.rowwise() - xm;
  const RowMatrixF Yc = Y.rowwise() - ym;
  const Eigen::Index f = X.cols();
  Eigen::MatrixXf A = Eigen::MatrixXf::Zero(f, f);
  A.selfadjointView<Eigen::Lower>().rankUpdate(Xc.transpose());
  const float lambda = static_cast<float>(ridge * A.diagonal().mean());
  A.diagonal().array() += lambda;
  const Eigen::MatrixXf B = Xc.transpose() * Yc;
  const Eigen::MatrixXf W = A.selfadjointView<Eigen::Lower>().llt().solve(B);  // f × outputs
  Eigen::MatrixXf out(Y.cols(), f + 1);
  out.leftCols(f) = W.transpose();
  out.col(f) = (ym - xm * W).transpose();
  return out;
}

// ---------------------------------------------------------------------------
// Detector calibration.

// The settings of every detector asked for, in order. Throws
// std::invalid_argument for one asked for twice or unknown.
std::vector<DetectorCalibration> detector_settings(const FitterTrainingOptions& options) {
  std::vector<DetectorCalibration> settings;
  const std::vector<std::string> names = options.detectors.empty() ? default_training_detectors() : options.detectors;
  for (const auto& name : names) {
    for (const auto& s : settings)
      if (s.detector == name) throw std::invalid_argument("face detector " + name + " asked for twice");
    settings.push_back(default_detector_settings(name));
  }
  return settings;
}

// What the detectors saw on the training images: per detector and image,
// whether it found the face and the truth's pose relative to its box; per
// image, the truth relative to the landmarks' bounding square.
struct DetectorSightings {
  std::vector<std::vector<char>> found;
  std::vector<std::vector<BoxRelation>> to_box;
  std::vector<BoxRelation> to_square;
};

DetectorSightings run_detectors(const Model& model, const std::vector<TrainingImage>& images,
                                const std::vector<DetectorCalibration>& settings,
                                const FitterTrainingOptions& options) {
  const size_t n_det = settings.size();
  const int image_count = static_cast<int>(images.size());
  DetectorSightings seen;
  seen.found.assign(n_det, std::vector<char>(images.size(), 0));
  seen.to_box.assign(n_det, std::vector<BoxRelation>(images.size()));
  seen.to_square.resize(images.size());
  // One set of detectors per worker: a detector is used by one thread at a time.
  using DetectorSet = std::vector<std::unique_ptr<FaceDetector>>;
  auto make_set = [&] {
    DetectorSet set;
    for (const auto& s : settings) set.push_back(make_detector(s, options.cascade_dir));
    return set;
  };
  std::mutex pool_mutex;
  std::vector<DetectorSet> pool;
  pool.push_back(make_set());  // fails here, before any work, if a detector is unavailable
  std::atomic<int> done{0};
  parallel_for(
      image_count,
      [&](int i) {
        const cv::Mat colour = read_training_image(images[i]);
        const FitState truth = state_of_shape(model, images[i].shape);
        DetectorSet det;
        {
          std::lock_guard<std::mutex> lock(pool_mutex);
          if (!pool.empty()) det = std::move(pool.back()), pool.pop_back();
        }
        if (det.empty()) det = make_set();
        for (size_t d = 0; d < n_det; ++d) {
          const std::vector<cv::Rect> boxes = det[d]->detect(colour, PixelLayout::bgr());
          if (const cv::Rect* b = box_of_face(boxes, images[i].shape)) {
            seen.found[d][i] = 1;
            seen.to_box[d][i] = relate(truth, *b);
          }
        }
        {
          std::lock_guard<std::mutex> lock(pool_mutex);
          pool.push_back(std::move(det));
        }
        seen.to_square[i] = relate(truth, bounding_square(images[i].shape));
        report_progress(options, "running face detectors", ++done, image_count);
      },
      options.threads);
  return seen;
}

// One detector's calibration: the medians and robust spreads of the truth's
// pose relative to its boxes, or to the landmarks' bounding squares when it
// found too few faces.
DetectorCalibration calibration_of(const DetectorCalibration& settings, const std::vector<char>& found,
                                   const std::vector<BoxRelation>& to_box, const std::vector<BoxRelation>& to_square,
                                   double ref_width) {
  const int image_count = static_cast<int>(found.size());
  const long found_count = std::count(found.begin(), found.end(), 1);
  const bool use_detections = found_count >= kMinCalibrationDetections;
  std::vector<double> ratio, ox, oy, rot;
  for (int i = 0; i < image_count; ++i) {
    if (use_detections && !found[i]) continue;
    const BoxRelation& r = use_detections ? to_box[i] : to_square[i];
    ratio.push_back(r.ratio), ox.push_back(r.offset_x), oy.push_back(r.offset_y), rot.push_back(r.rotation);
  }
  DetectorCalibration c = settings;
  c.scale_ratio = median(ratio);
  c.offset_x = median(ox);
  c.offset_y = median(oy);
  std::vector<double> rel_scale, offsets;
  for (double r : ratio) rel_scale.push_back(std::log(r / c.scale_ratio));
  c.scale_sd = robust_sd(rel_scale);
  // The offsets' spread per axis: their distance from the median over √2.
  for (size_t k = 0; k < ox.size(); ++k)
    offsets.push_back(std::hypot(ox[k] - c.offset_x, oy[k] - c.offset_y) / std::sqrt(2.0));
  // Offsets are in box widths; perturbations want face widths.
  c.offset_sd = median(offsets) * kMadToSd / std::max(1e-9, c.scale_ratio * ref_width);
  c.rotation_sd = robust_sd(rot);
  c.calibration_images = static_cast<int>(found_count);
  c.training_images = image_count;
  return c;
}

// ---------------------------------------------------------------------------
// The steps of train_fitting.

// The crops one training learns from, as the fitter sees them: their true
// fit states, the feature sampler of every stage and of the quality model,
// and how far fitted shape parameters may go.
struct FittingProblem {
  FittingProblem(const Model& the_model, const FittingTrainingSet& set, const FitterTrainingOptions& options)
      : model(the_model),
        crops(set.crops()),
        sampler(the_model, sampled_widths(options), options.working_face_width, options.outline_margin,
                {options.features}),
        limits(options.shape_limit * the_model.shape.variances.cwiseSqrt()),
        threads(options.threads) {
    truth.resize(crops.size());
    for (size_t c = 0; c < crops.size(); ++c) truth[c] = state_of_shape(model, crops[c].shape);
  }

  static std::vector<double> sampled_widths(const FitterTrainingOptions& options) {
    std::vector<double> w = options.stage_widths;
    w.push_back(options.quality_width);
    return w;
  }

  double error_of(const Sample& s) const {
    return normalised_error(*model.scheme, shape_in_image(model, s.state), crops[s.crop].shape);
  }
  // Over the usable samples.
  double mean_error(const std::vector<Sample>& samples) const {
    double sum = 0;
    int n = 0;
    for (const auto& s : samples)
      if (s.usable) sum += error_of(s), ++n;
    return n ? sum / n : 0.0;
  }
  // Each sample's working image, around its start; unusable where the
  // region misses the crop.
  void prepare(std::vector<Sample>& samples) const {
    parallel_for(
        static_cast<int>(samples.size()),
        [&](int s) {
          samples[s].usable =
              sampler.prepare(crops[samples[s].crop].grey, PixelLayout::grey(), samples[s].state, samples[s].wi);
        },
        threads);
  }
  void run_cascade(const std::vector<RegressionStage>& stages, std::vector<Sample>& samples) const {
    parallel_for(
        static_cast<int>(samples.size()),
        [&](int s) {
          Sample& smp = samples[s];
          if (!smp.usable) return;
          Eigen::VectorXf features(sampler.max_count()), delta;
          run_stages(sampler, stages, limits, smp.wi, smp.state, features, delta, 0, -1);
        },
        threads);
  }

  const Model& model;
  const std::vector<FittingTrainingSet::Crop>& crops;
  std::vector<FitState> truth;  // per crop
  FeatureSampler sampler;
  Eigen::VectorXd limits;
  int threads;
};

// Which crops learn and which validate, by the images they come from:
// mirrored and shrunk copies learn with their image, and only the images
// themselves validate.
struct CropSplit {
  std::vector<int> train, validation;
};

CropSplit split_crops(const FittingTrainingSet& set, const std::vector<int>& train, const std::vector<int>& validation) {
  std::vector<char> in_train(set.image_count(), train.empty() ? 1 : 0), in_validation(set.image_count(), 0);
  for (int i : train) in_train.at(i) = 1;
  for (int i : validation) in_validation.at(i) = 1, in_train.at(i) = 0;
  const auto& crops = set.crops();
  CropSplit split;
  for (size_t c = 0; c < crops.size(); ++c) {
    if (in_train[crops[c].image_index]) split.train.push_back(static_cast<int>(c));
    if (in_validation[crops[c].image_index] && crops[c].image_index == static_cast<int>(c))
      split.validation.push_back(static_cast<int>(c));
  }
  return split;
}

// Simulated starts, `per_crop` on each of `which`: every other one like a
// detection (the first of each crop's), the rest like the previous frame of a
// track (perturbed_start), each with its working image.
std::vector<Sample> simulated_starts(const FittingProblem& problem, const std::vector<int>& which, int per_crop,
                                     const DetectorCalibration& spread, std::mt19937& gen) {
  std::vector<Sample> out;
  out.reserve(which.size() * per_crop);
  for (int c : which)
    for (int s = 0; s < per_crop; ++s) {
      Sample smp;
      smp.crop = c;
      const bool detection_like = s % 2 == 0;
      smp.state = perturbed_start(problem.model, problem.truth[c], spread, detection_like, gen);
      out.push_back(std::move(smp));
    }
  problem.prepare(out);
  return out;
}

// One stage of the cascade, learnt by ridge regression from the features of
// `samples` at `width` to the corrections that take each to its truth; the
// samples are then moved on by it.
RegressionStage learn_stage(const FittingProblem& problem, std::vector<Sample>& samples, double width,
                            const FitterTrainingOptions& options, int stage_number) {
  const int n_samples = static_cast<int>(samples.size());
  const int k = problem.model.shape.modes();
  const int f = problem.sampler.count(width, options.features);
  RowMatrixF X(n_samples, f), Y(n_samples, kPoseParams + k);
  parallel_for(
      n_samples,
      [&](int s) {
        Sample& smp = samples[s];
        if (!smp.usable) {
          X.row(s).setZero();
          Y.row(s).setZero();
          return;
        }
        problem.sampler.sample(smp.wi, smp.state, width, options.features, X.row(s).data());
        const FitState& goal = problem.truth[smp.crop];
        Y.row(s).head<kPoseParams>() =
            similarity_params(smp.state.pose.inverse().compose(goal.pose)).cast<float>().transpose();
        Y.row(s).tail(k) = (goal.params - smp.state.params).cast<float>().transpose();
      },
      options.threads);
  report_progress(options, "learning fitting stage", stage_number, static_cast<int>(options.stage_widths.size()));
  RegressionStage stage;
  stage.feature_width = width;
  stage.features = options.features;
  stage.weights = ridge_regression(X, Y, options.ridge);
  parallel_for(
      n_samples,
      [&](int s) {
        if (!samples[s].usable) return;
        Eigen::VectorXf delta;
        regression_update(stage, X.row(s).transpose(), delta);
        apply_update(delta, problem.limits, samples[s].state);
      },
      options.threads);
  return stage;
}

// The cascade: each stage learns from where the stages before it left the
// samples. The mean error after each stage goes to `stage_errors`.
std::vector<RegressionStage> learn_cascade(const FittingProblem& problem, std::vector<Sample>& samples,
                                           const FitterTrainingOptions& options, std::vector<double>& stage_errors) {
  std::vector<RegressionStage> stages;
  for (size_t t = 0; t < options.stage_widths.size(); ++t) {
    stages.push_back(learn_stage(problem, samples, options.stage_widths[t], options, static_cast<int>(t + 1)));
    stage_errors.push_back(problem.mean_error(samples));
  }
  return stages;
}

// Quality features at the truth of each of `train_crops` (zeros where the
// crop cannot be sampled), one row each.
Eigen::MatrixXd features_at_truth(const FittingProblem& problem, const std::vector<int>& train_crops, double width) {
  const int fq = problem.sampler.count(width);
  Eigen::MatrixXd features(static_cast<Eigen::Index>(train_crops.size()), fq);
  parallel_for(
      static_cast<int>(train_crops.size()),
      [&](int i) {
        const int c = train_crops[i];
        WorkingImage wi;
        Eigen::VectorXf v = Eigen::VectorXf::Zero(fq);
        if (problem.sampler.prepare(problem.crops[c].grey, PixelLayout::grey(), problem.truth[c], wi))
          problem.sampler.sample(wi, problem.truth[c], width, v.data());
        features.row(i) = v.cast<double>().transpose();
      },
      problem.threads);
  return features;
}

QualityModel quality_pca(const Eigen::MatrixXd& features, int modes, double width) {
  const PcaResult p = pca(features, ModeSelection::count(modes));
  QualityModel q;
  q.feature_width = width;
  q.mean = p.mean.cast<float>();
  q.basis = p.basis.cast<float>();
  return q;
}

// Fit quality measured as on unseen frames: each crop is judged by a quality
// model of the other half of the images (halves in name order, so that
// neighbouring video frames do not share one).
class HeldOutQuality {
 public:
  HeldOutQuality(const FittingProblem& problem, const Eigen::MatrixXd& truth_features,
                 const std::vector<int>& train_crops, const FitterTrainingOptions& options)
      : problem_(problem), width_(options.quality_width) {
    std::vector<int> image_indices;
    for (int c : train_crops) image_indices.push_back(problem.crops[c].image_index);
    std::vector<int> sorted_images = image_indices;
    std::sort(sorted_images.begin(), sorted_images.end());
    split_ = sorted_images[sorted_images.size() / 2];
    for (int half = 0; half < 2; ++half) {
      std::vector<int> rows;
      for (size_t i = 0; i < image_indices.size(); ++i)
        if ((image_indices[i] < split_) == (half == 0)) rows.push_back(static_cast<int>(i));
      const Eigen::MatrixXd part = truth_features(rows, Eigen::all);
      half_model_[half] =
          quality_pca(part, std::min<int>(options.quality_modes, static_cast<int>(part.rows()) - 1), width_);
    }
  }

  double operator()(Sample& s) const {
    Eigen::VectorXf v(problem_.sampler.count(width_));
    problem_.sampler.sample(s.wi, s.state, width_, v.data());
    return quality_of_features(half_model_[problem_.crops[s.crop].image_index < split_ ? 1 : 0], v);
  }

 private:
  const FittingProblem& problem_;
  double width_;
  int split_ = 0;
  QualityModel half_model_[2];
};

// The held-out qualities of the samples the cascade left within kGoodFitError.
std::vector<double> good_fit_qualities(const FittingProblem& problem, std::vector<Sample>& samples,
                                       const HeldOutQuality& quality) {
  const int n_samples = static_cast<int>(samples.size());
  std::vector<double> q_all(samples.size(), -1), e_all(samples.size(), 0);
  parallel_for(
      n_samples,
      [&](int s) {
        if (!samples[s].usable) return;
        q_all[s] = quality(samples[s]);
        e_all[s] = problem.error_of(samples[s]);
      },
      problem.threads);
  std::vector<double> good;
  for (int s = 0; s < n_samples; ++s)
    if (q_all[s] >= 0 && e_all[s] < kGoodFitError) good.push_back(q_all[s]);
  return good;
}

// Starts far off each of `crops` (kWrongStartsPerCrop each), with the mean
// shape, and their working images.
std::vector<Sample> wrong_starts(const FittingProblem& problem, const std::vector<int>& crops, std::mt19937& gen) {
  const double ref_width = reference_width(problem.model);
  std::vector<Sample> wrong;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c : crops)
    for (int r = 0; r < kWrongStartsPerCrop; ++r) {
      Sample smp;
      smp.crop = c;
      Similarity2 p;
      // Drawn in this order: turn, direction, distance, scale.
      const double angle = kWrongStartTurnRange * (u(gen) - 0.5);
      const double dir = 2 * M_PI * u(gen);
      const double dist = (kWrongStartNearest + kWrongStartDistanceRange * u(gen)) * ref_width;
      p.scale = std::exp(kWrongStartLogScaleRange * (u(gen) - 0.5));
      p.rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
      p.translation << dist * std::cos(dir), dist * std::sin(dir);
      smp.state.pose = problem.truth[c].pose.compose(p);
      smp.state.params = Eigen::VectorXd::Zero(problem.model.shape.modes());
      wrong.push_back(std::move(smp));
    }
  problem.prepare(wrong);
  return wrong;
}

// The held-out qualities of wrong fits: wrong starts run through the whole
// cascade, kept where they ended more than kWrongFitError off.
std::vector<double> wrong_fit_qualities(const FittingProblem& problem, const std::vector<int>& train_crops,
                                        const std::vector<RegressionStage>& stages, const HeldOutQuality& quality,
                                        std::mt19937& gen) {
  std::vector<Sample> wrong = wrong_starts(problem, train_crops, gen);
  problem.run_cascade(stages, wrong);
  std::vector<double> wrong_q(wrong.size(), -1);
  parallel_for(
      static_cast<int>(wrong.size()),
      [&](int s) {
        if (wrong[s].usable && problem.error_of(wrong[s]) > kWrongFitError) wrong_q[s] = quality(wrong[s]);
      },
      problem.threads);
  std::vector<double> bad;
  for (double q : wrong_q)
    if (q >= 0) bad.push_back(q);
  return bad;
}

// The fit-quality model: the PCA of the features at the truth of the training
// crops, with its threshold chosen between the held-out qualities of good
// fits (the cascade's own, on `samples`) and of wrong ones.
QualityModel learn_quality(const FittingProblem& problem, std::vector<Sample>& samples,
                           const std::vector<int>& train_crops, const std::vector<RegressionStage>& stages,
                           const FitterTrainingOptions& options, std::mt19937& gen, FitterTrainingReport& report) {
  report_progress(options, "learning fit quality", 0, 1);
  const Eigen::MatrixXd truth_features = features_at_truth(problem, train_crops, options.quality_width);
  QualityModel q = quality_pca(truth_features, options.quality_modes, options.quality_width);
  const HeldOutQuality held_out(problem, truth_features, train_crops, options);
  const std::vector<double> good = good_fit_qualities(problem, samples, held_out);
  const std::vector<double> bad = wrong_fit_qualities(problem, train_crops, stages, held_out, gen);
  report.bad_samples = static_cast<int>(bad.size());
  const QualityThreshold choice = choose_quality_threshold(good, bad, options.quality_miss_weight);
  q.threshold = choice.threshold;
  report.quality_error_rate = choice.error_rate;
  q.good_median = median(good);
  q.bad_median = median(bad);
  report_progress(options, "learning fit quality", 1, 1);
  return q;
}

// The mean error of the whole cascade on crops it never learnt from, from
// starts of their own.
double validation_error(const FittingProblem& problem, const std::vector<int>& crops,
                        const std::vector<RegressionStage>& stages, const DetectorCalibration& spread, unsigned seed) {
  std::mt19937 gen(seed + kValidationSeedOffset);
  std::vector<Sample> held = simulated_starts(problem, crops, kValidationStartsPerCrop, spread, gen);
  problem.run_cascade(stages, held);
  return problem.mean_error(held);
}

}  // namespace

double normalised_error(const LandmarkScheme& scheme, const Shape& shape, const Shape& truth) {
  const double norm = (truth.row(scheme.normalising_a) - truth.row(scheme.normalising_b)).norm();
  return mean_point_distance(shape, truth) / std::max(norm, 1e-9);
}

FitState perturbed_start(const Model& model, const FitState& truth, const DetectorCalibration& c, bool detection_like,
                         std::mt19937& gen) {
  std::normal_distribution<double> z(0.0, 1.0);
  const double ref_width = reference_width(model);
  double s_sd = kTrackingStartPoseSd, t_sd = kTrackingStartPoseSd, r_sd = kTrackingStartPoseSd;
  if (detection_like) {
    s_sd = std::clamp(c.scale_sd, kDetectionScaleSd.min, kDetectionScaleSd.max);
    t_sd = std::clamp(c.offset_sd, kDetectionOffsetSd.min, kDetectionOffsetSd.max);
    r_sd = std::clamp(c.rotation_sd, kDetectionRotationSd.min, kDetectionRotationSd.max);
  }
  Similarity2 p;
  const double angle = r_sd * z(gen);
  p.scale = std::exp(s_sd * z(gen));
  p.rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  p.translation << t_sd * ref_width * z(gen), t_sd * ref_width * z(gen);
  FitState start;
  start.pose = truth.pose.compose(p.inverse());
  if (detection_like) {
    start.params = Eigen::VectorXd::Zero(model.shape.modes());
  } else {
    start.params = truth.params;
    for (int k = 0; k < start.params.size(); ++k)
      start.params[k] += kTrackingStartShapeSd * std::sqrt(model.shape.variances[k]) * z(gen);
  }
  return start;
}

FitterTrainingOptions generic_model_fitting() {
  FitterTrainingOptions o;
  o.features = FeatureSpec{FeatureKind::Gradient, 3, 8};
  o.stage_widths = {24, 32, 40, 48, 56, 64};
  o.extra_resolutions = {0.5};
  return o;
}

bool fitting_preset(const std::string& name, FitterTrainingOptions& options) {
  if (name != "generic") return false;
  options = generic_model_fitting();
  return true;
}

std::vector<std::string> default_training_detectors() {
  std::vector<std::string> names{kHaarCascade};
  try {
    find_detector_file(kCnnDetector);
    names.push_back(kCnnDetector);
  } catch (const DetectorUnavailable&) {
  }
  return names;
}

DetectorCalibration widest_spread(const std::vector<DetectorCalibration>& calibrations) {
  DetectorCalibration widest;
  for (const auto& c : calibrations) {
    widest.scale_sd = std::max(widest.scale_sd, c.scale_sd);
    widest.offset_sd = std::max(widest.offset_sd, c.offset_sd);
    widest.rotation_sd = std::max(widest.rotation_sd, c.rotation_sd);
  }
  return widest;
}

std::vector<DetectorCalibration> calibrate_detectors(const Model& model, const std::vector<TrainingImage>& images,
                                                     const FitterTrainingOptions& options) {
  const int image_count = static_cast<int>(images.size());
  if (!options.calibrations.empty()) {
    std::vector<DetectorCalibration> given = options.calibrations;
    for (auto& c : given) c.training_images = image_count;
    return given;
  }
  const std::vector<DetectorCalibration> settings = detector_settings(options);
  if (settings.empty()) return {};
  const DetectorSightings seen = run_detectors(model, images, settings, options);
  const double ref_width = reference_width(model);
  std::vector<DetectorCalibration> calibrations;
  for (size_t d = 0; d < settings.size(); ++d)
    calibrations.push_back(calibration_of(settings[d], seen.found[d], seen.to_box[d], seen.to_square, ref_width));
  return calibrations;
}

FittingTrainingSet::FittingTrainingSet(const Model& model, const std::vector<TrainingImage>& images,
                                       const FitterTrainingOptions& options) {
  if (images.size() < 2) throw std::runtime_error("fitting needs at least two training images");
  for (double s : options.extra_resolutions)
    if (!(s > kMinResolution && s < 1)) throw std::invalid_argument("extra resolutions must be between 0.05 and 1");
  const LandmarkScheme& scheme = *model.scheme;
  image_count_ = static_cast<int>(images.size());
  crops_.resize(images.size());
  std::atomic<int> done{0};
  parallel_for(
      image_count_,
      [&](int i) {
        const cv::Mat colour = read_training_image(images[i]);
        cv::Mat grey;
        to_grey(colour, PixelLayout::bgr(), grey);
        const cv::Rect roi = region_around(images[i].shape, grey.size(), kCropMargin);
        Crop& c = crops_[i];
        c.grey = grey(roi).clone();
        c.shape = images[i].shape;
        c.shape.col(0).array() -= roi.x;
        c.shape.col(1).array() -= roi.y;
        c.image_index = i;
        report_progress(options, "reading fitting images", ++done, image_count_);
      },
      options.threads);
  for (double s : options.extra_resolutions) {
    for (int i = 0; i < image_count_; ++i) {
      Crop r;
      cv::resize(crops_[i].grey, r.grey, cv::Size(), s, s, cv::INTER_AREA);
      const double sx = static_cast<double>(r.grey.cols) / crops_[i].grey.cols;
      const double sy = static_cast<double>(r.grey.rows) / crops_[i].grey.rows;
      r.shape = crops_[i].shape;
      r.shape.col(0) = (r.shape.col(0).array() + 0.5) * sx - 0.5;
      r.shape.col(1) = (r.shape.col(1).array() + 0.5) * sy - 0.5;
      r.image_index = i;
      crops_.push_back(std::move(r));
    }
  }
  // Augmented copies of the original crops (before mirroring, which doubles them).
  const auto add_crop = [&](cv::Mat grey, Shape shape, int i) {
    Crop c;
    c.grey = std::move(grey);
    c.shape = std::move(shape);
    c.image_index = i;
    crops_.push_back(std::move(c));
  };
  const auto face_box = [](const Shape& shape) {
    const Eigen::Vector2d lo = shape.colwise().minCoeff(), hi = shape.colwise().maxCoeff();
    return cv::Rect2d(lo.x(), lo.y(), hi.x() - lo.x(), hi.y() - lo.y());
  };
  for (double degrees : options.extra_rotations) {
    for (int i = 0; i < image_count_; ++i) {
      const Crop& c = crops_[i];
      const cv::Rect2d box = face_box(c.shape);
      const cv::Point2f centre(static_cast<float>(box.x + box.width / 2), static_cast<float>(box.y + box.height / 2));
      const cv::Mat turn = cv::getRotationMatrix2D(centre, degrees, 1.0);
      cv::Mat turned;
      cv::warpAffine(c.grey, turned, turn, c.grey.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      Shape shape = c.shape;
      for (Eigen::Index k = 0; k < shape.rows(); ++k) {
        const double x = c.shape(k, 0), y = c.shape(k, 1);
        shape(k, 0) = turn.at<double>(0, 0) * x + turn.at<double>(0, 1) * y + turn.at<double>(0, 2);
        shape(k, 1) = turn.at<double>(1, 0) * x + turn.at<double>(1, 1) * y + turn.at<double>(1, 2);
      }
      add_crop(std::move(turned), std::move(shape), i);
    }
  }
  if (options.extra_side_light) {
    for (int i = 0; i < image_count_; ++i) {
      const Crop& c = crops_[i];
      const cv::Rect2d box = face_box(c.shape);
      cv::Mat lit(c.grey.size(), CV_8U);
      for (int y = 0; y < lit.rows; ++y) {
        const uint8_t* in = c.grey.ptr<uint8_t>(y);
        uint8_t* out = lit.ptr<uint8_t>(y);
        for (int x = 0; x < lit.cols; ++x) {
          double t = std::clamp((x - box.x) / std::max(1.0, box.width), 0.0, 1.0);
          if (i % 2) t = 1.0 - t;
          out[x] = cv::saturate_cast<uint8_t>(in[x] * (1.25 - 0.8 * t));
        }
      }
      add_crop(std::move(lit), c.shape, i);
    }
  }
  if (options.extra_occlusion) {
    cv::RNG rng(options.seed);
    for (int i = 0; i < image_count_; ++i) {
      const Crop& c = crops_[i];
      const cv::Rect2d b = face_box(c.shape);
      const cv::Rect2d bands[] = {{b.x, b.y + b.height * 2 / 3, b.width, b.height / 3},
                                  {b.x, b.y, b.width / 3, b.height},
                                  {b.x + b.width * 2 / 3, b.y, b.width / 3, b.height},
                                  {b.x, b.y, b.width, b.height / 3}};
      const cv::Rect band = cv::Rect(bands[i % 4]) & cv::Rect(0, 0, c.grey.cols, c.grey.rows);
      cv::Mat covered = c.grey.clone();
      if (!band.empty()) {
        cv::Mat noise(band.size(), CV_8U);
        rng.fill(noise, cv::RNG::UNIFORM, 40, 200);
        cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
        noise.copyTo(covered(band));
      }
      add_crop(std::move(covered), c.shape, i);
    }
  }
  if (options.mirror) {
    const size_t unmirrored = crops_.size();
    for (size_t i = 0; i < unmirrored; ++i) {
      Crop m;
      cv::flip(crops_[i].grey, m.grey, 1);
      m.shape = mirror_shape(scheme, crops_[i].shape, m.grey.cols);
      m.image_index = crops_[i].image_index;
      crops_.push_back(std::move(m));
    }
  }
}

QualityThreshold choose_quality_threshold(std::vector<double> good, std::vector<double> wrong, double miss_weight) {
  std::sort(good.begin(), good.end());
  std::sort(wrong.begin(), wrong.end());
  QualityThreshold choice;
  double best_t =
      good.empty() ? kThresholdWithoutGoodFits : good[good.size() / kLowPercentileDivisor] * kShareOfLowGoodQuality;
  if (!good.empty() && wrong.size() >= kMinWrongFits) {
    std::vector<double> values = good;
    values.insert(values.end(), wrong.begin(), wrong.end());
    std::sort(values.begin(), values.end());
    // Candidates: the midpoints between neighbouring qualities.
    std::vector<double> costs;
    for (size_t i = 0; i + 1 < values.size(); ++i) {
      const double t = 0.5 * (values[i] + values[i + 1]);
      const double miss = static_cast<double>(std::lower_bound(good.begin(), good.end(), t) - good.begin()) / good.size();
      const double accept =
          static_cast<double>(wrong.end() - std::lower_bound(wrong.begin(), wrong.end(), t)) / wrong.size();
      costs.push_back(miss_weight * miss + accept);
    }
    const double best_cost = *std::min_element(costs.begin(), costs.end());
    size_t lo = costs.size(), hi = 0;
    for (size_t i = 0; i < costs.size(); ++i)
      if (costs[i] <= best_cost + kCostTolerance) lo = std::min(lo, i), hi = i;
    // Any threshold between values[lo] and values[hi + 1] judges as well.
    best_t = values[lo] + kThresholdPlacement * (values[hi + 1] - values[lo]);
    choice.error_rate = best_cost / 2;
  }
  choice.threshold = std::clamp(best_t, 0.0, 1.0);
  return choice;
}

FittingData train_fitting(const Model& model, const FittingTrainingSet& set,
                          const std::vector<DetectorCalibration>& calibrations, const FitterTrainingOptions& options,
                          const std::vector<int>& train, const std::vector<int>& validation,
                          FitterTrainingReport* report) {
  const auto t_start = std::chrono::steady_clock::now();
  if (options.stage_widths.empty()) throw std::invalid_argument("the cascade needs at least one stage");
  FitterTrainingReport local_report;
  FitterTrainingReport& rep = report ? *report : local_report;
  rep = FitterTrainingReport();

  FittingData fd;
  fd.working_face_width = options.working_face_width;
  fd.outline_margin = options.outline_margin;
  fd.shape_limit = options.shape_limit;
  fd.samples_per_image = options.samples_per_image;
  fd.quality.feature_width = options.quality_width;
  fd.calibrations = calibrations;
  // Detection-like starts are as far off as the loosest detector leaves them.
  const DetectorCalibration spread = widest_spread(fd.calibrations);

  const CropSplit crops = split_crops(set, train, validation);
  if (crops.train.size() < 2) throw std::runtime_error("fitting needs at least two training images");
  const FittingProblem problem(model, set, options);

  std::mt19937 gen(options.seed);
  std::vector<Sample> samples = simulated_starts(problem, crops.train, options.samples_per_image, spread, gen);
  rep.start_error = problem.mean_error(samples);
  fd.stages = learn_cascade(problem, samples, options, rep.stage_errors);
  // The quality step draws its wrong starts from the same generator, after
  // the training starts.
  if (options.learn_quality) fd.quality = learn_quality(problem, samples, crops.train, fd.stages, options, gen, rep);
  if (!crops.validation.empty()) {
    rep.validation_error = validation_error(problem, crops.validation, fd.stages, spread, options.seed);
    fd.validation_error = rep.validation_error;
  }
  fd.training_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return fd;
}

FittingData train_fitting(const Model& model, const std::vector<TrainingImage>& images,
                          const FitterTrainingOptions& options, FitterTrainingReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<DetectorCalibration> calibrations = calibrate_detectors(model, images, options);
  const FittingTrainingSet set(model, images, options);
  FittingData fd = train_fitting(model, set, calibrations, options, {}, {}, report);
  fd.training_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fd;
}

Model with_shape_modes(const Model& model, int modes) {
  if (modes < 1 || modes > model.shape.modes())
    throw std::invalid_argument("the model has " + std::to_string(model.shape.modes()) + " shape modes, not " +
                                std::to_string(modes));
  Model m;
  m.scheme = model.scheme;
  m.reference_frame = model.reference_frame;
  m.texture_frame = model.texture_frame;
  m.shape = model.shape;
  m.shape.basis = model.shape.basis.leftCols(modes);
  m.shape.variances = model.shape.variances.head(modes);
  return m;
}

ShapeModeChoice choose_shape_modes(const Model& model, const FittingTrainingSet& set,
                                   const std::vector<DetectorCalibration>& calibrations,
                                   const FitterTrainingOptions& options, const std::vector<int>& candidates,
                                   int validation_every) {
  std::vector<int> train, validation;
  for (int i = 0; i < set.image_count(); ++i)
    (i % validation_every == validation_every - 1 ? validation : train).push_back(i);
  if (validation.empty() || train.size() < 2) throw std::runtime_error("too few images to choose shape modes by validation");
  FitterTrainingOptions quick = options;
  quick.learn_quality = false;
  quick.samples_per_image = std::max(kShapeChoiceMinSamples, options.samples_per_image / kShapeChoiceSampleDivisor);
  ShapeModeChoice choice;
  double best = 1e300;
  for (int k : candidates) {
    if (k < 1 || k > model.shape.modes()) continue;
    FitterTrainingReport rep;
    train_fitting(with_shape_modes(model, k), set, calibrations, quick, train, validation, &rep);
    choice.errors.emplace_back(k, rep.validation_error);
    best = std::min(best, rep.validation_error);
    report_progress(options, "choosing shape modes", static_cast<int>(choice.errors.size()),
                    static_cast<int>(candidates.size()));
  }
  if (choice.errors.empty()) throw std::runtime_error("no candidate number of shape modes fits the model");
  for (const auto& [k, e] : choice.errors)
    if (e <= kShapeChoiceTolerance * best) {
      choice.modes = k;
      break;
    }
  return choice;
}

}  // namespace aam
