#include "aam/fitter_training.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aam/parallel.h"
#include "aam/pca.h"

namespace aam {
namespace {

using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// A training image reduced to what fitting needs: the grey region around the
// face (margin for every perturbation) and the truth in its coordinates.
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

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Robust spread: 1.4826 × median absolute deviation.
double robust_sd(const std::vector<double>& v) {
  const double m = median(v);
  std::vector<double> d;
  for (double x : v) d.push_back(std::abs(x - m));
  return 1.4826 * median(d);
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


}  // namespace

double normalised_error(const LandmarkScheme& scheme, const Shape& shape, const Shape& truth) {
  const double norm = (truth.row(scheme.normalising_a) - truth.row(scheme.normalising_b)).norm();
  return mean_point_distance(shape, truth) / std::max(norm, 1e-9);
}

FitState perturbed_start(const Model& model, const FitState& truth, const DetectorCalibration& c, bool detection_like,
                         std::mt19937& gen) {
  std::normal_distribution<double> z(0.0, 1.0);
  const Shape& ref = model.frame.reference_shape;
  const double ref_width = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
  double s_sd = 0.03, t_sd = 0.03, r_sd = 0.03;
  if (detection_like) {
    s_sd = std::clamp(c.scale_sd, 0.04, 0.2);
    t_sd = std::clamp(c.offset_sd, 0.04, 0.2);
    r_sd = std::clamp(c.rotation_sd, 0.05, 0.3);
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
    for (int k = 0; k < start.params.size(); ++k) start.params[k] += 0.3 * std::sqrt(model.shape.variances[k]) * z(gen);
  }
  return start;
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

FittingTrainingSet::FittingTrainingSet(const Model& model, const std::vector<TrainingImage>& images,
                                       const FitterTrainingOptions& options) {
  if (images.size() < 2) throw std::runtime_error("fitting needs at least two training images");
  const LandmarkScheme& scheme = *model.scheme;
  image_count_ = static_cast<int>(images.size());
  const bool learn_calibrations = options.calibrations.empty();
  std::vector<DetectorCalibration> settings;
  if (learn_calibrations) {
    const std::vector<std::string> names = options.detectors.empty() ? default_training_detectors() : options.detectors;
    for (const auto& name : names) {
      for (const auto& s : settings)
        if (s.detector == name) throw std::invalid_argument("face detector " + name + " asked for twice");
      settings.push_back(default_detector_settings(name));
    }
  }
  const size_t n_det = settings.size();

  crops_.resize(images.size());
  // Per detector and image: whether it found the face, and the truth's pose
  // relative to its box.
  std::vector<std::vector<char>> detected(n_det, std::vector<char>(images.size(), 0));
  std::vector<std::vector<BoxRelation>> relations(n_det, std::vector<BoxRelation>(images.size()));
  std::vector<BoxRelation> square_relations(images.size());
  // One set of detectors per worker: a detector is used by one thread at a time.
  using DetectorSet = std::vector<std::unique_ptr<FaceDetector>>;
  auto make_set = [&] {
    DetectorSet set;
    for (const auto& s : settings) set.push_back(make_detector(s, options.cascade_dir));
    return set;
  };
  std::mutex pool_mutex;
  std::vector<DetectorSet> pool;
  if (n_det) pool.push_back(make_set());  // fails here, before any work, if a detector is unavailable
  std::atomic<int> done{0};
  parallel_for(
      image_count_,
      [&](int i) {
        const cv::Mat colour = cv::imread(images[i].image_path, cv::IMREAD_COLOR);
        if (colour.empty()) throw std::runtime_error(images[i].image_path + ": cannot read image");
        const FitState truth = state_of_shape(model, images[i].shape);
        if (n_det) {
          DetectorSet det;
          {
            std::lock_guard<std::mutex> lock(pool_mutex);
            if (!pool.empty()) det = std::move(pool.back()), pool.pop_back();
          }
          if (det.empty()) det = make_set();
          for (size_t d = 0; d < n_det; ++d) {
            const std::vector<cv::Rect> boxes = det[d]->detect(colour, PixelLayout::bgr());
            if (const cv::Rect* b = box_of_face(boxes, images[i].shape)) {
              detected[d][i] = 1;
              relations[d][i] = relate(truth, *b);
            }
          }
          std::lock_guard<std::mutex> lock(pool_mutex);
          pool.push_back(std::move(det));
        }
        square_relations[i] = relate(truth, bounding_square(images[i].shape));
        cv::Mat grey;
        to_grey(colour, PixelLayout::bgr(), grey);
        // Room for every perturbation around the face.
        const cv::Rect roi = region_around(images[i].shape, grey.size(), 1.2);
        Crop& c = crops_[i];
        c.grey = grey(roi).clone();
        c.shape = images[i].shape;
        c.shape.col(0).array() -= roi.x;
        c.shape.col(1).array() -= roi.y;
        c.origin = i;
        if (options.progress) options.progress("reading fitting images", ++done, image_count_);
      },
      options.threads);
  for (double s : options.extra_resolutions) {
    if (!(s > 0.05 && s < 1)) throw std::invalid_argument("extra resolutions must be between 0.05 and 1");
    for (int i = 0; i < image_count_; ++i) {
      Crop r;
      cv::resize(crops_[i].grey, r.grey, cv::Size(), s, s, cv::INTER_AREA);
      const double sx = static_cast<double>(r.grey.cols) / crops_[i].grey.cols;
      const double sy = static_cast<double>(r.grey.rows) / crops_[i].grey.rows;
      r.shape = crops_[i].shape;
      r.shape.col(0) = (r.shape.col(0).array() + 0.5) * sx - 0.5;
      r.shape.col(1) = (r.shape.col(1).array() + 0.5) * sy - 0.5;
      r.origin = i;
      crops_.push_back(std::move(r));
    }
  }
  if (options.mirror) {
    const size_t unmirrored = crops_.size();
    for (size_t i = 0; i < unmirrored; ++i) {
      Crop m;
      cv::flip(crops_[i].grey, m.grey, 1);
      m.shape = mirror_shape(scheme, crops_[i].shape, m.grey.cols);
      m.origin = crops_[i].origin;
      crops_.push_back(std::move(m));
    }
  }

  if (!learn_calibrations) {
    calibrations_ = options.calibrations;
    for (auto& c : calibrations_) c.training_images = image_count_;
    return;
  }

  // Each detector's calibration: the truth's pose relative to its box. With
  // too few detections (e.g. synthetic faces) the landmarks' bounding square
  // stands in for the box.
  const Shape& ref = model.frame.reference_shape;
  const double ref_width = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
  for (size_t d = 0; d < n_det; ++d) {
    const long found = std::count(detected[d].begin(), detected[d].end(), 1);
    const bool use_detections = found >= 5;
    std::vector<double> ratio, ox, oy, rot;
    for (int i = 0; i < image_count_; ++i) {
      if (use_detections && !detected[d][i]) continue;
      const BoxRelation& r = use_detections ? relations[d][i] : square_relations[i];
      ratio.push_back(r.ratio), ox.push_back(r.offset_x), oy.push_back(r.offset_y), rot.push_back(r.rotation);
    }
    DetectorCalibration c = settings[d];
    c.scale_ratio = median(ratio);
    c.offset_x = median(ox);
    c.offset_y = median(oy);
    std::vector<double> rel_scale, offsets;
    for (double r : ratio) rel_scale.push_back(std::log(r / c.scale_ratio));
    c.scale_sd = robust_sd(rel_scale);
    for (size_t k = 0; k < ox.size(); ++k)
      offsets.push_back(std::hypot(ox[k] - c.offset_x, oy[k] - c.offset_y) / std::sqrt(2.0));
    // Offsets are in box widths; perturbations want face widths.
    c.offset_sd = median(offsets) * 1.4826 / std::max(1e-9, c.scale_ratio * ref_width);
    c.rotation_sd = robust_sd(rot);
    c.calibration_images = static_cast<int>(found);
    c.training_images = image_count_;
    calibrations_.push_back(c);
  }
}

FittingData train_fitting(const Model& model, const FittingTrainingSet& set, const FitterTrainingOptions& options,
                          const std::vector<int>& train, const std::vector<int>& validation,
                          FitterTrainingReport* report) {
  const auto t_start = std::chrono::steady_clock::now();
  if (options.stage_widths.empty()) throw std::invalid_argument("the cascade needs at least one stage");
  auto progress = [&](const std::string& stage, int done, int total) {
    if (options.progress) options.progress(stage, done, total);
  };
  const LandmarkScheme& scheme = *model.scheme;
  FitterTrainingReport local_report;
  FitterTrainingReport& rep = report ? *report : local_report;
  rep = FitterTrainingReport();

  FittingData fd;
  fd.working_face_width = options.working_face_width;
  fd.outline_margin = options.outline_margin;
  fd.shape_limit = options.shape_limit;
  fd.samples_per_image = options.samples_per_image;
  fd.quality.frame_width = options.quality_width;
  fd.detectors = set.calibrations();
  const DetectorCalibration spread = widest_spread(fd.detectors);

  // Which crops learn and which validate (mirrored copies follow their image).
  std::vector<char> in_train(set.image_count(), train.empty() ? 1 : 0), in_validation(set.image_count(), 0);
  for (int i : train) in_train.at(i) = 1;
  for (int i : validation) in_validation.at(i) = 1, in_train.at(i) = 0;
  const auto& crops = set.crops();
  std::vector<int> train_crops, validation_crops;
  for (size_t c = 0; c < crops.size(); ++c) {
    if (in_train[crops[c].origin]) train_crops.push_back(static_cast<int>(c));
    if (in_validation[crops[c].origin] && crops[c].origin == static_cast<int>(c)) validation_crops.push_back(static_cast<int>(c));
  }
  if (train_crops.size() < 2) throw std::runtime_error("fitting needs at least two training images");
  std::vector<FitState> truth(crops.size());
  for (size_t c = 0; c < crops.size(); ++c) truth[c] = state_of_shape(model, crops[c].shape);

  FeatureSampler sampler(model, [&] {
    std::vector<double> w = options.stage_widths;
    w.push_back(options.quality_width);
    return w;
  }(), options.working_face_width, options.outline_margin);
  const Eigen::VectorXd limits = options.shape_limit * model.shape.variances.cwiseSqrt();
  const int k = model.shape.modes();
  const Shape& ref = model.frame.reference_shape;
  const double ref_width = ref.col(0).maxCoeff() - ref.col(0).minCoeff();

  auto error_of = [&](const Sample& s) {
    return normalised_error(scheme, shape_in_image(model, s.state), crops[s.crop].shape);
  };
  auto mean_error = [&](const std::vector<Sample>& set_of) {
    double sum = 0;
    int n = 0;
    for (const auto& s : set_of)
      if (s.usable) sum += error_of(s), ++n;
    return n ? sum / n : 0.0;
  };
  auto make_samples = [&](const std::vector<int>& which, int per_crop, std::mt19937& gen) {
    std::vector<Sample> out;
    out.reserve(which.size() * per_crop);
    for (int c : which)
      for (int s = 0; s < per_crop; ++s) {
        Sample smp;
        smp.crop = c;
        smp.state = perturbed_start(model, truth[c], spread, s % 2 == 0, gen);
        out.push_back(std::move(smp));
      }
    parallel_for(
        static_cast<int>(out.size()),
        [&](int s) { out[s].usable = sampler.prepare(crops[out[s].crop].grey, PixelLayout::grey(), out[s].state, out[s].wi); },
        options.threads);
    return out;
  };
  auto run_cascade = [&](std::vector<Sample>& run_on) {
    parallel_for(
        static_cast<int>(run_on.size()),
        [&](int s) {
          Sample& smp = run_on[s];
          if (!smp.usable) return;
          Eigen::VectorXf features(sampler.max_count()), delta;
          run_stages(sampler, fd.stages, limits, smp.wi, smp.state, features, delta, 0, -1);
        },
        options.threads);
  };

  // Simulated starts: half like a detection, half like the previous frame.
  std::mt19937 gen(options.seed);
  std::vector<Sample> samples = make_samples(train_crops, options.samples_per_image, gen);
  const int n_samples = static_cast<int>(samples.size());
  rep.start_error = mean_error(samples);

  // The cascade: each stage learns from where the previous ones left the samples.
  for (size_t t = 0; t < options.stage_widths.size(); ++t) {
    const double width = options.stage_widths[t];
    const int f = sampler.count(width);
    RowMatrixF X(n_samples, f), Y(n_samples, 4 + k);
    parallel_for(
        n_samples,
        [&](int s) {
          Sample& smp = samples[s];
          if (!smp.usable) {
            X.row(s).setZero();
            Y.row(s).setZero();
            return;
          }
          sampler.sample(smp.wi, smp.state, width, X.row(s).data());
          const FitState& goal = truth[smp.crop];
          Y.row(s).head<4>() = similarity_params(smp.state.pose.inverse().compose(goal.pose)).cast<float>().transpose();
          Y.row(s).tail(k) = (goal.params - smp.state.params).cast<float>().transpose();
        },
        options.threads);
    progress("learning fitting stage", static_cast<int>(t + 1), static_cast<int>(options.stage_widths.size()));
    RegressionStage stage;
    stage.frame_width = width;
    stage.weights = ridge_regression(X, Y, options.ridge);
    parallel_for(
        n_samples,
        [&](int s) {
          if (!samples[s].usable) return;
          Eigen::VectorXf delta;
          regression_update(stage, X.row(s).transpose(), delta);
          apply_update(delta, limits, samples[s].state);
        },
        options.threads);
    fd.stages.push_back(std::move(stage));
    rep.stage_errors.push_back(mean_error(samples));
  }

  // Fit quality: PCA of features at the truth; threshold between the quality
  // of good fits and of wrong ones.
  if (options.learn_quality) {
    progress("learning fit quality", 0, 1);
    const int fq = sampler.count(options.quality_width);
    Eigen::MatrixXd truth_features(static_cast<Eigen::Index>(train_crops.size()), fq);
    parallel_for(
        static_cast<int>(train_crops.size()),
        [&](int i) {
          const int c = train_crops[i];
          WorkingImage wi;
          Eigen::VectorXf v = Eigen::VectorXf::Zero(fq);
          if (sampler.prepare(crops[c].grey, PixelLayout::grey(), truth[c], wi)) sampler.sample(wi, truth[c], options.quality_width, v.data());
          truth_features.row(i) = v.cast<double>().transpose();
        },
        options.threads);
    const PcaResult qp = pca(truth_features, ModeSelection::count(options.quality_modes));
    fd.quality.mean = qp.mean.cast<float>();
    fd.quality.basis = qp.basis.cast<float>();

    // The threshold is learnt from qualities measured as on unseen frames:
    // each image is judged by a quality model of the other half of the images
    // (halves in name order, so that neighbouring video frames do not share one).
    std::vector<int> origins;
    for (int c : train_crops) origins.push_back(crops[c].origin);
    std::vector<int> sorted_origins = origins;
    std::sort(sorted_origins.begin(), sorted_origins.end());
    const int split = sorted_origins[sorted_origins.size() / 2];
    QualityModel fold_model[2];
    for (int fold = 0; fold < 2; ++fold) {
      std::vector<int> rows;
      for (size_t i = 0; i < origins.size(); ++i)
        if ((origins[i] < split) == (fold == 0)) rows.push_back(static_cast<int>(i));
      const Eigen::MatrixXd part = truth_features(rows, Eigen::all);
      const PcaResult fp = pca(part, ModeSelection::count(std::min<int>(options.quality_modes, static_cast<int>(part.rows()) - 1)));
      fold_model[fold].mean = fp.mean.cast<float>();
      fold_model[fold].basis = fp.basis.cast<float>();
    }
    auto held_out_quality = [&](Sample& s) {
      Eigen::VectorXf v(fq);
      sampler.sample(s.wi, s.state, options.quality_width, v.data());
      return quality_of_features(fold_model[crops[s.crop].origin < split ? 1 : 0], v);
    };

    std::vector<double> good, bad;
    std::vector<double> q_all(samples.size(), -1), e_all(samples.size(), 0);
    parallel_for(
        n_samples,
        [&](int s) {
          if (!samples[s].usable) return;
          q_all[s] = held_out_quality(samples[s]);
          e_all[s] = error_of(samples[s]);
        },
        options.threads);
    for (int s = 0; s < n_samples; ++s)
      if (q_all[s] >= 0 && e_all[s] < 0.05) good.push_back(q_all[s]);

    // Wrong fits: starts far off the face, run through the whole cascade.
    std::vector<Sample> wrong;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int c : train_crops)
      for (int r = 0; r < 3; ++r) {
        Sample smp;
        smp.crop = c;
        Similarity2 p;
        const double angle = 0.25 * (u(gen) - 0.5), dir = 2 * M_PI * u(gen), dist = (0.45 + 0.6 * u(gen)) * ref_width;
        p.scale = std::exp(0.8 * (u(gen) - 0.5));
        p.rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
        p.translation << dist * std::cos(dir), dist * std::sin(dir);
        smp.state.pose = truth[c].pose.compose(p);
        smp.state.params = Eigen::VectorXd::Zero(k);
        wrong.push_back(std::move(smp));
      }
    parallel_for(
        static_cast<int>(wrong.size()),
        [&](int s) { wrong[s].usable = sampler.prepare(crops[wrong[s].crop].grey, PixelLayout::grey(), wrong[s].state, wrong[s].wi); },
        options.threads);
    run_cascade(wrong);
    std::vector<double> wrong_q(wrong.size(), -1);
    parallel_for(
        static_cast<int>(wrong.size()),
        [&](int s) {
          if (wrong[s].usable && error_of(wrong[s]) > 0.15) wrong_q[s] = held_out_quality(wrong[s]);
        },
        options.threads);
    for (double q : wrong_q)
      if (q >= 0) bad.push_back(q);
    rep.bad_samples = static_cast<int>(bad.size());

    // The threshold that misjudges the fewest good and bad fits, a lost good
    // fit counting `quality_miss_weight` times a kept wrong one (unseen people
    // and cameras score lower than held-out training images, and a wrong fit
    // seldom survives the next frames).
    std::sort(good.begin(), good.end());
    std::sort(bad.begin(), bad.end());
    double best_t = good.empty() ? 0.5 : good[good.size() / 100] * 0.9;
    if (!good.empty() && bad.size() >= 10) {
      std::vector<double> values = good;
      values.insert(values.end(), bad.begin(), bad.end());
      std::sort(values.begin(), values.end());
      std::vector<double> candidates, costs;
      for (size_t i = 0; i + 1 < values.size(); ++i) {
        const double t = 0.5 * (values[i] + values[i + 1]);
        const double miss = static_cast<double>(std::lower_bound(good.begin(), good.end(), t) - good.begin()) / good.size();
        const double accept = static_cast<double>(bad.end() - std::lower_bound(bad.begin(), bad.end(), t)) / bad.size();
        candidates.push_back(t);
        costs.push_back(options.quality_miss_weight * miss + accept);
      }
      const double best_cost = *std::min_element(costs.begin(), costs.end());
      size_t lo = costs.size(), hi = 0;
      for (size_t i = 0; i < costs.size(); ++i)
        if (costs[i] <= best_cost + 1e-12) lo = std::min(lo, i), hi = i;
      // Any threshold between values[lo] and values[hi + 1] judges as well:
      // take one a quarter of the way up from the wrong fits, since faces of
      // other resolutions and lighting score lower than the training frames.
      best_t = values[lo] + 0.25 * (values[hi + 1] - values[lo]);
      rep.quality_error_rate = best_cost / 2;
    }
    fd.quality.threshold = std::clamp(best_t, 0.0, 1.0);
    fd.quality.good_median = good.empty() ? 0 : good[good.size() / 2];
    fd.quality.bad_median = bad.empty() ? 0 : bad[bad.size() / 2];
    progress("learning fit quality", 1, 1);
  }

  // Validation: the whole cascade on images it never saw.
  if (!validation_crops.empty()) {
    std::mt19937 vgen(options.seed + 1);
    std::vector<Sample> held = make_samples(validation_crops, 2, vgen);
    run_cascade(held);
    rep.validation_error = mean_error(held);
    fd.validation_error = rep.validation_error;
  }
  fd.training_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return fd;
}

FittingData train_fitting(const Model& model, const std::vector<TrainingImage>& images,
                          const FitterTrainingOptions& options, FitterTrainingReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  const FittingTrainingSet set(model, images, options);
  FittingData fd = train_fitting(model, set, options, {}, {}, report);
  fd.training_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fd;
}

Model with_shape_modes(const Model& model, int modes) {
  if (modes < 1 || modes > model.shape.modes())
    throw std::invalid_argument("the model has " + std::to_string(model.shape.modes()) + " shape modes, not " +
                                std::to_string(modes));
  Model m;
  m.scheme = model.scheme;
  m.frame = model.frame;
  m.texture_frame = model.texture_frame;
  m.shape = model.shape;
  m.shape.basis = model.shape.basis.leftCols(modes);
  m.shape.variances = model.shape.variances.head(modes);
  return m;
}

ShapeModeChoice choose_shape_modes(const Model& model, const FittingTrainingSet& set,
                                   const FitterTrainingOptions& options, const std::vector<int>& candidates,
                                   int validation_every) {
  std::vector<int> train, validation;
  for (int i = 0; i < set.image_count(); ++i)
    (i % validation_every == validation_every - 1 ? validation : train).push_back(i);
  if (validation.empty() || train.size() < 2) throw std::runtime_error("too few images to choose shape modes by validation");
  FitterTrainingOptions quick = options;
  quick.learn_quality = false;
  quick.samples_per_image = std::max(4, options.samples_per_image / 3);
  ShapeModeChoice choice;
  double best = 1e300;
  for (int k : candidates) {
    if (k < 1 || k > model.shape.modes()) continue;
    FitterTrainingReport rep;
    train_fitting(with_shape_modes(model, k), set, quick, train, validation, &rep);
    choice.errors.emplace_back(k, rep.validation_error);
    best = std::min(best, rep.validation_error);
    if (options.progress) options.progress("choosing shape modes", static_cast<int>(choice.errors.size()),
                                           static_cast<int>(candidates.size()));
  }
  if (choice.errors.empty()) throw std::runtime_error("no candidate number of shape modes fits the model");
  for (const auto& [k, e] : choice.errors)
    if (e <= 1.03 * best) {
      choice.modes = k;
      break;
    }
  return choice;
}

}  // namespace aam
