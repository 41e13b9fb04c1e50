#include "aam/face_tracks.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "aam/timing.h"

namespace aam {
namespace {

void lose(TrackedFace& face) {
  face.fit.tracked = false;
  face.vouched = false;
  face.frames_lost = 1;
  face.check_requested = face.below_since = face.confirmed_frame = -1;
}

}  // namespace

cv::Rect face_region(const Shape& landmarks) {
  if (landmarks.rows() == 0 || !landmarks.allFinite()) return {};
  const double x0 = std::floor(landmarks.col(0).minCoeff()), y0 = std::floor(landmarks.col(1).minCoeff());
  const double x1 = std::ceil(landmarks.col(0).maxCoeff()), y1 = std::ceil(landmarks.col(1).maxCoeff());
  // Bounded, so that a wild fit cannot overflow an int.
  const double lim = 1 << 24;
  const int ix0 = static_cast<int>(std::clamp(x0, -lim, lim)), iy0 = static_cast<int>(std::clamp(y0, -lim, lim));
  const int ix1 = static_cast<int>(std::clamp(x1, -lim, lim)), iy1 = static_cast<int>(std::clamp(y1, -lim, lim));
  return {ix0, iy0, std::max(1, ix1 - ix0 + 1), std::max(1, iy1 - iy0 + 1)};
}

bool same_face(const cv::Rect& a, const cv::Rect& b) {
  if (a.empty() || b.empty()) return false;
  const double sa = std::max(a.width, a.height), sb = std::max(b.width, b.height);
  const double dx = (a.x + 0.5 * a.width) - (b.x + 0.5 * b.width), dy = (a.y + 0.5 * a.height) - (b.y + 0.5 * b.height);
  const double ratio = sa / sb;
  return std::hypot(dx, dy) < std::max(sa, sb) / 3 && ratio < 1.6 && ratio > 1 / 1.6;
}

MultiFaceTracker::MultiFaceTracker(std::shared_ptr<const Model> model, std::unique_ptr<FaceDetector> detector,
                                   const MultiFaceTrackerOptions& options)
    : MultiFaceTracker(model, detector_for(model, std::move(detector), options.tracker.detector), options) {}

MultiFaceTracker::MultiFaceTracker(std::shared_ptr<const Model> model, ChosenDetector chosen,
                                   const MultiFaceTrackerOptions& options)
    : options_(options),
      fitting_(model, chosen.calibration, options.tracker),
      feed_(std::move(chosen.detector), options.background_detection) {
  set_options(options);
}

void MultiFaceTracker::set_options(const MultiFaceTrackerOptions& options) {
  if (options.max_faces < 1) throw std::invalid_argument("max-faces must be at least 1");
  if (options.detect_interval < 1) throw std::invalid_argument("the detection interval must be at least 1 frame");
  if (options.linger_frames < 0 || options.max_unconfirmed_frames < 1)
    throw std::invalid_argument("linger and confirmation frames must not be negative");
  options_ = options;
  feed_.set_background(options.background_detection);
  threshold_ = tracking_threshold(fitting_.model(), options_.tracker);
  // Fewer faces allowed: the youngest tracks go.
  int tracked = 0;
  faces_.erase(std::remove_if(faces_.begin(), faces_.end(),
                              [&](const TrackedFace& f) { return f.fit.tracked && ++tracked > options_.max_faces; }),
               faces_.end());
}

void MultiFaceTracker::reset() {
  faces_.clear();
  untracked_.clear();
  feed_.discard();
  detections_ = Detections();
  detections_new_ = false;
  last_submitted_ = -1;
}

void MultiFaceTracker::follow(const ImageView& frame, TrackedFace& face) {
  const TrackerOptions& o = options_.tracker;
  TrackResult& r = face.fit;
  r.detected = false;
  face.started = false;
  // The previous pose, but the shape pulled towards the mean (as Tracker does).
  r.state.params *= o.shape_carry;
  const auto t0 = std::chrono::steady_clock::now();
  const bool kept = fitting_.fit(frame, r, threshold_ - o.keep_margin);
  r.fit_ms = ms_since(t0);
  timings_.fit_ms += r.fit_ms;
  if (!kept) {
    lose(face);
    return;
  }
  ++face.age;
  face.previous_region = face.region;
  face.region = face_region(r.landmarks);
  const int64_t n = frame_index_;
  if (r.quality >= threshold_ + o.verify_margin) {
    face.below_since = -1;
    // A face started in doubt keeps its pending check: re-stamped with
    // this frame every frame, it would wait for a detection of this frame,
    // which a background detection (of an earlier one) never is.
    if (!face.start_in_doubt) face.check_requested = -1;
    face.frames_since_verification = 0;
  } else if (r.quality >= threshold_) {
    // Just above the threshold: checked by the detector on the first frame
    // in doubt and every verify_interval frames after.
    face.below_since = -1;
    if (face.check_requested < 0 && face.frames_since_verification++ % std::max(1, o.verify_interval) == 0)
      face.check_requested = n;
  } else {
    // Kept under the threshold only while detections confirm a face there.
    if (face.below_since < 0) face.below_since = n;
    if (face.check_requested < 0) face.check_requested = n;
    if (face.confirmed_frame < face.below_since && n - face.below_since >= options_.max_unconfirmed_frames) lose(face);
  }
  if (face.start_in_doubt && face.fit.tracked && face.check_requested < 0) face.check_requested = n;
}

void MultiFaceTracker::use_detections(const ImageView& frame) {
  const std::vector<cv::Rect>& boxes = detections_.boxes;
  for (TrackedFace& face : faces_) {
    if (!face.fit.tracked || face.check_requested < 0 || face.check_requested > detections_.frame_index) continue;
    const cv::Rect* box = box_of_face(boxes, face.fit.landmarks);
    if (!box) {
      lose(face);
      continue;
    }
    face.confirmed_frame = detections_.frame_index;
    face.check_requested = -1;
    if (face.start_in_doubt) {
      // Started where the starts disagreed: the box is tried afresh, and a
      // fit on which they agree takes over.
      const auto t0 = std::chrono::steady_clock::now();
      const bool good = fitting_.fit_box(frame, *box, trial_, threshold_);
      timings_.fit_ms += ms_since(t0);
      if (good && trial_.starts_agree) {
        face.fit.state = trial_.state;
        face.fit.quality = trial_.quality;
        face.fit.landmarks = trial_.landmarks;
        face.start_in_doubt = false;
        face.region = face_region(face.fit.landmarks);
      }
    } else if (face.fit.quality < threshold_) {
      const auto t0 = std::chrono::steady_clock::now();
      fitting_.refit_if_better(frame, *box, face.fit, threshold_ - options_.tracker.keep_margin);
      timings_.fit_ms += ms_since(t0);
      face.region = face_region(face.fit.landmarks);
    }
  }
  start_faces(frame);
  detections_new_ = false;
}

void MultiFaceTracker::start_faces(const ImageView& frame) {
  untracked_.clear();
  for (const cv::Rect& box : detections_.boxes) {
    bool known = false;
    for (const TrackedFace& face : faces_)
      if (face.fit.tracked && (same_face(face.region, box) || box_of_face({box}, face.fit.landmarks))) known = true;
    if (known) continue;
    const int tracked = static_cast<int>(
        std::count_if(faces_.begin(), faces_.end(), [](const TrackedFace& f) { return f.fit.tracked; }));
    if (tracked >= options_.max_faces) {
      untracked_.push_back(box);
      continue;
    }
    // A face found where one was lost a moment ago is the same face seen
    // again: it is taken up down to the margin a tracked face is kept at
    // while detections confirm it (a face the model fits only just well
    // enough is otherwise lost for good at its first weak frame).
    const bool lost_here = std::any_of(faces_.begin(), faces_.end(), [&](const TrackedFace& f) {
      return f.frames_lost > 0 && same_face(f.region, box);
    });
    const double start_threshold = lost_here ? threshold_ - options_.tracker.keep_margin : threshold_;
    const auto t0 = std::chrono::steady_clock::now();
    const bool good = fitting_.fit_box(frame, box, trial_, start_threshold);
    timings_.fit_ms += ms_since(t0);
    if (!good) {
      untracked_.push_back(box);
      continue;
    }
    const cv::Rect region = face_region(trial_.landmarks);
    // A face found again where a lost one was takes up its track.
    auto resumed = std::find_if(faces_.begin(), faces_.end(), [&](const TrackedFace& f) {
      return f.frames_lost > 0 && same_face(f.region, region);
    });
    if (resumed == faces_.end()) {
      faces_.emplace_back();
      resumed = faces_.end() - 1;
      resumed->id = next_id_++;
    }
    TrackedFace& face = *resumed;
    face.fit = trial_;
    face.fit.tracked = true;
    face.fit.detected = true;
    face.started = true;
    face.age = 0;
    face.frames_lost = 0;
    face.region = face.previous_region = region;
    face.check_requested = face.below_since = -1;
    face.confirmed_frame = detections_.frame_index;
    face.frames_since_verification = 0;
    face.start_in_doubt = !trial_.starts_agree;
    // Taken up under the threshold: confirmed by this detection.
    if (face.fit.quality < threshold_) face.below_since = frame_index_;
    // Looked at again by the next detection.
    if (face.start_in_doubt) face.check_requested = frame_index_;
  }
}

namespace {

// How far a face's region moved in this frame, in face sizes.
double jump_of(const TrackedFace& f) {
  const cv::Rect &a = f.region, &b = f.previous_region;
  const double size = std::max(1, std::max(a.width, a.height));
  return std::hypot((a.x + 0.5 * a.width) - (b.x + 0.5 * b.width), (a.y + 0.5 * a.height) - (b.y + 0.5 * b.height)) /
         size;
}

}  // namespace

void MultiFaceTracker::drop_duplicates() {
  // Two tracks on one face: one has jumped onto the other's face (it moved
  // far in this frame), or a detection started a second one. The track that
  // stayed where it was keeps the face; between equals, the older.
  for (size_t i = 0; i < faces_.size(); ++i) {
    for (size_t j = i + 1; j < faces_.size(); ++j) {
      TrackedFace& a = faces_[i];
      TrackedFace& b = faces_[j];
      if (!a.fit.tracked || !b.fit.tracked || !same_face(a.region, b.region)) continue;
      const double ja = jump_of(a), jb = jump_of(b);
      bool a_keeps;
      if (std::abs(ja - jb) > 0.1)
        a_keeps = ja < jb;
      else
        a_keeps = a.age != b.age ? a.age > b.age : a.id < b.id;
      TrackedFace& loser = a_keeps ? b : a;
      loser.fit.tracked = false;
      loser.frames_lost = options_.linger_frames + 1;  // gone, not lingering: its face is tracked
    }
  }
}

bool MultiFaceTracker::detection_due() const {
  int tracked = 0;
  bool checks = false, lingering = false;
  for (const TrackedFace& f : faces_) {
    lingering = lingering || !f.fit.tracked;
    if (!f.fit.tracked) continue;
    ++tracked;
    checks = checks || f.check_requested >= 0;
  }
  const int64_t since = last_submitted_ < 0 ? INT64_MAX : frame_index_ - last_submitted_;
  if (tracked == 0) return since >= std::max(1, options_.tracker.detect_interval);
  // A face in doubt waits for a detection to confirm it; a lost one is
  // looked for again at once (a blink, a hand passing); a detected face
  // without a track may be started (or must be hidden) where it is now.
  if (checks || lingering || !untracked_.empty()) return true;
  return (tracked < options_.max_faces || options_.report_all_faces) && since >= options_.detect_interval;
}

const std::vector<TrackedFace>& MultiFaceTracker::track(const ImageView& frame) {
  ++frame_index_;
  timings_ = MultiFaceTimings();
  if (feed_.background()) {
    const auto t0 = std::chrono::steady_clock::now();
    if (feed_.take(detections_)) detections_new_ = true;
    timings_.detect_ms += ms_since(t0);
  }

  for (TrackedFace& face : faces_) {
    if (face.fit.tracked)
      follow(frame, face);
    else
      ++face.frames_lost;
  }

  if (!feed_.background() && detection_due()) {
    const auto t0 = std::chrono::steady_clock::now();
    feed_.submit(frame, frame_index_);
    last_submitted_ = frame_index_;
    if (feed_.take(detections_)) detections_new_ = true;
    timings_.detect_ms += ms_since(t0);
  }
  if (detections_new_) {
    timings_.detection_taken = true;
    timings_.detector_ms = detections_.ms;
    use_detections(frame);
  }
  drop_duplicates();
  faces_.erase(std::remove_if(faces_.begin(), faces_.end(),
                              [&](const TrackedFace& f) { return f.frames_lost > options_.linger_frames; }),
               faces_.end());
  // Tracked faces first, oldest track first.
  std::stable_sort(faces_.begin(), faces_.end(), [](const TrackedFace& a, const TrackedFace& b) {
    if (a.fit.tracked != b.fit.tracked) return a.fit.tracked;
    return a.id < b.id;
  });
  const auto t_finish = std::chrono::steady_clock::now();
  for (TrackedFace& face : faces_) {
    if (face.fit.tracked)
      face.vouched = !face.start_in_doubt && (face.fit.quality >= threshold_ ||
                                              (face.below_since >= 0 && face.confirmed_frame >= face.below_since));
    if (face.frames_lost <= 1) fitting_.finish(frame, compute_appearance_, face.fit);
  }
  timings_.fit_ms += ms_since(t_finish);

  if (feed_.background() && detection_due() && feed_.idle()) {
    const auto t0 = std::chrono::steady_clock::now();
    feed_.submit(frame, frame_index_);
    last_submitted_ = frame_index_;
    timings_.detect_ms += ms_since(t0);
  }
  return faces_;
}

}  // namespace aam
