// The whole per-frame job, for every face in view: track each face with the
// source model, transfer its expression onto its target model, and composite
// the result (face swap onto the tracked head, or expression transfer onto a
// still scene of the target); conceal the faces that are not swapped, when
// asked to. What the GStreamer element and `aamtool swap` drive.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "aam/compositor.h"
#include "aam/conceal.h"
#include "aam/face_tracks.h"
#include "aam/identity_baseline.h"
#include "aam/transfer.h"

namespace aam {

enum class SwapMode {
  FaceSwap,            // the target's face replaces each tracked face
  ExpressionTransfer,  // each frame is the target scene with the (first) source's expression
  Track,               // only draws the tracked landmarks
};

struct SwapOptions {
  SwapMode mode = SwapMode::FaceSwap;
  double alpha = 0.6;
  CompositorOptions compositor;
  TrackerOptions tracker;
  std::vector<double> weights;  // placement weights; empty: the scheme's defaults
  // Each source person's own neutral appearance, the per-parameter median of
  // the first this many frames of their track (IdentityBaseline; 25: the
  // first second at 25 fps, when a face that comes into view is still at
  // rest; a longer window takes in expressions: docs/results.md), subtracted
  // before transfer, so that what is transferred is the expression and not
  // the person's identity (which a generic source model would otherwise
  // carry onto the target). Learnt afresh for every new track. 0 turns it
  // off (a person-specific source model's mean already is the person).
  int identity_frames = 25;
  // Each eye of the target drawn with the target's own texture at the drawn
  // opening (EyeTextures, when its model has them): a blink shows its lids.
  bool eye_textures = true;
  int max_faces = 8;  // faces tracked and swapped at once
  // What hides a face that is not swapped (a face not yet tracked, a fit that
  // is not vouched for, a face beyond max_faces, a lost face's last region
  // while it lingers).
  ConcealMode conceal = ConcealMode::None;
  // With conceal on, a swapped face's surroundings are hidden too: the head
  // around the pasted face (hairline, ears, jaw, beard), by which a
  // recogniser still knew a swapped person (docs/results.md). Off, only
  // faces that are not swapped are hidden.
  bool conceal_surroundings = true;
  // Frames a lost face lingers: concealed where it was, and taking up its
  // track (target, identity baseline) again if found there.
  int linger_frames = 12;
  // Detection on a thread of its own, never stalling process() (streams), or
  // on the caller's thread (stills, offline runs: the same output every run).
  bool background_detection = true;
  // While faces are tracked, look for new ones every this many frames.
  int detect_interval = 2;
  // In Track mode, draw the tracked landmarks; off, frames are never written
  // and the faces are only reported.
  bool draw_landmarks = true;
};

// The options for unrelated photos, each searched afresh (aamtool swap
// --stills): a face there has one picture to be found in, not the frames
// that follow, so where the fits from the detector's box vouch for none, it
// takes more starts (TrackerOptions::box_starts_in_doubt). Chosen on HELEN
// 0-199 with the paste gate (docs/results.md, "Only good fits are pasted"):
// 2 more paste 191 of the 200 faces against 189, none of them a fit that
// missed the face; 4 paste 193, one of them at NME 0.265. Where even those
// vouch for none, two restarts from the best fit
// (TrackerOptions::box_confirmations) paste 196, none of the 5 added over
// NME 0.031, and pass over a shop sign the detector took for a face.
inline constexpr int kStillPhotoStartsInDoubt = 2;
inline constexpr int kStillPhotoConfirmations = 2;
inline SwapOptions still_photo_options(SwapOptions options) {
  options.tracker.box_starts_in_doubt = kStillPhotoStartsInDoubt;
  options.tracker.box_confirmations = kStillPhotoConfirmations;
  return options;
}

// What happened to one face in a frame.
enum class FaceOutcome {
  Swapped,    // the target's face was drawn over it (or, in expression transfer, it drove the scene)
  Concealed,  // blurred or pixelated
  Drawn,      // its landmarks were drawn (mode track)
  Untouched,  // left as it was (not vouched for, lingering or untracked, and conceal is off)
};
const char* outcome_name(FaceOutcome outcome);

struct FaceReport {
  int id = 0;                // track id; 0 for a detected face without a track
  FaceOutcome outcome = FaceOutcome::Untouched;
  bool tracked = false;      // fitted in this frame
  bool started = false;      // its track started (or resumed) in this frame
  bool vouched = false;      // the fit can be vouched for (only such fits are pasted)
  double quality = 0;
  Shape landmarks;           // image coordinates; empty unless tracked
  Similarity2 pose;          // reference frame → image, when tracked
  cv::Rect region;           // frame region of the face (its last one while lingering)
  int target = -1;           // index of its target model, -1 if none
};

struct SwapTimings {
  double track_ms = 0;       // fitting every face
  double detect_ms = 0;      // detection work on the caller's thread (handing a frame over, or detecting)
  double transfer_ms = 0;
  double conceal_ms = 0;
  CompositeTimings composite;
  int swapped = 0;           // faces swapped in this frame
  double total_ms = 0;
};

// Why a setting or a model cannot be used: `what()` names the property or
// file. The kinds let a caller map it (the element onto GStreamer errors).
class SwapSetupError : public std::runtime_error {
 public:
  enum class Kind { NotFound, Unreadable, Unusable };
  SwapSetupError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

class FaceSwapper {
 public:
  // Throws IncompatibleModels for models that cannot exchange expressions,
  // std::invalid_argument for bad options (weights, alpha) or a source model
  // without fitting data. `targets` are assigned to new tracks in turn. A
  // detector may be given (tests, an application's own); by default the
  // source model's calibrated one.
  FaceSwapper(std::shared_ptr<const Model> source, std::vector<std::shared_ptr<const Model>> targets,
              const SwapOptions& options, std::unique_ptr<FaceDetector> detector = nullptr);
  FaceSwapper(std::shared_ptr<const Model> source, std::shared_ptr<const Model> target, const SwapOptions& options,
              std::unique_ptr<FaceDetector> detector = nullptr);

  // The still image for ExpressionTransfer: fitted once with the first
  // target model. Throws std::runtime_error if no face of the target is
  // found in it.
  void set_scene(const cv::Mat& scene_bgr);
  bool has_scene() const { return !scene_.empty(); }

  // Per-frame settings, taking effect at the next frame; each throws
  // std::invalid_argument (naming the problem) and keeps the old value.
  void set_alpha(double alpha);
  void set_weights(const std::vector<double>& weights);  // empty: defaults
  void set_mode(SwapMode mode);
  void set_compositor_options(const CompositorOptions& options);
  void set_conceal(ConcealMode mode);
  void set_max_faces(int max_faces);
  // Applies every per-frame setting of `options` that differs from the last
  // ones asked for (alpha, weights, mode, compositing, conceal, max faces,
  // linger, detection interval and thread); the settings fixed at
  // construction (models, tracker thresholds, identity frames) are ignored.
  // Returns a message for each setting refused (the old value stays), empty
  // if all were taken. What the element calls for every frame.
  std::vector<std::string> update(const SwapOptions& options);
  const SwapOptions& options() const { return options_; }

  // Forget every face (seek, flush, new frame size).
  void reset();
  // Does once, on the calling thread, the work on a frame of this format and
  // size whose first run on a thread is slow (OpenCV's setup, 2 to 4 ms),
  // and leaves `frame` as it is: called where the format becomes known on
  // the thread that will process the frames (the element's set_info), so
  // that the first frame does not wait for it. Optional.
  void prepare_thread(const ImageView& frame) { tracker_.prepare_thread(frame); }

  // Processes one frame in place, of any format (ImageView: packed RGB, or
  // Y'CbCr planar, semi-planar or packed, subsampled or not): the tracker
  // reads its grey (on Y'CbCr the luma plane), and only the faces' regions
  // are written. Frames with no face are left untouched (in
  // ExpressionTransfer they show the scene's own face). Returns a report per
  // face: tracked ones first (oldest track first), then lingering ones, then
  // detected faces without a track.
  // The same as track() then, if it writes(), composite().
  const std::vector<FaceReport>& process(ImageView& frame);
  // The two halves of process(), for a caller that can read a frame before
  // it may write it (the element, which copies a shared buffer only when it
  // is written): track() finds the faces without writing the frame, and
  // reports them untouched; writes() says whether composite() would write
  // anything into it; composite() then draws into the same frame (its bytes
  // unchanged since track(), possibly at another address) and completes the
  // reports' outcomes.
  const std::vector<FaceReport>& track(const ImageView& frame);
  bool writes() const;
  const std::vector<FaceReport>& composite(ImageView& frame);
  // The same on a packed frame (CV_8UC3/CV_8UC4 in `layout`).
  const std::vector<FaceReport>& process(cv::Mat& frame, const PixelLayout& layout) {
    ImageView view = ImageView::packed(frame, layout);
    return process(view);
  }
  const std::vector<FaceReport>& track(const cv::Mat& frame, const PixelLayout& layout) {
    return track(ImageView::packed(const_cast<cv::Mat&>(frame), layout));
  }
  const std::vector<FaceReport>& composite(cv::Mat& frame, const PixelLayout& layout) {
    ImageView view = ImageView::packed(frame, layout);
    return composite(view);
  }
  const std::vector<FaceReport>& faces() const { return reports_; }

  const SwapTimings& timings() const { return timings_; }
  const MultiFaceTracker& tracker() const { return tracker_; }
  // The compositor and transfer of target `k`.
  const Compositor& compositor(size_t k = 0) const { return targets_.at(k).compositor; }
  const TransferMatrix& transfer(size_t k = 0) const { return targets_.at(k).transfer; }
  size_t target_count() const { return targets_.size(); }
  SwapMode mode() const { return options_.mode; }

 private:
  struct Target {
    TransferMatrix transfer;
    Compositor compositor;
    Target(const std::shared_ptr<const Model>& source, const std::shared_ptr<const Model>& target,
           const SwapOptions& options)
        : transfer(source, target, options.alpha), compositor(target, options.compositor) {}
  };
  // What the swapper keeps of each track.
  struct FaceState {
    int id = 0;
    int target = 0;
    IdentityBaseline identity;
    CompositeState composite;
  };
  FaceState& state_of(int id);
  bool fit_scene_to(cv::Size frame_size);  // whether the scene was scaled afresh
  void swap_face(const TrackedFace& face, FaceState& state, ImageView& frame, FaceReport& report);
  void conceal(const cv::Rect& region, ImageView& frame, FaceReport& report);
  void conceal_around(const TrackedFace& face, ImageView& frame);
  static MultiFaceTrackerOptions tracker_options(const SwapOptions& options);
  void set_tracking(const SwapOptions& options);

  SwapOptions options_;
  SwapOptions requested_;  // what update() was last asked for
  MultiFaceTracker tracker_;
  std::vector<Target> targets_;
  Eigen::VectorXd weights_;
  std::vector<FaceState> states_;
  int tracks_started_ = 0;  // for assigning targets in turn
  std::vector<FaceReport> reports_;
  Eigen::VectorXd rho_s_;  // what is transferred: ρ_s − ρ̄_s (docs/method.md, section 2)
  Shape synth_shape_;
  Eigen::VectorXf synth_texture_;
  Concealer concealer_;
  std::vector<cv::Point2f> outline_points_;  // a face's landmarks, for conceal_around
  std::vector<cv::Point2f> covered_points_;  // where its pasted face will lie, for conceal_around
  SwapTimings timings_;
  // The scene, as given and fitted, and as scaled to the current frame size.
  cv::Mat scene_;
  Shape scene_shape_;
  CompositeState scene_composite_;
  cv::Size scaled_size_;
  cv::Mat scaled_scene_;
  FormattedImage formatted_scene_;  // scaled_scene_ in the frames' format
  Shape scaled_shape_;
};

// Draws tracked landmarks on a frame (the Track mode), in place.
void draw_track(ImageView& frame, const Shape& landmarks, bool tracked);
void draw_track(cv::Mat& frame, const PixelLayout& layout, const Shape& landmarks, bool tracked);

}  // namespace aam
