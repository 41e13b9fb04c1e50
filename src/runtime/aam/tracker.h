// Tracking a face through a video: each frame starts from the previous fit;
// the fit quality decides whether the face is still there; on a loss the
// detector runs again. Frames without a face are reported as such.
#pragma once

#include <cstdint>
#include <memory>

#include "aam/detector.h"
#include "aam/eyelids.h"
#include "aam/fitter.h"
#include "aam/quantised_matrix.h"

namespace aam {

// How much further than the cascade's shape limit the refined eyelids'
// shape parameters may go. The eyelid modes' spread is the training faces'
// residual lid movement, and the cascade's 3 sd held the webcam man's
// refined lids back: past it in 969 of 1337 frames (by up to 1.67 times,
// blinks or not), their opening followed dlib's at slope 0.69, 0.84 with
// twice the limit, and no further with three times (docs/results.md,
// "Eyelids", "Why the refined lids need a wider limit"). Weighting the
// modes' variance by blinks widens them only 1.13 to 1.35 times. The
// regressions move each lid point by at most 0.07 of the eye-corner span,
// which is what bounds them.
inline constexpr double kRefinedShapeLimitFactor = 2.0;

struct TrackerOptions {
  // Fit quality below this loses the face; negative: the model's learnt threshold.
  double quality_threshold = -1;
  // Also compute texture and appearance parameters of every tracked frame
  // (needed for expression transfer; costs a texture sample and projection).
  bool compute_appearance = false;
  // The appearance is projected from the texture pixels on every this many
  // rows and columns of the model's texture frame, and from every pixel
  // around the mouth and the eyes (their landmarks' box grown by a tenth),
  // by least squares on the basis rows of those pixels (1: all the pixels,
  // the basis's own projection). The texture basis is smooth over the skin;
  // the mouth's opening is not, and it is what moves the target's mouth. With
  // the shipped generic model as the source, 2 samples 40 % of the pixels and
  // saves the element 0.1 ms a frame; the default swap of the webcam clip
  // reads mouth 0.968 / 1.01, eyes 0.349 by dlib (every pixel: 0.959 / 0.98,
  // 0.297; a quarter of them everywhere, the mouth too: 0.948 / 0.98, 0.318).
  int appearance_step = 2;
  // Move the eyelid points of every tracked face by the model's eyelid
  // regressions (eyelids.h), where it has them, and project the shape back
  // onto the model's shape space (whose eyelid modes hold them,
  // add_eyelid_modes). The shipped generic model's eye opening on the webcam
  // clip then follows dlib's at 0.887 instead of 0.268 (docs/results.md,
  // "Eyelids").
  bool refine_eyelids = true;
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
  // the detector confirms a face there (every such frame). The quality of a
  // good fit falls where the face turns further than the training faces do:
  // with the shipped generic model, where the webcam man tips his head back
  // (frames 610-618), the fit stays within 0.027-0.033 of his landmarks
  // while its quality falls to 0.641 against a threshold of 0.717. A margin of
  // 0.05 lost those 9 frames; 0.10 loses none of the clip, and no fit of
  // it is over 0.04. A fit from a box that three or more starts ended on is
  // taken up as far under the threshold (choose_start); on the HELEN stills
  // the paste gate still pastes no fit over 0.15 (docs/results.md, "Only
  // good fits are pasted").
  double keep_margin = 0.10;
  // A face followed from its previous frame's fit runs at most this many
  // stages of the model's cascade (0: all of them); a fit from a detector's
  // box runs them all. The finest stages correct what is left of a distant
  // start, and a followed face starts close: the shipped generic model's
  // seventh stage (72-pixel feature frames), learnt for the HELEN stills,
  // makes following the webcam clip slightly worse (error 0.0260 against
  // 0.0246 without it; the Talking Face 0.0083 either way, no frame lost
  // either way) and costs the element 0.08 ms a frame.
  int follow_stages = 6;
  // A face in doubt is confirmed first by the Haar cascade, if the model is
  // calibrated for it and it is not the detector already (its search near
  // the face costs about 2 ms, the CNN's a full pass of about 7), and by the
  // detector only where the cascade sees no face (a turned head).
  bool confirm_with_cascade = true;
  // A fit from a detector box starts from the calibration's prediction and,
  // for more starts, from there shifted by one spread of the prediction's
  // offset: left, right, up, down (a 6th start and later: two spreads, and
  // so on); the fit of the highest quality is kept. The CNN's boxes frame
  // the head, so a turned face's landmarks lie off the box's centre.
  // Measured on HELEN 200-249 with a generic model of 0-199: mean error from
  // the CNN's boxes 0.079 with 1 start, 0.064 with 3 (sideways only). With
  // the shipped generic model (HELEN 200-249 held back), fits with quality
  // over the threshold: 0.043 mean error on HELEN 0-199 with 5 starts (16
  // over 0.1), 0.057 on 200-249 (6 over 0.1).
  int box_starts = 5;
  // Where the fits from those starts vouch for none (no good fit that
  // another start ended on), this many more starts, further out, are tried
  // and the choice made again among all of them. A fit the first starts
  // vouch for stays as it is: more starts for every face let the quality
  // measure pick a worse minimum now and then (HELEN 200-249 with 7 starts
  // for every box: median error of pasted fits 0.047 against 0.044). 0 for
  // video, where the next detection tries again; still_photo_options sets it.
  int box_starts_in_doubt = 0;
  // Where even those vouch for none, the best good fit is put to a test:
  // this many fits restart from it, shifted half a spread left and right
  // (more go further out).
  // If every one reaches the threshold and all end within
  // `confirm_agreement` of the face's size of each other, the face sits in
  // one narrow minimum and the best of them is vouched for. A wrong minimum
  // (a shop sign, HELEN 3173901928_1) holds restarts only loosely: 0.036
  // apart, against 0.009 or less on the five faces it vouched for (HELEN
  // 0-199, docs/results.md "Only good fits are pasted"). 0 for video, where
  // the next detection tries again; still_photo_options sets it.
  int box_confirmations = 0;
  double confirm_agreement = 0.015;
  // A fit from a box is vouched for only if another start ended on the same
  // face: the mean distance of their landmarks at most this fraction of the
  // face's size (ignored with one start). Where the starts disagree, the
  // fit sits in one of several minima and the quality measure alone cannot
  // tell a wrong one: chosen on HELEN 0-199 (no vouched fit there over 0.1
  // error, 156 of 189 vouched), docs/results.md "Only good fits are pasted".
  double start_agreement = 0.03;
  // ... or, for a fit of at least this quality, this fraction (same choice).
  double confident_quality = 0.85;
  double confident_agreement = 0.05;
  // The face detector (a name make_detector() knows) the model must have a
  // calibration for; empty: the best the model has that can be made here
  // (make_detector_for).
  std::string detector;
};

// Fitting a face in one still picture (the scene of an expression transfer,
// a photo to enrol): one picture can afford more starts from the detector's
// box than a video frame can, and a wrong fit there lasts (it is every
// frame's scene, or a person's identity).
inline constexpr int kStillPictureBoxStarts = 7;
inline TrackerOptions still_picture_options() {
  TrackerOptions options;
  options.box_starts = kStillPictureBoxStarts;
  return options;
}

struct TrackResult {
  bool tracked = false;      // a face is tracked in this frame
  bool detected = false;     // the detector ran and (re)started the track in this frame
  Shape landmarks;           // image coordinates (0-based); empty when not tracked
  FitState state;            // pose and shape parameters
  double quality = 0;        // fit quality in [0, 1]
  // For a fit from a detector box: another start ended on the same face
  // (TrackerOptions::start_agreement).
  bool starts_agree = true;
  // Texture parameters and appearance parameters ρ, when compute_appearance is set.
  Eigen::VectorXd texture_params, rho;
  double fit_ms = 0;         // fitting, pre-processing included
  double detect_ms = 0;      // detection (0 when it did not run)
};

// When the fits from a box's starts count as one face
// (TrackerOptions::start_agreement and what follows it there).
struct StartAgreement {
  double agreement = 0.03;
  double confident_quality = 0.85;
  double confident_agreement = 0.05;
};
// Which of the fits from a box's starts to take: the best by quality if
// another fit ended on the same face (its mean landmark distance at most the
// tolerance times the face's size); otherwise the best fit good enough that
// three or more others ended on; otherwise the best, with agree false. A fit
// is good enough when `good` (it reached the threshold, inside the frame)
// or, with three or more fits on the same face, `near` (within the keep
// margin under it). `fits` empty for a start that gave no fit. Only the
// first `count` entries are read (storage may hold more).
struct StartChoice {
  int start = -1;      // -1: no start gave a fit
  bool agree = false;  // another fit ended on the same face as that start
  int agreeing = 0;    // how many other fits did
  bool good = false;   // that fit is good enough to take up
};
StartChoice choose_start(const std::vector<Shape>& fits, const std::vector<double>& qualities,
                         const std::vector<char>& good, const std::vector<char>& near,
                         const StartAgreement& agreement, size_t count = SIZE_MAX);

// Fitting one face at a time: the model's learnt cascade, its working image
// and the per-frame buffers, shared by every face a tracker follows (all on
// one thread). Boxes are read with one detector's calibration.
class FaceFitting {
 public:
  // Throws std::invalid_argument if the model has no fitting data.
  FaceFitting(std::shared_ptr<const Model> model, const DetectorCalibration& calibration,
              const TrackerOptions& options);

  // Frames of any format (ImageView): the fit reads their grey, on Y'CbCr
  // the luma plane itself; the appearance reads their colour.
  //
  // Follows a face: fits from r.state (its first TrackerOptions::follow_stages
  // stages) and leaves the fit in `r` (state, quality, landmarks); whether it
  // is good enough: quality at least `threshold` and the face's centre inside
  // the frame.
  bool fit(const ImageView& frame, TrackResult& r, double threshold);
  // Fits from the starts a detector box gives (TrackerOptions::box_starts)
  // and leaves the best fit in `r`, with r.starts_agree; whether it is good
  // enough (its quality: agreement is for the caller to weigh).
  bool fit_box(const ImageView& frame, const cv::Rect& box, TrackResult& r, double threshold);
  // Below the threshold a fit may have drifted off a face that is still
  // there: a fresh fit from the box (read with `calibration`, or this
  // fitting's own) replaces it if it fits better.
  void refit_if_better(const ImageView& frame, const cv::Rect& box, TrackResult& r, double threshold,
                       const DetectorCalibration* calibration = nullptr);
  // Completes `r` for output: landmarks cleared when it is not tracked, and
  // texture and appearance parameters of a tracked face when asked for (a
  // projection of its texture: only what renders a face needs it).
  void finish(const ImageView& frame, bool with_appearance, TrackResult& r);

  // The same on packed frames (CV_8UC3/CV_8UC4 in `layout`).
  bool fit(const cv::Mat& frame, const PixelLayout& layout, TrackResult& r, double threshold) {
    return fit(ImageView::packed(frame, layout), r, threshold);
  }
  bool fit_box(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box, TrackResult& r,
               double threshold) {
    return fit_box(ImageView::packed(frame, layout), box, r, threshold);
  }
  void refit_if_better(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box, TrackResult& r,
                       double threshold, const DetectorCalibration* calibration = nullptr) {
    refit_if_better(ImageView::packed(frame, layout), box, r, threshold, calibration);
  }
  void finish(const cv::Mat& frame, const PixelLayout& layout, bool with_appearance, TrackResult& r) {
    finish(ImageView::packed(frame, layout), with_appearance, r);
  }

  const Model& model() const { return *model_; }
  const DetectorCalibration& calibration() const { return calibration_; }
  Fitter& fitter() { return fitter_; }

 private:
  // Fits from r.state with stages [0, last_stage) (-1: all); whether the
  // fitted face's centre lies inside the frame (false, with no landmarks,
  // when it cannot be fitted).
  bool fit_inside(const ImageView& frame, TrackResult& r, int last_stage = -1);
  // Of the confirmations stored from index `first`: the best, if every one
  // is good and all lie within confirm_agreement_ of each other; else -1.
  int confirmed_start(int first) const;
  // Chooses the appearance's pixels and projection (TrackerOptions::appearance_step).
  void set_up_appearance(int step);

  std::shared_ptr<const Model> model_;
  DetectorCalibration calibration_;
  int box_starts_ = 1;
  int starts_in_doubt_ = 0;  // TrackerOptions::box_starts_in_doubt
  int confirmations_ = 0;    // TrackerOptions::box_confirmations
  double confirm_agreement_ = 0.015;
  StartAgreement agreement_;
  double keep_margin_ = 0.10;  // TrackerOptions::keep_margin
  int follow_stages_ = -1;      // TrackerOptions::follow_stages, -1 for all
  double reference_width_ = 0;  // of the model's reference shape
  Fitter fitter_;
  WorkingImage working_;
  // TrackerOptions::refine_eyelids: the regressions, and how far the shape
  // parameters they give may go (kRefinedShapeLimitFactor times the
  // cascade's FittingData::shape_limit).
  std::unique_ptr<EyelidRefiner> eyelids_;
  Eigen::VectorXd shape_limits_;
  Shape refined_;
  // The texture pixels the appearance is projected from
  // (TrackerOptions::appearance_step), their rows' mean
  // texture, and the transpose of the projection onto the model's texture
  // modes from them, as 16-bit integers: the tracked face's texture is
  // projected every frame (quantised_matrix.h says why).
  std::vector<TextureFrame::Pixel> appearance_pixels_;
  Eigen::VectorXf appearance_mean_;
  QuantisedMatrix appearance_projection_;
  Eigen::VectorXf texture_, centred_texture_, texture_projection_;  // per-frame buffers
  Eigen::VectorXd weighted_params_;
  TrackResult kept_;  // a fit kept while others are tried
  FitState confirm_from_;  // the fit the confirmations restart from
  // Each start's fit, for their agreement, at its start's index, then the
  // confirmations' (sized once for all of them).
  std::vector<Shape> start_landmarks_;
  std::vector<FitState> start_states_;
  std::vector<double> start_qualities_;  // -1: the start gave no fit
  std::vector<char> start_good_, start_near_;

};

// The learnt threshold of a model, or the one the options set.
double tracking_threshold(const Model& model, const TrackerOptions& options);

// The detector for a model (`detector`, read with the model's calibration of
// its name() or else its first; or, when null, the best the model is
// calibrated for that can be made here, make_detector_for). Throws
// std::invalid_argument if the model has no fitting data or calibration,
// DetectorUnavailable if none of its detectors can be made.
ChosenDetector detector_for(const std::shared_ptr<const Model>& model, std::unique_ptr<FaceDetector> detector,
                            const std::string& wanted = "");

class Tracker {
 public:
  // Uses the best detector the model is calibrated for (options.detector,
  // make_detector_for). Throws std::invalid_argument if the model has no
  // fitting data, DetectorUnavailable if none of its detectors can be made.
  explicit Tracker(std::shared_ptr<const Model> model, const TrackerOptions& options = {});
  // With another detector (tests, or an application's own); its boxes are
  // read with the model's calibration of the detector's name(), or the
  // model's first calibration if it has none of that name.
  Tracker(std::shared_ptr<const Model> model, std::unique_ptr<FaceDetector> detector,
          const TrackerOptions& options = {});

  // Tracks the face in the next frame (CV_8UC3/CV_8UC4 in `layout`).
  const TrackResult& track(const cv::Mat& frame, const PixelLayout& layout);
  // Treats `frame` as unrelated to the previous one: detects afresh.
  const TrackResult& detect_and_fit(const cv::Mat& frame, const PixelLayout& layout);
  // Fits starting from a face box (from any detector); tracked if the fit is good.
  const TrackResult& fit_box(const cv::Mat& frame, const PixelLayout& layout, const cv::Rect& box);
  FaceDetector& detector() { return *detector_; }
  // The calibration that turns the detector's boxes into starting poses.
  const DetectorCalibration& calibration() const { return fitting_.calibration(); }
  // The detector that confirms faces in doubt before the detector does
  // (TrackerOptions::confirm_with_cascade); null when there is none.
  const FaceDetector* confirmer() const { return confirmer_.get(); }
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
  Tracker(std::shared_ptr<const Model> model, ChosenDetector chosen, const TrackerOptions& options);
  // Whether the detector confirms a face where the fit is (for fits in doubt).
  bool confirmed(const cv::Mat& frame, const PixelLayout& layout);
  const TrackResult& detect(const cv::Mat& frame, const PixelLayout& layout, double earlier_fit_ms);
  void finish(const cv::Mat& frame, const PixelLayout& layout);

  TrackerOptions options_;
  std::unique_ptr<FaceDetector> detector_;
  FaceFitting fitting_;
  std::unique_ptr<FaceDetector> confirmer_;  // see TrackerOptions::confirm_with_cascade
  DetectorCalibration confirmer_calibration_;
  double threshold_ = 0;
  bool tracking_ = false;
  int frames_since_detection_ = 0;
  int frames_since_verification_ = 0;
  TrackResult result_;
};

}  // namespace aam
