#include "aam/tracker.h"
#include "aam/timing.h"
#include "aam/warp.h"

#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>

namespace aam {
namespace {

const FittingData& fitting_of(const std::shared_ptr<const Model>& model) {
  if (!model || !model->fitting) throw std::invalid_argument("the model has no fitting data (train it with aamtool train)");
  if (model->fitting->calibrations.empty()) throw std::invalid_argument("the model has no face detector calibration");
  return *model->fitting;
}

// The starting state the calibration predicts for a detector box: the mean
// shape, upright, scaled and placed relative to the box (the calibration's
// learnt scale ratio and centre offset, fitting_data.h).
FitState state_from_box(const Model& model, const DetectorCalibration& c, const cv::Rect& box) {
  FitState s;
  s.pose.scale = box.width * c.scale_ratio;
  s.pose.translation << box.x + 0.5 * box.width + box.width * c.offset_x, box.y + 0.5 * box.height + box.width * c.offset_y;
  s.params = Eigen::VectorXd::Zero(model.shape.modes());
  return s;
}

}  // namespace

ChosenDetector detector_for(const std::shared_ptr<const Model>& model, std::unique_ptr<FaceDetector> detector,
                            const std::string& wanted) {
  const FittingData& fd = fitting_of(model);
  if (!detector) return make_detector_for(fd, wanted);
  const DetectorCalibration* c = fd.calibration_for(detector->name());
  return {std::move(detector), c ? *c : fd.calibrations.front()};
}

double tracking_threshold(const Model& model, const TrackerOptions& options) {
  if (options.quality_threshold >= 0) return options.quality_threshold;
  if (!model.fitting) throw std::invalid_argument("the model has no fitting data (train it with aamtool train)");
  return model.fitting->quality.threshold;
}

FaceFitting::FaceFitting(std::shared_ptr<const Model> model, const DetectorCalibration& calibration,
                         const TrackerOptions& options)
    : model_(model),
      calibration_(calibration),
      box_starts_(std::max(1, options.box_starts)),
      starts_in_doubt_(box_starts_ > 1 ? std::max(0, options.box_starts_in_doubt) : 0),
      confirmations_(box_starts_ > 1 ? std::max(0, options.box_confirmations) : 0),
      confirm_agreement_(options.confirm_agreement),
      agreement_{options.start_agreement, options.confident_quality, options.confident_agreement},
      keep_margin_(options.keep_margin),
      follow_stages_(options.follow_stages > 0 ? options.follow_stages : -1),
      fitter_(model) {
  set_up_appearance(std::max(1, options.appearance_step));
  if (options.refine_eyelids && !model_->fitting->eyelids.empty()) {
    eyelids_ = std::make_unique<EyelidRefiner>(model_->fitting->eyelids, *model_->scheme);
    shape_limits_ =
        kRefinedShapeLimitFactor * model_->fitting->shape_limit * model_->shape.variances.cwiseSqrt();
  }
  texture_projection_.resize(model_->texture.modes());
  const size_t starts = static_cast<size_t>(box_starts_ + starts_in_doubt_ + confirmations_);
  start_landmarks_.resize(starts);
  start_states_.resize(starts);
  start_qualities_.resize(starts);
  start_good_.resize(starts);
  start_near_.resize(starts);
  const Shape& ref = model_->reference_frame.reference_shape;
  reference_width_ = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
}

namespace {

// The boxes of the texture frame that the appearance samples at every pixel:
// around the mouth and each eye, their landmarks' box grown by a tenth of its
// larger side (TrackerOptions::appearance_step says why).
std::vector<cv::Rect> expression_boxes(const TextureFrame& tf, const LandmarkScheme& scheme) {
  std::vector<cv::Rect> boxes;
  const auto add = [&](const std::vector<int>& points) {
    if (points.empty()) return;
    Eigen::Vector2d low = Eigen::Vector2d::Constant(1e300), high = -low;
    for (int i : points) {
      low = low.cwiseMin(tf.vertices().row(i).transpose());
      high = high.cwiseMax(tf.vertices().row(i).transpose());
    }
    const double grow = 0.1 * (high - low).maxCoeff();
    boxes.emplace_back(cv::Point(static_cast<int>(std::floor(low.x() - grow)), static_cast<int>(std::floor(low.y() - grow))),
                       cv::Point(static_cast<int>(std::ceil(high.x() + grow)) + 1,
                                 static_cast<int>(std::ceil(high.y() + grow)) + 1));
  };
  add(scheme.mouth_outline);
  for (const char* eye : {"left_eye", "right_eye"})
    if (const LandmarkGroup* group = scheme.group(eye)) add(group->points);
  return boxes;
}

}  // namespace

void FaceFitting::set_up_appearance(int step) {
  const auto& pixels = model_->texture_frame->pixels();
  const Eigen::MatrixXf& basis = model_->texture.basis;
  appearance_pixels_.clear();
  std::vector<Eigen::Index> kept;
  const std::vector<cv::Rect> whole = expression_boxes(*model_->texture_frame, *model_->scheme);
  for (size_t k = 0; k < pixels.size(); ++k) {
    const cv::Point at(pixels[k].x, pixels[k].y);
    if ((at.x % step == 0 && at.y % step == 0) ||
        std::any_of(whole.begin(), whole.end(), [&](const cv::Rect& r) { return r.contains(at); })) {
      appearance_pixels_.push_back(pixels[k]);
      kept.push_back(static_cast<Eigen::Index>(k));
    }
  }
  const Eigen::Index n = static_cast<Eigen::Index>(kept.size()), modes = basis.cols();
  if (kept.size() == pixels.size() || 3 * n < 4 * modes) {
    // All of them (or too few equations for the modes, a tiny frame): the
    // projection is the basis itself.
    appearance_pixels_ = pixels;
    appearance_mean_ = model_->texture.mean;
    appearance_projection_ = QuantisedMatrix(basis);
  } else {
    Eigen::MatrixXd rows(3 * n, modes);
    appearance_mean_.resize(3 * n);
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index c = 0; c < 3; ++c) {
        const Eigen::Index from = 3 * kept[static_cast<size_t>(i)] + c;
        rows.row(3 * i + c) = basis.row(from).cast<double>();
        appearance_mean_(3 * i + c) = model_->texture.mean(from);
      }
    // The least-squares parameters of a texture t of those rows are
    // (RᵀR)⁻¹ Rᵀ t; their transpose R (RᵀR)⁻¹ is what is kept (on all the
    // pixels RᵀR is the identity, and it is the basis).
    const Eigen::MatrixXd gram = rows.transpose() * rows;
    const Eigen::MatrixXd projection_t = rows * gram.ldlt().solve(Eigen::MatrixXd::Identity(modes, modes));
    appearance_projection_ = QuantisedMatrix(projection_t.cast<float>());
  }
  texture_.resize(3 * static_cast<Eigen::Index>(appearance_pixels_.size()));
}

bool FaceFitting::fit_inside(const ImageView& frame, TrackResult& r, int last_stage) {
  FitState& state = r.state;
  if (!fitter_.prepare(frame, state, working_)) return false;
  fitter_.run(working_, state, 0, last_stage);
  r.quality = fitter_.quality(working_, state);
  r.landmarks = shape_in_image(*model_, state);
  // The face must lie mostly inside the frame to be believed.
  const double cx = r.landmarks.col(0).mean(), cy = r.landmarks.col(1).mean();
  return cx >= 0 && cy >= 0 && cx < frame.width && cy < frame.height;
}

bool FaceFitting::fit(const ImageView& frame, TrackResult& r, double threshold) {
  return fit_inside(frame, r, follow_stages_) && r.quality >= threshold;
}

bool FaceFitting::fit_box(const ImageView& frame, const cv::Rect& box, TrackResult& r, double threshold) {
  const FitState predicted = state_from_box(*model_, calibration_, box);
  const double shift = calibration_.offset_sd * predicted.pose.scale * reference_width_;
  // Each start's fit is kept at its index in storage sized once (the
  // constructor) and reused from box to box. Fits from r.state as set.
  const auto fit_from_state = [&](int k) {
    r.quality = 0;
    r.landmarks.resize(0, 2);
    const bool inside = fit_inside(frame, r);
    const size_t i = static_cast<size_t>(k);
    start_landmarks_[i] = r.landmarks;
    start_states_[i] = r.state;
    start_qualities_[i] = r.landmarks.rows() > 0 ? r.quality : -1.0;
    start_good_[i] = inside && r.quality >= threshold;
    start_near_[i] = inside && r.quality >= threshold - keep_margin_;
  };
  const auto fit_start = [&](int k) {
    // Centre, left, right, up, down; then the same two spreads out, ...
    const int ring = (k + 3) / 4, dir = (k - 1) % 4;
    r.state = predicted;
    if (k > 0) {
      const double step = ring * shift * (dir % 2 ? 1 : -1);
      (dir < 2 ? r.state.pose.translation.x() : r.state.pose.translation.y()) += step;
    }
    fit_from_state(k);
  };
  for (int k = 0; k < box_starts_; ++k) fit_start(k);
  StartChoice choice = choose_start(start_landmarks_, start_qualities_, start_good_, start_near_, agreement_,
                                    static_cast<size_t>(box_starts_));
  // Where the first starts vouch for no fit, the extra ones (further out)
  // are tried too, and the choice is made again among all of them; a fit the
  // first starts vouch for stays as it is.
  if (starts_in_doubt_ > 0 && !(choice.good && choice.agree)) {
    for (int k = box_starts_; k < box_starts_ + starts_in_doubt_; ++k) fit_start(k);
    choice = choose_start(start_landmarks_, start_qualities_, start_good_, start_near_, agreement_,
                          static_cast<size_t>(box_starts_ + starts_in_doubt_));
  }
  // Where still none is vouched for, the best good fit is tested by restarts
  // from it (TrackerOptions::box_confirmations).
  if (confirmations_ > 0 && choice.start >= 0 && !(choice.good && choice.agree) &&
      start_good_[static_cast<size_t>(choice.start)]) {
    const int first = box_starts_ + starts_in_doubt_;
    confirm_from_ = start_states_[static_cast<size_t>(choice.start)];
    for (int c = 0; c < confirmations_; ++c) {
      // Half a spread left and right; more, further out.
      r.state = confirm_from_;
      r.state.pose.translation.x() += 0.5 * shift * (c % 2 ? 1 : -1) * (1 + c / 2);
      fit_from_state(first + c);
    }
    if (const int confirmed = confirmed_start(first); confirmed >= 0) {
      choice.start = confirmed;
      choice.agree = choice.good = true;
      choice.agreeing = confirmations_ - 1;
    }
  }
  if (choice.start < 0) return false;
  // A single start has nothing to disagree with.
  r.starts_agree = choice.agree || box_starts_ == 1;
  const size_t chosen = static_cast<size_t>(choice.start);
  r.state = start_states_[chosen];
  r.quality = start_qualities_[chosen];
  r.landmarks = start_landmarks_[chosen];
  return choice.good;
}

namespace {

// A fit's size, against which fits are compared: the larger side of its
// landmarks' extent.
double fit_size(const Shape& fit) {
  return std::max(fit.col(0).maxCoeff() - fit.col(0).minCoeff(), fit.col(1).maxCoeff() - fit.col(1).minCoeff());
}

// How far apart two fits of the same points end: their landmarks' mean distance.
double fit_distance(const Shape& a, const Shape& b) { return (a - b).rowwise().norm().mean(); }

}  // namespace

int FaceFitting::confirmed_start(int first) const {
  int best = -1;
  for (int c = first; c < first + confirmations_; ++c) {
    const size_t i = static_cast<size_t>(c);
    if (!start_good_[i]) return -1;
    if (best < 0 || start_qualities_[i] > start_qualities_[static_cast<size_t>(best)]) best = c;
  }
  const double size = fit_size(start_landmarks_[static_cast<size_t>(best)]);
  for (int a = first; a < first + confirmations_; ++a)
    for (int b = a + 1; b < first + confirmations_; ++b) {
      const Shape& fa = start_landmarks_[static_cast<size_t>(a)];
      const Shape& fb = start_landmarks_[static_cast<size_t>(b)];
      if (fa.rows() != fb.rows() || fit_distance(fa, fb) > confirm_agreement_ * size) return -1;
    }
  return best;
}

namespace {

// How many other fits ended on the same face as fit k.
int agreeing_fits(const std::vector<Shape>& fits, const std::vector<double>& qualities, size_t count, size_t k,
                  const StartAgreement& a) {
  const Shape& fit = fits[k];
  if (fit.rows() == 0) return 0;
  const double size = fit_size(fit);
  const double tolerance = qualities[k] >= a.confident_quality ? std::max(a.agreement, a.confident_agreement) : a.agreement;
  int agreeing = 0;
  for (size_t j = 0; j < count; ++j) {
    if (j == k || fits[j].rows() != fit.rows()) continue;
    agreeing += fit_distance(fits[j], fit) <= tolerance * size;
  }
  return agreeing;
}

}  // namespace

StartChoice choose_start(const std::vector<Shape>& fits, const std::vector<double>& qualities,
                         const std::vector<char>& good, const std::vector<char>& near, const StartAgreement& agreement,
                         size_t count) {
  count = std::min(count, fits.size());
  StartChoice c;
  for (size_t k = 0; k < count; ++k)
    if (fits[k].rows() > 0 && (c.start < 0 || qualities[k] > qualities[static_cast<size_t>(c.start)]))
      c.start = static_cast<int>(k);
  if (c.start < 0) return c;
  const size_t best = static_cast<size_t>(c.start);
  c.agreeing = agreeing_fits(fits, qualities, count, best, agreement);
  c.agree = c.agreeing > 0;
  // A fit that three or more starts ended on is good a little under the
  // threshold too (`near`: as far under it as a tracked face is kept): on
  // HELEN 0-199 that pasted 3 more faces, none of them over NME 0.1
  // (docs/results.md, "Only good fits are pasted").
  const auto good_enough = [&](size_t k, int agreeing) { return good[k] || (near[k] && agreeing >= 2); };
  c.good = good_enough(best, c.agreeing);
  if (c.agree) return c;
  // The best fit stands alone. Where three or more others ended on one face,
  // that agreement vouches for their fit more than a quality measure a wrong
  // minimum can fool; the best of them is taken if it is good enough. (Two
  // was too few: on HELEN 0-199 it pasted a fit of NME 0.27.)
  int agreed = -1, agreed_by = 0;
  for (size_t k = 0; k < count; ++k) {
    if (k == best || fits[k].rows() == 0 || (agreed >= 0 && qualities[k] <= qualities[static_cast<size_t>(agreed)]))
      continue;
    const int n = agreeing_fits(fits, qualities, count, k, agreement);
    if (n >= 2 && good_enough(k, n)) agreed = static_cast<int>(k), agreed_by = n;
  }
  if (agreed >= 0) {
    c.start = agreed;
    c.agree = true;
    c.agreeing = agreed_by;
    c.good = true;
  }
  return c;
}

void FaceFitting::refit_if_better(const ImageView& frame, const cv::Rect& box, TrackResult& r, double threshold,
                                  const DetectorCalibration* calibration) {
  kept_.state = r.state;
  kept_.quality = r.quality;
  kept_.landmarks = r.landmarks;
  r.state = state_from_box(*model_, calibration ? *calibration : calibration_, box);
  if (!fit(frame, r, threshold) || r.quality < kept_.quality) {
    r.state = kept_.state;
    r.quality = kept_.quality;
    r.landmarks = kept_.landmarks;
  }
}

void FaceFitting::finish(const ImageView& frame, bool with_appearance, TrackResult& r) {
  if (!r.tracked) {
    r.landmarks.resize(0, 2);
    r.texture_params.resize(0);
    r.rho.resize(0);
    return;
  }
  if (eyelids_ && eyelids_->enabled()) {
    refined_ = r.landmarks;
    if (eyelids_->refine(frame, refined_)) {
      // What the transfer reads is the shape parameters: the refined points
      // are projected onto the model's shape space in the fit's pose (its
      // modes hold eyelids: dlib's landmarks of the webcam clip projected
      // onto the generic model's keep their eye opening at 0.93).
      r.state.params = model_->shape.project(r.state.pose.inverse().apply(refined_))
                           .cwiseMax(-shape_limits_)
                           .cwiseMin(shape_limits_);
      r.landmarks = shape_in_image(*model_, r.state);
    }
  }
  if (with_appearance) {
    sample_rgb(*model_->texture_frame, appearance_pixels_, r.landmarks, frame, texture_.data());
    centred_texture_ = texture_ - appearance_mean_;
    appearance_projection_.transpose_multiply(centred_texture_.data(), texture_projection_.data());
    r.texture_params = texture_projection_.cast<double>();
    model_->appearance_params(r.state.params, r.texture_params, weighted_params_, r.rho);
  } else {
    r.texture_params.resize(0);
    r.rho.resize(0);
  }
}

Tracker::Tracker(std::shared_ptr<const Model> model, const TrackerOptions& options)
    : Tracker(model, detector_for(model, nullptr, options.detector), options) {
  if (!options_.confirm_with_cascade || detector_->name() == kHaarCascade) return;
  if (const DetectorCalibration* c = model->fitting->calibration_for(kHaarCascade)) {
    try {
      confirmer_ = make_detector(*c);
      confirmer_calibration_ = *c;
    } catch (const DetectorUnavailable&) {
      // No cascade here: the detector confirms faces itself.
    }
  }
}

Tracker::Tracker(std::shared_ptr<const Model> model, std::unique_ptr<FaceDetector> detector,
                 const TrackerOptions& options)
    : Tracker(model, detector_for(model, std::move(detector)), options) {}

Tracker::Tracker(std::shared_ptr<const Model> model, ChosenDetector chosen, const TrackerOptions& options)
    : options_(options),
      detector_(std::move(chosen.detector)),
      fitting_(model, chosen.calibration, options) {
  threshold_ = tracking_threshold(*model, options_);
}

void Tracker::reset() {
  tracking_ = false;
  frames_since_detection_ = 0;
  frames_since_verification_ = 0;
  result_ = TrackResult();
}

void Tracker::finish(const cv::Mat& frame, const PixelLayout& layout) {
  result_.tracked = tracking_;
  fitting_.finish(frame, layout, options_.compute_appearance, result_);
}

bool Tracker::confirmed(const cv::Mat& frame, const PixelLayout& layout) {
  if (result_.quality >= threshold_ + options_.verify_margin) return true;
  // Just above the threshold, the first doubtful frame is checked at once and
  // later ones every interval; below it, every frame.
  if (result_.quality >= threshold_ &&
      frames_since_verification_++ % std::max(1, options_.verify_interval) != 0)
    return true;
  const Shape& s = result_.landmarks;
  const cv::Rect region = region_around(s, frame.size(), 0.4);
  const double face_width = s.col(0).maxCoeff() - s.col(0).minCoeff();
  const auto t0 = std::chrono::steady_clock::now();
  // The cheap confirmer first, if there is one; the detector where it sees nothing.
  std::vector<cv::Rect> boxes;
  const DetectorCalibration* calibration = &fitting_.calibration();
  if (confirmer_) {
    boxes = confirmer_->detect_near(frame, layout, region, face_width);
    calibration = &confirmer_calibration_;
  }
  const cv::Rect* box = box_of_face(boxes, s);
  if (!box) {
    boxes = detector_->detect_near(frame, layout, region, face_width);
    calibration = &fitting_.calibration();
    box = box_of_face(boxes, s);
  }
  result_.detect_ms += ms_since(t0);
  if (!box) return false;
  if (result_.quality < threshold_) {
    const auto t1 = std::chrono::steady_clock::now();
    fitting_.refit_if_better(frame, layout, *box, result_, threshold_ - options_.keep_margin, calibration);
    result_.fit_ms += ms_since(t1);
  }
  return true;
}

const TrackResult& Tracker::track(const cv::Mat& frame, const PixelLayout& layout) {
  result_.detected = false;
  result_.fit_ms = result_.detect_ms = 0;
  if (tracking_) {
    const auto t0 = std::chrono::steady_clock::now();
    // The previous pose, but the shape pulled towards the mean: a cascade's
    // own errors in the shape would otherwise carry on from frame to frame.
    result_.state.params *= options_.shape_carry;
    // A track is kept a little below the threshold a new one must reach,
    // while the detector confirms a face there (a blink, a hand passing).
    tracking_ = fitting_.fit(frame, layout, result_, threshold_ - options_.keep_margin);
    result_.fit_ms = ms_since(t0);
    if (tracking_) tracking_ = confirmed(frame, layout);
    if (result_.quality >= threshold_ + options_.verify_margin) frames_since_verification_ = 0;
  }
  if (!tracking_) {
    if (frames_since_detection_ % std::max(1, options_.detect_interval) == 0) {
      const TrackResult& r = detect(frame, layout, result_.fit_ms);
      frames_since_detection_ = tracking_ ? 0 : frames_since_detection_ + 1;
      return r;
    }
    ++frames_since_detection_;
  }
  finish(frame, layout);
  return result_;
}

const TrackResult& Tracker::detect_and_fit(const cv::Mat& frame, const PixelLayout& layout) {
  result_.detected = false;
  result_.fit_ms = result_.detect_ms = 0;
  return detect(frame, layout, 0.0);
}

const TrackResult& Tracker::fit_box(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box) {
  result_.detected = false;
  result_.detect_ms = 0;
  const auto t0 = std::chrono::steady_clock::now();
  tracking_ = fitting_.fit_box(frame, layout, box, result_, threshold_);
  result_.detected = tracking_;
  result_.fit_ms = ms_since(t0);
  finish(frame, layout);
  return result_;
}

const TrackResult& Tracker::detect(const cv::Mat& frame, const PixelLayout& layout, double earlier_fit_ms) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<cv::Rect> boxes = detector_->detect(frame, layout);
  result_.detect_ms = ms_since(t0);
  tracking_ = false;
  const auto t1 = std::chrono::steady_clock::now();
  // The largest face first; the first that fits well is taken.
  for (const auto& box : boxes) {
    if (fitting_.fit_box(frame, layout, box, result_, threshold_)) {
      tracking_ = true;
      result_.detected = true;
      break;
    }
  }
  result_.fit_ms = earlier_fit_ms + ms_since(t1);
  finish(frame, layout);
  return result_;
}

}  // namespace aam
