#include "aam/tracker.h"
#include "aam/timing.h"

#include <chrono>

namespace aam {
namespace {

const FittingData& fitting_of(const std::shared_ptr<const Model>& model) {
  if (!model || !model->fitting) throw std::invalid_argument("the model has no fitting data (train it with aamtool train)");
  if (model->fitting->detectors.empty()) throw std::invalid_argument("the model has no face detector calibration");
  return *model->fitting;
}

ChosenDetector with_calibration(const std::shared_ptr<const Model>& model, std::unique_ptr<FaceDetector> detector) {
  const FittingData& fd = fitting_of(model);
  if (!detector) throw std::invalid_argument("no face detector given");
  const DetectorCalibration* c = fd.calibration_for(detector->name());
  return {std::move(detector), c ? *c : fd.detectors.front()};
}

}  // namespace

Tracker::Tracker(std::shared_ptr<const Model> model, const TrackerOptions& options)
    : Tracker(model, make_detector_for(fitting_of(model), options.detector), options) {
  if (!options_.confirm_with_cascade || detector_->name() == kHaarCascade) return;
  if (const DetectorCalibration* c = model_->fitting->calibration_for(kHaarCascade)) {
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
    : Tracker(model, with_calibration(model, std::move(detector)), options) {}

Tracker::Tracker(std::shared_ptr<const Model> model, ChosenDetector chosen, const TrackerOptions& options)
    : model_(model),
      options_(options),
      fitter_(model),
      detector_(std::move(chosen.detector)),
      calibration_(std::move(chosen.calibration)) {
  threshold_ = options_.quality_threshold >= 0 ? options_.quality_threshold : model_->fitting->quality.threshold;
  texture_.resize(3 * model_->pixel_count());
  const Shape& ref = model_->frame.reference_shape;
  reference_width_ = ref.col(0).maxCoeff() - ref.col(0).minCoeff();
}

void Tracker::reset() {
  tracking_ = false;
  frames_since_detection_ = 0;
  frames_since_verification_ = 0;
  result_ = TrackResult();
}

bool Tracker::fit(const cv::Mat& frame, const PixelLayout& layout, double threshold) {
  FitState& state = result_.state;
  if (!fitter_.prepare(frame, layout, state, working_)) return false;
  fitter_.run(working_, state);
  result_.quality = fitter_.quality(working_, state);
  result_.landmarks = shape_in_image(*model_, state);
  // The face must lie mostly inside the frame to be believed.
  const double cx = result_.landmarks.col(0).mean(), cy = result_.landmarks.col(1).mean();
  const bool inside = cx >= 0 && cy >= 0 && cx < frame.cols && cy < frame.rows;
  return inside && result_.quality >= threshold;
}

bool Tracker::fit_from_box(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box, double threshold) {
  const FitState predicted = state_from_box(*model_, calibration_, box);
  const double shift = calibration_.offset_sd * predicted.pose.scale * reference_width_;
  bool best_good = false;
  double best_quality = -1;
  FitState best_state;
  Shape best_landmarks;
  for (int k = 0; k < std::max(1, options_.box_starts); ++k) {
    const int side = (k + 1) / 2 * (k % 2 ? -1 : 1);  // 0, -1, +1, -2, +2, ...
    result_.state = predicted;
    result_.state.pose.translation.x() += side * shift;
    result_.quality = 0;
    result_.landmarks.resize(0, 2);
    const bool good = fit(frame, layout, threshold);
    if (result_.landmarks.rows() > 0 && result_.quality > best_quality) {
      best_good = good;
      best_quality = result_.quality;
      best_state = result_.state;
      best_landmarks = result_.landmarks;
    }
  }
  if (best_quality < 0) return false;
  result_.state = best_state;
  result_.quality = best_quality;
  result_.landmarks = best_landmarks;
  return best_good;
}

void Tracker::finish(const cv::Mat& frame, const PixelLayout& layout) {
  result_.tracked = tracking_;
  if (!tracking_) {
    result_.landmarks.resize(0, 2);
    result_.texture_params.resize(0);
    result_.appearance.resize(0);
    return;
  }
  if (options_.compute_appearance) {
    sample_rgb(*model_->texture_frame, result_.landmarks, frame, layout, texture_.data());
    model_->texture.project(texture_, centred_texture_, texture_projection_, result_.texture_params);
    model_->appearance_params(result_.state.params, result_.texture_params, weighted_params_, result_.appearance);
  } else {
    result_.texture_params.resize(0);
    result_.appearance.resize(0);
  }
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
  const DetectorCalibration* calibration = &calibration_;
  if (confirmer_) {
    boxes = confirmer_->detect_near(frame, layout, region, face_width);
    calibration = &confirmer_calibration_;
  }
  const cv::Rect* box = box_of_face(boxes, s);
  if (!box) {
    boxes = detector_->detect_near(frame, layout, region, face_width);
    calibration = &calibration_;
    box = box_of_face(boxes, s);
  }
  result_.detect_ms += ms_since(t0);
  if (!box) return false;
  if (result_.quality < threshold_) {
    // Below the threshold the fit may have drifted off a face that is still
    // there: a fresh fit from the detector's box replaces it if it fits better.
    const FitState kept_state = result_.state;
    const double kept_quality = result_.quality;
    const Shape kept_landmarks = result_.landmarks;
    const auto t1 = std::chrono::steady_clock::now();
    result_.state = state_from_box(*model_, *calibration, *box);
    const bool refitted = fit(frame, layout, threshold_ - options_.keep_margin);
    result_.fit_ms += ms_since(t1);
    if (!refitted || result_.quality < kept_quality) {
      result_.state = kept_state;
      result_.quality = kept_quality;
      result_.landmarks = kept_landmarks;
    }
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
    tracking_ = fit(frame, layout, threshold_ - options_.keep_margin);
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
  tracking_ = fit_from_box(frame, layout, box, threshold_);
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
    if (fit_from_box(frame, layout, box, threshold_)) {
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
