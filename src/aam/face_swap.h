// The whole per-frame job: track the source face, transfer its expression to
// the target model, and composite the result (face swap onto the tracked head,
// or expression transfer onto a still scene of the target). What the
// GStreamer element and `aamtool swap` drive.
#pragma once

#include <memory>
#include <optional>

#include "aam/compositor.h"
#include "aam/tracker.h"
#include "aam/transfer.h"

namespace aam {

enum class SwapMode {
  FaceSwap,            // the target's face replaces the tracked face
  ExpressionTransfer,  // each frame is the target scene with the source's expression
  Track,               // only draws the tracked landmarks
};

struct SwapOptions {
  SwapMode mode = SwapMode::FaceSwap;
  double alpha = 0.6;
  CompositorOptions compositor;
  TrackerOptions tracker;
  std::vector<double> weights;  // placement weights; empty: the scheme's defaults
  // The source person's own average appearance, learnt over the first this
  // many frames of a track and subtracted before transfer, so that what is
  // transferred is the expression and not the person's identity (which a
  // generic source model would otherwise carry onto the target). Learnt
  // again when a face is found after more than `identity_forget_frames`
  // without one (it may be someone else). 0 turns it off (a person-specific
  // source model's mean already is the person).
  int identity_frames = 100;
  int identity_forget_frames = 50;
};

struct SwapTimings {
  double track_ms = 0, transfer_ms = 0;
  CompositeTimings composite;
};

class FaceSwapper {
 public:
  // Throws IncompatibleModels for models that cannot exchange expressions,
  // std::invalid_argument for bad options (weights, alpha) or a source model
  // without fitting data.
  FaceSwapper(std::shared_ptr<const Model> source, std::shared_ptr<const Model> target, const SwapOptions& options);

  // The still image for ExpressionTransfer: fitted once with the target
  // model. Throws std::runtime_error if no face of the target is found in it.
  void set_scene(const cv::Mat& scene_bgr);
  bool has_scene() const { return !scene_.empty(); }

  void set_alpha(double alpha);
  void set_weights(const std::vector<double>& weights);  // empty: defaults
  void set_mode(SwapMode mode);
  void set_compositor_options(const CompositorOptions& options);
  // Forget the tracked face (seek, flush, new frame size).
  void reset();

  // Processes one frame in place (CV_8UC3/CV_8UC4 in `layout`). Frames with
  // no tracked face are left untouched (in ExpressionTransfer they show the
  // scene's own face). Returns what the tracker found.
  const TrackResult& process(cv::Mat& frame, const PixelLayout& layout);

  const SwapTimings& timings() const { return timings_; }
  const Compositor& compositor() const { return compositor_; }
  const TransferMatrix& transfer() const { return transfer_; }
  Tracker& tracker() { return tracker_; }
  SwapMode mode() const { return mode_; }

 private:
  void fit_scene_to(cv::Size frame_size);

  // Alpha, weights and compositor options live in the parts that use them.
  SwapMode mode_;
  int identity_frames_, identity_forget_frames_;
  Tracker tracker_;
  TransferMatrix transfer_;
  Compositor compositor_;
  Eigen::VectorXd weights_;
  Eigen::VectorXd identity_;   // running mean of the source's appearance parameters
  int identity_count_ = 0;
  int frames_without_face_ = 0;
  Eigen::VectorXd expression_;
  Shape synth_shape_;
  Eigen::VectorXf synth_texture_;
  SwapTimings timings_;
  // The scene, as given and fitted, and as scaled to the current frame size.
  cv::Mat scene_;
  Shape scene_shape_;
  cv::Size scaled_size_;
  cv::Mat scaled_scene_;
  Shape scaled_shape_;
};

// Draws tracked landmarks on a frame (the Track mode), in place.
void draw_track(cv::Mat& frame, const PixelLayout& layout, const Shape& landmarks, bool tracked);

}  // namespace aam
