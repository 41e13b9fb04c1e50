#include "aam/face_swap.h"
#include "aam/timing.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace aam {
namespace {


std::vector<std::shared_ptr<const Model>> one(std::shared_ptr<const Model> target) {
  return {std::move(target)};
}

}  // namespace

const char* outcome_name(FaceOutcome outcome) {
  switch (outcome) {
    case FaceOutcome::Swapped: return "swapped";
    case FaceOutcome::Concealed: return "concealed";
    case FaceOutcome::Drawn: return "drawn";
    default: return "untouched";
  }
}

void draw_track(ImageView& frame, const Shape& landmarks, bool tracked) {
  if (!tracked) return;
  const int radius = std::max(1, std::min(frame.width, frame.height) / 240);
  // Each dot is an opaque green disc (a patch, so that on Y'CbCr the chroma
  // at its edge is blended like a face's).
  thread_local cv::Mat dot;
  const int side = 2 * radius + 1;
  dot.create(side, side, CV_32FC4);
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      float* p = dot.ptr<float>(y) + 4 * x;
      const bool inside = (x - radius) * (x - radius) + (y - radius) * (y - radius) <= radius * radius;
      p[0] = inside ? 40.0f : 0.0f, p[1] = inside ? 255.0f : 0.0f, p[2] = p[0], p[3] = inside ? 1.0f : 0.0f;
    }
  for (int i = 0; i < landmarks.rows(); ++i) {
    const int cx = static_cast<int>(std::lround(landmarks(i, 0))), cy = static_cast<int>(std::lround(landmarks(i, 1)));
    blend_patch(frame, cv::Point(cx - radius, cy - radius), dot);
  }
}

void draw_track(cv::Mat& frame, const PixelLayout& layout, const Shape& landmarks, bool tracked) {
  ImageView view = ImageView::packed(frame, layout);
  draw_track(view, landmarks, tracked);
}

MultiFaceTrackerOptions FaceSwapper::tracker_options(const SwapOptions& o) {
  MultiFaceTrackerOptions t;
  t.tracker = o.tracker;
  t.max_faces = o.max_faces;
  t.background_detection = o.background_detection;
  t.detect_interval = o.detect_interval;
  t.linger_frames = o.linger_frames;
  // Faces beyond max_faces are found only to be hidden.
  t.report_all_faces = o.conceal != ConcealMode::None;
  return t;
}

FaceSwapper::FaceSwapper(std::shared_ptr<const Model> source, std::shared_ptr<const Model> target,
                         const SwapOptions& options, std::unique_ptr<FaceDetector> detector)
    : FaceSwapper(std::move(source), one(std::move(target)), options, std::move(detector)) {}

FaceSwapper::FaceSwapper(std::shared_ptr<const Model> source, std::vector<std::shared_ptr<const Model>> targets,
                         const SwapOptions& options, std::unique_ptr<FaceDetector> detector)
    : options_(options),
      tracker_(source, std::move(detector), tracker_options(options)) {
  if (targets.empty()) throw std::invalid_argument("face swap needs at least one target model");
  targets_.reserve(targets.size());
  for (const auto& t : targets) {
    if (!t) throw std::invalid_argument("face swap: a target model is missing");
    targets_.emplace_back(source, t, options);
  }
  set_weights(options.weights);
  requested_ = options;
  if (options.identity_frames < 0) throw std::invalid_argument("identity frames must not be negative");
  tracker_.set_compute_appearance(options.mode != SwapMode::Track);
}

void FaceSwapper::set_alpha(double alpha) {
  for (Target& t : targets_) t.transfer.set_alpha(alpha);
  options_.alpha = alpha;
}

void FaceSwapper::set_weights(const std::vector<double>& weights) {
  const LandmarkScheme& scheme = *targets_.front().transfer.target().scheme;
  weights_ = checked_weights(scheme, weights.empty() ? scheme.default_weights : weights);
  options_.weights = weights;
}

void FaceSwapper::set_mode(SwapMode mode) {
  if (mode == SwapMode::ExpressionTransfer && scene_.empty())
    throw std::invalid_argument(
        "expression-transfer needs a target-scene (a still image of the target model's person)");
  if (mode != options_.mode) {
    for (FaceState& s : states_) s.composite.reset();
    scene_composite_.reset();
  }
  options_.mode = mode;
  // Only a rendered face needs the tracked face's appearance.
  tracker_.set_compute_appearance(mode != SwapMode::Track);
}

void FaceSwapper::set_compositor_options(const CompositorOptions& options) {
  for (Target& t : targets_) t.compositor.set_options(options);
  options_.compositor = options;
}

void FaceSwapper::set_tracking(const SwapOptions& o) {
  tracker_.set_options(tracker_options(o));
  options_.conceal = o.conceal;
  options_.conceal_surroundings = o.conceal_surroundings;
  options_.max_faces = o.max_faces;
  options_.linger_frames = o.linger_frames;
  options_.detect_interval = o.detect_interval;
  options_.background_detection = o.background_detection;
}

void FaceSwapper::set_conceal(ConcealMode mode) {
  SwapOptions o = options_;
  o.conceal = mode;
  set_tracking(o);
}

void FaceSwapper::set_max_faces(int max_faces) {
  SwapOptions o = options_;
  o.max_faces = max_faces;
  set_tracking(o);
}

std::vector<std::string> FaceSwapper::update(const SwapOptions& want) {
  std::vector<std::string> refused;
  auto attempt = [&](const char* what, auto apply) {
    try {
      apply();
    } catch (const std::exception& e) {
      refused.push_back(std::string("refusing ") + what + ": " + e.what());
    }
  };
  // Compared with what was asked for last, not with what is in use: a value
  // refused once is not refused again every frame.
  const SwapOptions& had = requested_;
  if (want.alpha != had.alpha) attempt("alpha", [&] { set_alpha(want.alpha); });
  if (want.weights != had.weights) attempt("landmark-weights", [&] { set_weights(want.weights); });
  const CompositorOptions &a = want.compositor, &b = had.compositor;
  if (a.colour_transfer != b.colour_transfer || a.feather != b.feather ||
      a.placement_smoothing != b.placement_smoothing || a.colour_smoothing != b.colour_smoothing ||
      a.colour_samples != b.colour_samples)
    attempt("the compositing settings", [&] { set_compositor_options(want.compositor); });
  if (want.mode != had.mode) attempt("the mode", [&] { set_mode(want.mode); });
  options_.draw_landmarks = want.draw_landmarks;
  options_.conceal_surroundings = want.conceal_surroundings;
  if (want.conceal != had.conceal || want.max_faces != had.max_faces || want.linger_frames != had.linger_frames ||
      want.detect_interval != had.detect_interval || want.background_detection != had.background_detection)
    attempt("the tracking settings", [&] {
      SwapOptions o = options_;
      o.conceal = want.conceal;
      o.max_faces = want.max_faces;
      o.linger_frames = want.linger_frames;
      o.detect_interval = want.detect_interval;
      o.background_detection = want.background_detection;
      set_tracking(o);
    });
  requested_ = want;
  return refused;
}

void FaceSwapper::reset() {
  tracker_.reset();
  states_.clear();
  scene_composite_.reset();
  for (Target& t : targets_) t.compositor.reset();
}

void FaceSwapper::set_scene(const cv::Mat& scene) {
  if (scene.empty()) throw std::runtime_error("the target scene is empty");
  cv::Mat bgr;
  if (scene.channels() == 1)
    cv::cvtColor(scene, bgr, cv::COLOR_GRAY2BGR);
  else if (scene.channels() == 4)
    cv::cvtColor(scene, bgr, cv::COLOR_BGRA2BGR);
  else
    bgr = scene.clone();
  const auto& target = targets_.front().transfer.target_model();
  if (!target->fitting) throw std::runtime_error("the target model has no fitting data to find its face in the scene");
  // The scene is fitted once, from a face the detector found in it, as a
  // still picture (still_picture_options), and, like a tracked face the
  // detector confirms, its fit is kept down to keep_margin below the learnt
  // threshold. (The generic model fits lenna.png at 0.70, under its
  // threshold of 0.715.)
  TrackerOptions options = still_picture_options();
  const double threshold = std::max(0.0, tracking_threshold(*target, options) - options.keep_margin);
  options.quality_threshold = threshold;
  Tracker finder(target, options);
  const TrackResult& r = finder.detect_and_fit(bgr, PixelLayout::bgr());
  if (!r.tracked) {
    char quality[32];
    std::snprintf(quality, sizeof quality, "%.3f", threshold);
    throw std::runtime_error("no face of the target model was found in the scene (no fit of quality " +
                             std::string(quality) + " or more)");
  }
  scene_ = bgr;
  scene_shape_ = r.landmarks;
  scaled_size_ = cv::Size();
  scene_composite_.reset();
}

bool FaceSwapper::fit_scene_to(cv::Size size) {
  if (size == scaled_size_) return false;
  // Scaled to cover the frame without distortion, centred.
  const double s = std::max(static_cast<double>(size.width) / scene_.cols, static_cast<double>(size.height) / scene_.rows);
  const cv::Size covered(std::max(size.width, static_cast<int>(std::ceil(scene_.cols * s))),
                         std::max(size.height, static_cast<int>(std::ceil(scene_.rows * s))));
  cv::Mat big;
  cv::resize(scene_, big, covered, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  const int ox = (covered.width - size.width) / 2, oy = (covered.height - size.height) / 2;
  scaled_scene_ = big(cv::Rect(ox, oy, size.width, size.height)).clone();
  const double sx = static_cast<double>(covered.width) / scene_.cols, sy = static_cast<double>(covered.height) / scene_.rows;
  scaled_shape_ = scene_shape_;
  scaled_shape_.col(0) = (scene_shape_.col(0).array() + 0.5) * sx - 0.5 - ox;
  scaled_shape_.col(1) = (scene_shape_.col(1).array() + 0.5) * sy - 0.5 - oy;
  scaled_size_ = size;
  return true;
}

FaceSwapper::FaceState& FaceSwapper::state_of(int id) {
  for (FaceState& s : states_)
    if (s.id == id) return s;
  FaceState s;
  s.id = id;
  s.target = tracks_started_++ % static_cast<int>(targets_.size());
  if (options_.identity_frames > 0) s.identity = IdentityBaseline(options_.identity_frames);
  states_.push_back(std::move(s));
  return states_.back();
}

void FaceSwapper::conceal(const cv::Rect& region, ImageView& frame, FaceReport& report) {
  if (options_.conceal == ConcealMode::None) return;
  const auto t0 = std::chrono::steady_clock::now();
  if (!concealer_.conceal(frame, region, options_.conceal).empty()) report.outcome = FaceOutcome::Concealed;
  timings_.conceal_ms += ms_since(t0);
}

void FaceSwapper::conceal_around(const TrackedFace& face, ImageView& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  const Shape& points = face.fit.landmarks;
  outline_points_.resize(static_cast<size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    outline_points_[static_cast<size_t>(i)] =
        cv::Point2f(static_cast<float>(points(i, 0)), static_cast<float>(points(i, 1)));
  // Where the pasted face will lie: its target's mean face placed on the
  // head (an expression moves its outline a little; the kept part is drawn
  // smaller than both outlines).
  targets_[state_of(face.id).target].compositor.mean_outline_on(points, weights_, covered_points_);
  concealer_.conceal_around(frame, face.region, outline_points_, options_.conceal, covered_points_);
  timings_.conceal_ms += ms_since(t0);
}

void FaceSwapper::swap_face(const TrackedFace& face, FaceState& state, ImageView& frame, FaceReport& report) {
  const auto t0 = std::chrono::steady_clock::now();
  const TrackResult& r = face.fit;
  if (options_.identity_frames > 0) {
    state.identity.add(r.rho);
    rho_s_ = r.rho - state.identity.value();
  } else {
    rho_s_ = r.rho;
  }
  const bool onto_scene = options_.mode == SwapMode::ExpressionTransfer;
  Target& target = targets_[onto_scene ? 0 : state.target];
  target.transfer.synthesise(rho_s_, synth_shape_, synth_texture_);
  if (options_.eye_textures) apply_eye_textures(target.transfer.target().eye_textures, synth_shape_, synth_texture_.data());
  timings_.transfer_ms += ms_since(t0);
  const Shape& head = onto_scene ? scaled_shape_ : r.landmarks;
  CompositeState& composite = onto_scene ? scene_composite_ : state.composite;
  // A fit in doubt is drawn with the colours it had: what lies under it may
  // not be its face. A fit from the detector's box whose starts ended on the
  // same face is not in doubt whatever its quality: that agreement is what
  // vouches for it (a still photo's faces are all such fits, and matched
  // cautiously they kept a pale target face on tanned or warm-lit skin).
  const bool starts_vouch = face.started && !face.start_in_doubt && options_.tracker.box_starts > 1;
  const bool in_doubt = r.quality < tracker_.threshold() + options_.tracker.verify_margin && !starts_vouch;
  const cv::Rect drawn =
      target.compositor.draw(synth_shape_, synth_texture_, head, weights_, frame, composite, !in_doubt);
  timings_.composite += target.compositor.timings();
  if (!drawn.empty()) {
    report.outcome = FaceOutcome::Swapped;
    ++timings_.swapped;
  }
}

const std::vector<FaceReport>& FaceSwapper::process(ImageView& frame) {
  track(frame);
  return writes() ? composite(frame) : reports_;
}

const std::vector<FaceReport>& FaceSwapper::track(const ImageView& frame) {
  timings_ = SwapTimings();
  const auto t_start = std::chrono::steady_clock::now();
  const std::vector<TrackedFace>& faces = tracker_.track(frame);
  timings_.track_ms = tracker_.timings().fit_ms;
  timings_.detect_ms = tracker_.timings().detect_ms;

  // States of tracks that ended go (a face found again later is someone new).
  states_.erase(std::remove_if(states_.begin(), states_.end(),
                               [&](const FaceState& s) {
                                 return std::none_of(faces.begin(), faces.end(),
                                                     [&](const TrackedFace& f) { return f.id == s.id; });
                               }),
                states_.end());
  const std::vector<cv::Rect>& untracked = tracker_.untracked();
  reports_.resize(faces.size() + untracked.size());
  size_t k = 0;
  for (const TrackedFace& face : faces) {
    FaceReport& report = reports_[k++];
    report.id = face.id;
    report.outcome = FaceOutcome::Untouched;
    report.tracked = face.fit.tracked;
    report.started = face.started;
    report.vouched = face.vouched;
    report.quality = face.fit.quality;
    report.region = face.region;
    report.pose = face.fit.state.pose;
    if (face.fit.tracked)
      report.landmarks = face.fit.landmarks;
    else
      report.landmarks.resize(0, 2);
    report.target = face.fit.tracked ? state_of(face.id).target : -1;
  }
  for (const cv::Rect& box : untracked) {
    FaceReport& report = reports_[k++];
    report = FaceReport();
    report.region = box;
  }
  timings_.total_ms = ms_since(t_start);
  return reports_;
}

bool FaceSwapper::writes() const {
  const SwapMode mode = options_.mode;
  // The scene covers every frame.
  if (mode == SwapMode::ExpressionTransfer) return true;
  const bool hide = options_.conceal != ConcealMode::None;
  if (hide && !tracker_.untracked().empty()) return true;
  for (const TrackedFace& face : tracker_.faces()) {
    const bool swappable = face.fit.tracked && face.vouched && mode != SwapMode::Track;
    if (hide && !swappable) return true;                        // concealed
    if (face.fit.tracked && (mode == SwapMode::Track ? options_.draw_landmarks : face.vouched))
      return true;  // drawn or swapped
  }
  return false;
}

const std::vector<FaceReport>& FaceSwapper::composite(ImageView& frame) {
  const auto t_start = std::chrono::steady_clock::now();
  const std::vector<TrackedFace>& faces = tracker_.faces();
  const SwapMode mode = options_.mode;
  if (mode == SwapMode::ExpressionTransfer) {
    if (scene_.empty()) throw std::logic_error("expression transfer without a scene");
    const bool rescaled = fit_scene_to(frame.size());
    // The scene in the frame's format once per size and format, copied into
    // each frame: colour bytes and samples only, never alpha or padding.
    if (rescaled || !formatted_scene_.matches(frame)) format_like(scaled_scene_, frame, formatted_scene_);
    copy_into(formatted_scene_, frame);
  }

  const std::vector<cv::Rect>& untracked = tracker_.untracked();
  size_t k = 0;
  // In expression transfer the frame shows the scene, not these faces: the
  // oldest vouched-for track drives it, and nothing is concealed.
  const bool hide = options_.conceal != ConcealMode::None && mode != SwapMode::ExpressionTransfer;
  bool scene_driven = false;
  // First what is hidden, then what is drawn, so that a face drawn over a
  // concealed region is not blurred.
  for (const TrackedFace& face : faces) {
    FaceReport& report = reports_[k++];
    const bool swappable = face.fit.tracked && face.vouched && mode != SwapMode::Track;
    if (hide && !swappable) conceal(face.region, frame, report);
    if (hide && swappable && options_.conceal_surroundings) conceal_around(face, frame);
  }
  for (const cv::Rect& box : untracked) {
    FaceReport& report = reports_[k++];
    if (hide) conceal(box, frame, report);
  }
  for (size_t i = 0; i < faces.size(); ++i) {
    const TrackedFace& face = faces[i];
    FaceReport& report = reports_[i];
    if (!face.fit.tracked) continue;
    if (mode == SwapMode::Track) {
      if (!options_.draw_landmarks) continue;
      draw_track(frame, face.fit.landmarks, true);
      if (report.outcome != FaceOutcome::Concealed) report.outcome = FaceOutcome::Drawn;
      continue;
    }
    if (!face.vouched) continue;
    if (mode == SwapMode::ExpressionTransfer) {
      if (scene_driven) continue;
      scene_driven = true;
    }
    swap_face(face, state_of(face.id), frame, report);
    // A vouched-for face the compositor could not draw (a placement that
    // degenerates) is not left bare.
    if (hide && report.outcome != FaceOutcome::Swapped && mode == SwapMode::FaceSwap)
      conceal(face.region, frame, report);
  }
  timings_.total_ms += ms_since(t_start);
  return reports_;
}

}  // namespace aam
