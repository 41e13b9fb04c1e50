// Tracking every face in view: each face has a track of its own, with an id
// that stays while it is tracked, started from a detector box and followed
// from frame to frame by the AAM fit (docs/method.md, "Several faces").
// Detection runs on a schedule: on the caller's thread, or in the background
// so that a stream never waits for it; its boxes start new tracks, confirm
// tracks in doubt, and report faces that have no track.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "aam/detection_feed.h"
#include "aam/tracker.h"

namespace aam {

struct MultiFaceTrackerOptions {
  TrackerOptions tracker;  // threshold and margins of each face's fit
  int max_faces = 8;       // faces tracked at once; further faces are reported untracked
  // Run the detector on a thread of its own (streams) or on the caller's
  // thread (stills, offline runs and tests: the same result every run).
  bool background_detection = true;
  // While faces are tracked and there is room for more, look for new ones
  // every this many frames (every frame while none is tracked, while a face
  // is in doubt or lingering, or while a detected face has no track).
  int detect_interval = 2;
  // Also detect on that schedule when every track is taken, so that faces
  // beyond max_faces are reported (what concealing them needs).
  bool report_all_faces = false;
  // A lost face lingers this many frames: found again where it was, it takes
  // up its id again; meanwhile its last region is reported (for concealing).
  int linger_frames = 12;
  // A fit below the tracking threshold whose confirmation by the detector has
  // not come after this many frames is lost.
  int max_unconfirmed_frames = 12;
};

struct TrackedFace {
  int id = 0;               // 1, 2, ... in order of first detection; stable while tracked
  TrackResult fit;          // landmarks, quality, pose and (if asked) appearance; fit.tracked
  // The fit can be vouched for: its quality reaches the threshold, or a
  // detection made while it was in doubt confirms a face there, and the
  // starts of its track agreed. Only such fits are rendered on.
  bool vouched = false;
  // The starts from the detector's box that began (or resumed) the track
  // ended apart (TrackerOptions::start_agreement): not vouched for until a
  // later detection's starts agree on it.
  bool start_in_doubt = false;
  bool started = false;     // the track started (or resumed) in this frame
  int age = 0;              // frames since the track started
  int frames_lost = 0;      // > 0: lingering, not tracked for this many frames
  cv::Rect region;          // bounding box of the face (the last one seen while lingering)
  cv::Rect previous_region; // the one before this frame's fit

  // State of the confirmation by the detector (kept by the tracker).
  int64_t check_requested = -1;   // frame index of a pending request, -1 if none
  int64_t below_since = -1;       // first frame of the current stretch under the threshold
  int64_t confirmed_frame = -1;   // the newest detection frame that saw the face
  int frames_since_verification = 0;
};

struct MultiFaceTimings {
  double fit_ms = 0;      // fitting every face, new ones included
  double detect_ms = 0;   // detection work on the caller's thread (handing over, or detecting)
  double detector_ms = 0; // the detector's own time for the boxes taken up in this frame
  bool detection_taken = false;  // boxes of a finished detection were used in this frame
};

class MultiFaceTracker {
 public:
  // With `detector` (its boxes read with the model's calibration of its
  // name()), or, when it is null, the best detector the model is calibrated
  // for that can be made here (detector_for). Throws std::invalid_argument
  // if the model has no fitting data, DetectorUnavailable if no detector of
  // it can be made.
  explicit MultiFaceTracker(std::shared_ptr<const Model> model, std::unique_ptr<FaceDetector> detector = nullptr,
                            const MultiFaceTrackerOptions& options = {});

  // Tracks the faces in the next frame (of any format: the fits read its
  // grey, on Y'CbCr its luma plane). The tracked faces come first, oldest
  // track first; lingering ones after them.
  const std::vector<TrackedFace>& track(const ImageView& frame);
  // The same on a packed frame (CV_8UC3/CV_8UC4 in `layout`).
  const std::vector<TrackedFace>& track(const cv::Mat& frame, const PixelLayout& layout) {
    return track(ImageView::packed(frame, layout));
  }
  // Detected faces without a track in the newest detection (no good fit yet,
  // or beyond max_faces), in frame coordinates.
  const std::vector<cv::Rect>& untracked() const { return untracked_; }
  const std::vector<TrackedFace>& faces() const { return faces_; }
  const MultiFaceTimings& timings() const { return timings_; }

  // Forgets every face (after a seek, a flush or a change of frame size).
  void reset();
  // Readies the calling thread for frames like `frame` (DetectionFeed::prepare_thread).
  void prepare_thread(const ImageView& frame) { feed_.prepare_thread(frame); }
  void set_compute_appearance(bool on) { compute_appearance_ = on; }
  void set_options(const MultiFaceTrackerOptions& options);
  const MultiFaceTrackerOptions& options() const { return options_; }
  double threshold() const { return threshold_; }
  const Model& model() const { return fitting_.model(); }
  const DetectionFeed& detection() const { return feed_; }
  int64_t frame_index() const { return frame_index_; }

 private:
  MultiFaceTracker(std::shared_ptr<const Model> model, ChosenDetector chosen, const MultiFaceTrackerOptions& options);
  void follow(const ImageView& frame, TrackedFace& face);
  void use_detections(const ImageView& frame);
  void start_faces(const ImageView& frame);
  void drop_duplicates();
  bool detection_due() const;

  MultiFaceTrackerOptions options_;
  FaceFitting fitting_;
  DetectionFeed feed_;
  double threshold_ = 0;
  bool compute_appearance_ = false;
  int64_t frame_index_ = -1;
  int64_t last_submitted_ = -1;
  int next_id_ = 1;
  std::vector<TrackedFace> faces_;
  std::vector<cv::Rect> untracked_;
  Detections detections_;       // the newest boxes
  bool detections_new_ = false; // taken up in this frame, not yet used to start tracks
  MultiFaceTimings timings_;
  TrackResult trial_;           // a start fit in progress
};

// Whether two faces' regions are the same face: centres within a third of
// the larger face and sizes within a factor of 1.6.
bool same_face(const cv::Rect& a, const cv::Rect& b);
// Bounding box of landmarks, in whole pixels.
cv::Rect face_region(const Shape& landmarks);

}  // namespace aam
