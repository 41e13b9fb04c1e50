// Placing a synthesised face on a head and blending it into a frame
// (docs/method.md, "Placement", "Colour" and "Compositing"): a landmark-weighted similarity puts the face
// where the head is, the same solver on RGB matches its colours to the skin
// underneath, and a Gaussian-feathered mask of the face outline blends it in.
// Only the face's bounding region is touched; per-frame buffers are reused.
#pragma once

#include <opencv2/core.hpp>

#include "aam/image_view.h"
#include "aam/model.h"
#include "aam/similarity.h"
#include "aam/pixel_layout.h"

namespace aam {

// The similarity placing `face` (reference frame) onto `head` (image), by
// weighted Umeyama. Throws DegenerateAlignment for unusable weights or points.
Similarity2 place_face(const Shape& face, const Shape& head, const Eigen::VectorXd& weights);

// The feathered blending mask of a scheme's face outline in a texture frame:
// 1 inside, falling to 0 at the outline through a Gaussian of standard
// deviation `feather` × the frame's face width (so it scales with the face).
cv::Mat feathered_mask(const TextureFrame& texture_frame, const LandmarkScheme& scheme, double feather);

// How far a colour transform may go (docs/method.md, "Colour"): skin seen
// under any light is turned only a little in RGB, and brightened or darkened
// within limits; what goes further is a mismatch (a fit on the wrong place,
// a background face, a hand) and would paint a tint no skin has.
struct ColourBounds {
  double max_rotation = 0.17;     // radians (about 10°) about any axis
  double min_scale = 0.5, max_scale = 2.0;
  double max_shift = 0.35;        // of the [0, 1] range, per channel
};
// The transform brought within `bounds`: the rotation's angle clamped about
// its own axis and the scale clamped, with the face's mean colour `mean`
// still mapped where `colour` maps it, but no further than max_shift per
// channel.
ColourTransform bounded_colour(const ColourTransform& colour, const Eigen::Vector3d& mean, const ColourBounds& bounds);

struct CompositorOptions {
  bool colour_transfer = true;
  // Gaussian sd as a fraction of the face width. 0.02: at 0.04 the soft edge
  // let a third of the swapped HELEN faces show enough of their own eyes,
  // brows and cheeks to be recognised (docs/results.md, "Identity removal").
  double feather = 0.02;
  int colour_samples = 400;      // pixels used to estimate the colour transform
  // Temporal smoothing of placement and colour between frames: 0 = none,
  // values towards 1 follow more slowly. A little placement smoothing keeps
  // the placed face as steady as the tracked one or steadier (measured in
  // docs/results.md, "Stability") and lags by well under a frame.
  double placement_smoothing = 0.3;
  double colour_smoothing = 0.5;
  ColourBounds colour_bounds;
};

struct CompositeTimings {
  double placement_ms = 0, colour_ms = 0, render_ms = 0;
  double total() const { return placement_ms + colour_ms + render_ms; }
  CompositeTimings& operator+=(const CompositeTimings& o) {
    placement_ms += o.placement_ms, colour_ms += o.colour_ms, render_ms += o.render_ms;
    return *this;
  }
};

// What a compositor keeps of one face from frame to frame: the smoothed
// placement and colour transform.
struct CompositeState {
  Similarity2 placement;
  ColourTransform colour;
  bool have_previous = false;
  void reset() { have_previous = false; }
};

class Compositor {
 public:
  Compositor(std::shared_ptr<const Model> target, const CompositorOptions& options = {});

  void set_options(const CompositorOptions& options);
  const CompositorOptions& options() const { return options_; }
  // Forget the smoothing state of draw() without a state of its own (new
  // shot, seek, new caps).
  void reset();

  // Draws the synthesised target face (`shape` in the reference frame,
  // `texture` over the target's texture frame) onto `frame`, placed on the
  // head whose landmarks are `head` (image coordinates) with placement
  // `weights`. Colours are matched to what lies under the face in `frame`,
  // within the options' bounds; with `match_colour` false (a fit in doubt)
  // the face keeps the colour transform it had, or its own colours. `state`
  // is the face's smoothing state (the compositor's own one when omitted).
  // Returns the touched rectangle; an empty one (and the frame untouched) if
  // placement is impossible.
  // The frame may be of any format (ImageView): on Y'CbCr the colours under
  // the face are read through its matrix and the face is written as luma and
  // chroma, each chroma sample blended by the mask averaged over its pixels.
  cv::Rect draw(const Shape& shape, const Eigen::VectorXf& texture, const Shape& head, const Eigen::VectorXd& weights,
                ImageView& frame, CompositeState& state, bool match_colour = true);
  cv::Rect draw(const Shape& shape, const Eigen::VectorXf& texture, const Shape& head, const Eigen::VectorXd& weights,
                cv::Mat& frame, const PixelLayout& layout, CompositeState& state, bool match_colour = true) {
    ImageView view = ImageView::packed(frame, layout);
    return draw(shape, texture, head, weights, view, state, match_colour);
  }
  cv::Rect draw(const Shape& shape, const Eigen::VectorXf& texture, const Shape& head, const Eigen::VectorXd& weights,
                cv::Mat& frame, const PixelLayout& layout) {
    return draw(shape, texture, head, weights, frame, layout, own_state_);
  }

  // The last placement and colour transform (for inspection and tests).
  const Similarity2& placement() const { return last_->placement; }
  const ColourTransform& colour() const { return last_->colour; }
  const Shape& placed_shape() const { return placed_; }
  const CompositeTimings& timings() const { return timings_; }

 private:
  ColourTransform estimate_colour(const ImageView& frame, const Similarity2& placement);

  std::shared_ptr<const Model> target_;
  CompositorOptions options_;
  cv::Mat mask_;         // feathered alpha in the texture frame
  cv::Mat frame_image_;  // RGBA float texture in the frame, reused
  cv::Mat blurred_;      // its low-pass copy, for pairing colours
  std::vector<int> colour_pixels_;  // texture-frame pixels used for colour matching
  SimilarityTransform<3>::Points synth_rgb_, under_rgb_;
  CompositeState own_state_;
  const CompositeState* last_ = &own_state_;
  Shape placed_;
  CompositeTimings timings_;
};

}  // namespace aam
