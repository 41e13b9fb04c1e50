// Placing a synthesised face on a head and blending it into a frame
// (NOTES.md sections 2 and 3): a landmark-weighted similarity puts the face
// where the head is, the same solver on RGB matches its colours to the skin
// underneath, and a Gaussian-feathered mask of the face outline blends it in.
// Only the face's bounding region is touched; per-frame buffers are reused.
#pragma once

#include <opencv2/core.hpp>

#include "aam/model.h"
#include "aam/similarity.h"
#include "aam/warp.h"

namespace aam {

// Per-point weights for placement, ≥ 0 and not all zero; normalised here.
// Throws std::invalid_argument naming the problem otherwise.
Eigen::VectorXd checked_weights(const LandmarkScheme& scheme, const std::vector<double>& weights);

// The similarity placing `face` (reference frame) onto `head` (image), by
// weighted Umeyama. Throws DegenerateAlignment for unusable weights or points.
Similarity2 place_face(const Shape& face, const Shape& head, const Eigen::VectorXd& weights);

// The feathered blending mask of a scheme's face outline in a texture frame:
// 1 inside, falling to 0 at the outline through a Gaussian of standard
// deviation `feather` × the frame's face width (so it scales with the face).
cv::Mat feathered_mask(const TextureFrame& frame, const LandmarkScheme& scheme, double feather);

struct CompositorOptions {
  bool colour_transfer = true;
  double feather = 0.04;         // Gaussian sd as a fraction of the face width
  int colour_samples = 400;      // pixels used to estimate the colour transform
  // Temporal smoothing of placement and colour between frames: 0 = none,
  // values towards 1 follow more slowly. A little placement smoothing keeps
  // the placed face as steady as the tracked one or steadier (measured in
  // docs/results.md, "Stability") and lags by well under a frame.
  double placement_smoothing = 0.3;
  double colour_smoothing = 0.5;
};

struct CompositeTimings {
  double placement_ms = 0, colour_ms = 0, render_ms = 0;
};

class Compositor {
 public:
  Compositor(std::shared_ptr<const Model> target, const CompositorOptions& options = {});

  void set_options(const CompositorOptions& options);
  const CompositorOptions& options() const { return options_; }
  // Forget smoothing state (new shot, seek, new caps).
  void reset();

  // Draws the synthesised target face (`shape` in the reference frame,
  // `texture` over the target's texture frame) onto `frame`, placed on the
  // head whose landmarks are `head` (image coordinates) with placement
  // `weights`. Colours are matched to what lies under the face in `frame`
  // (or in `colour_reference` when given). Returns the touched rectangle;
  // an empty one (and the frame untouched) if placement is impossible.
  cv::Rect draw(const Shape& shape, const Eigen::VectorXf& texture, const Shape& head, const Eigen::VectorXd& weights,
                cv::Mat& frame, const PixelLayout& layout);

  // The last placement and colour transform (for inspection and tests).
  const Similarity2& placement() const { return placement_; }
  const ColourTransform& colour() const { return colour_; }
  const Shape& placed_shape() const { return placed_; }
  const CompositeTimings& timings() const { return timings_; }

 private:
  void estimate_colour(const cv::Mat& frame, const PixelLayout& layout);

  std::shared_ptr<const Model> target_;
  CompositorOptions options_;
  cv::Mat mask_;         // feathered alpha in the texture frame
  cv::Mat frame_image_;  // RGBA float texture in the frame, reused
  cv::Mat blurred_;      // its low-pass copy, for pairing colours
  std::vector<int> colour_pixels_;  // texture-frame pixels used for colour matching
  SimilarityTransform<3>::Points synth_rgb_, under_rgb_;
  Similarity2 placement_;
  ColourTransform colour_;
  Shape placed_;
  bool have_previous_ = false;
  CompositeTimings timings_;
};

}  // namespace aam
