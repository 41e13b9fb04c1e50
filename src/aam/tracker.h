// Tracking a face through a video: each frame starts from the previous fit;
// the fit quality decides whether the face is still there; on a loss the
// detector runs again. Frames without a face are reported as such.
#pragma once

#include <memory>

#include "aam/detector.h"
#include "aam/fitter.h"

namespace aam {

struct TrackerOptions {
  // Fit quality below this loses the face; negative: the model's learnt threshold.
  double quality_threshold = -1;
  // Also compute texture and appearance parameters of every tracked frame
  // (needed for expression transfer; costs a texture sample and projection).
  bool compute_appearance = false;
  // How much of the previous frame's shape a fit starts from (its pose is
  // always the previous one): 1 starts from the previous fit as it is, 0 from
  // the mean shape. Measured on the webcam clip with the generic model, the
  // error against its landmarks is 0.071 at 1, 0.045 at 0.25, 0.044 at 0;
  // on the Talking Face (person-specific) 0.0087 at 1, 0.0081 at 0.25.
  double shape_carry = 0.25;
  // When no face is tracked, run the detector only every this many frames.
  int detect_interval = 1;
  // A fit whose quality is within this margin above the threshold is in
  // doubt: the detector, run on the region around it, must confirm a face
  // there (at most every `verify_interval` frames), or the face is lost.
  double verify_margin = 0.08;
  int verify_interval = 5;
  // A face already tracked is kept down to this much below the threshold if
  // the detector confirms a face there (every such frame).
  double keep_margin = 0.05;
};

struct TrackResult {
  bool tracked = false;      // a face is tracked in this frame
  bool detected = false;     // the detector ran and (re)started the track in this frame
  Shape landmarks;           // image coordinates (0-based); empty when not tracked
  FitState state;            // pose and shape parameters
  double quality = 0;        // fit quality in [0, 1]
  Eigen::VectorXd texture_params, appearance;  // when compute_appearance is set
  double fit_ms = 0;         // fitting, pre-processing included
  double detect_ms = 0;      // detection (0 when it did not run)
};

// Fitting one face at a time: the model's learnt cascade, its working image
// and the per-frame buffers, shared by every face a tracker follows (all on
// one thread).
class FaceFitting {
 public:
  // Throws std::invalid_argument if the model has no fitting data.
  explicit FaceFitting(std::shared_ptr<const Model> model);

  // Fits from r.state and leaves the fit in `r` (state, quality, landmarks);
  // whether it is good enough: quality at least `threshold` and the face's
  // centre inside the frame.
  bool fit(const cv::Mat& frame, const PixelLayout& layout, TrackResult& r, double threshold);
  // The same, started from what the detector calibration predicts for `box`.
  bool fit_box(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box, TrackResult& r,
               double threshold);
  // Below the threshold a fit may have drifted off a face that is still
  // there: a fresh fit from the detector's box replaces it if it fits better.
  void refit_if_better(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box, TrackResult& r,
                       double threshold);
  // Completes `r` for output: landmarks cleared when it is not tracked, and
  // texture and appearance parameters of a tracked face when asked for (a
  // projection of its texture: only what renders a face needs it).
  void finish(const cv::Mat& frame, const PixelLayout& layout, bool with_appearance, TrackResult& r);

  const Model& model() const { return *model_; }
  const std::shared_ptr<const Model>& model_ptr() const { return model_; }
  Fitter& fitter() { return fitter_; }

 private:
  std::shared_ptr<const Model> model_;
  Fitter fitter_;
  WorkingImage working_;
  Eigen::VectorXf texture_, centred_texture_, texture_projection_;  // per-frame buffers
  Eigen::VectorXd weighted_params_;
  TrackResult kept_;  // the fit refit_if_better may fall back to
};

class Tracker {
 public:
  // Uses the model's cascade detector. Throws if the model has no fitting
  // data or the cascade cannot be loaded.
  explicit Tracker(std::shared_ptr<const Model> model, const TrackerOptions& options = {});
  // With another detector (tests, or an application's own).
  Tracker(std::shared_ptr<const Model> model, std::unique_ptr<FaceDetector> detector,
          const TrackerOptions& options = {});

  // Tracks the face in the next frame (CV_8UC3/CV_8UC4 in `layout`).
  const TrackResult& track(const cv::Mat& frame, const PixelLayout& layout);
  // Treats `frame` as unrelated to the previous one: detects afresh.
  const TrackResult& detect_and_fit(const cv::Mat& frame, const PixelLayout& layout);
  // Fits starting from a face box (from any detector); tracked if the fit is good.
  const TrackResult& fit_box(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box);
  FaceDetector& detector() { return *detector_; }
  // Forgets the face (after a seek, a flush or a change of frame size).
  void reset();

  // Whether tracked faces also get their texture and appearance parameters
  // (a projection of the face's texture: only what renders a face needs it).
  void set_compute_appearance(bool on) { options_.compute_appearance = on; }
  bool tracking() const { return tracking_; }
  double threshold() const { return threshold_; }
  const TrackResult& last() const { return result_; }
  const Model& model() const { return fitting_.model(); }
  Fitter& fitter() { return fitting_.fitter(); }

 private:
  // Whether the detector confirms a face where the fit is (for fits in doubt).
  bool confirmed(const cv::Mat& frame, const PixelLayout& layout);
  const TrackResult& detect(const cv::Mat& frame, const PixelLayout& layout, double earlier_fit_ms);

  TrackerOptions options_;
  FaceFitting fitting_;
  std::unique_ptr<FaceDetector> detector_;
  double threshold_ = 0;
  bool tracking_ = false;
  int frames_since_detection_ = 0;
  int frames_since_verification_ = 0;
  TrackResult result_;
};

// The learnt threshold of a model, or the one the options set.
double tracking_threshold(const Model& model, const TrackerOptions& options);

}  // namespace aam
