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
#include "aam/warp.h"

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
  // How far the face's mean colour may move, of the [0, 1] range: along the
  // grey axis (brighter or darker) by max_brightness_shift, across it (a
  // tint) by max_tint_shift per channel. Skins differ far more in brightness
  // than in tint: a pale target's face on a dark-skinned man needs a
  // darkening of about 0.4 in every channel.
  double max_brightness_shift = 0.6;
  double max_tint_shift = 0.35;
  // The saturation gain (colourfulness of the skin under the face over that
  // of the mapped face): 0 turns the face grey on a greyscale photo; much
  // above 1 would be a tint no skin has.
  double max_saturation = 1.25;
};
// The transform brought within `bounds`: the rotation's angle clamped about
// its own axis and the scale clamped, with the face's mean colour `mean`
// still mapped where `colour` maps it, but no further than the shift bounds.
ColourTransform bounded_colour(const ColourTransform& colour, const Eigen::Vector3d& mean, const ColourBounds& bounds);

using ColourPairs = SimilarityTransform<3>::Points;  // one RGB colour per row, on [0, 1]

// How much more saturated the colours `under` are than `face`: the ratio of
// their root-mean-square distances from the grey axis (1 when `face` is grey).
double saturation_ratio(const ColourPairs& face, const ColourPairs& under);
// The same for how far the colours stray from their own mean colour across
// the grey axis: 1 when `face` does not; a shared tint does not count.
double chroma_variation_ratio(const ColourPairs& face, const ColourPairs& under);

// How a face's colours are matched to what lies under it: in full (the
// bounded similarity, then the saturation), or, for a fit in doubt whose
// samples may not be on its face, cautiously: only its brightness, contrast
// and saturation (no more than its own), never a tint.
enum class ColourMatch { Full, Cautious };

// The colour map from a face's colours `face` to the colours `under` them
// (row by row), within `bounds` (docs/method.md, "Colour").
ColourMap matched_colour(const ColourPairs& face, const ColourPairs& under, const ColourBounds& bounds,
                         ColourMatch how);
// The same with `scratch` holding the face's colours as mapped on the way,
// reused from call to call (reallocated only when the number of colours changes).
ColourMap matched_colour(const ColourPairs& face, const ColourPairs& under, const ColourBounds& bounds,
                         ColourMatch how, ColourPairs& scratch);

// Moves the colour pairs (rows of `face` and `under` alike) whose colour
// under the face is like skin to the top, and returns how many they are. Like
// skin is within 45° of the hue of the median colour under the face and at
// least 0.3 of its colourfulness (chroma over brightness). A pasted face often
// reaches past the head under it (a turned head's far cheek, a loose fit), and
// the backdrop there would tint the whole face: a green one turns its paler
// parts grey-green. Where fewer than half the pairs are like skin, or the
// median is grey or more than 45° from the hue of the face's own skin
// (then it is the backdrop), all are kept (returns the count of rows).
// `face_skin` is the face's own skin colour (Compositor: the median of its
// texture's colour samples).
Eigen::Index keep_skin_pairs(ColourPairs& face, ColourPairs& under, const Eigen::Vector3d& face_skin);

// Fades out (alpha towards 0) the pixels `band` of a frame image (from
// texture_to_frame_image) whose colour is of a hue foreign to the face's skin
// colour `skin`: more than 45° away from the skin's hue, gone at 90°, unless
// nearly grey. What the target's texture holds at its outline is sometimes
// not skin: the blue backdrop behind a jaw labelled a little wide, and its
// mix with the skin, purple, which colour matching would carry onto the
// photo. A grey `skin` fades nothing.
void fade_foreign_tints(cv::Mat& frame_image, const std::vector<cv::Point>& band, const Eigen::Vector3d& skin);

// Gives the pixels `band` of a frame image that are pale beside the skin
// colour `skin` (under 0.6 of its colourfulness, chroma over brightness), or
// of a hue foreign to it, the skin's hue and colourfulness at their own
// brightness; alpha is left as it is. What lies beside a target's jaw is
// often its skin mixed with the backdrop: greyish, it passes
// fade_foreign_tints, and colour matching, whose shift moves every colour
// alike, turns a grey blue-green beside warm skin. The faded backdrop itself
// is recoloured too, because bilinear sampling mixes its colour into the
// visible pixels beside it. Colours darker than 0.6 of the skin's brightness
// (stubble, shadow) are left; a grey skin recolours nothing.
void recolour_backdrop_mix(cv::Mat& frame_image, const std::vector<cv::Point>& band, const Eigen::Vector3d& skin);

// How far from `reference` towards `shape` (both shapes of one mesh) the
// face can go before any of `triangles` turns over: the largest t in [0, 1]
// for which reference + t·(shape − reference) keeps every one of them at
// least `min_area` of its area in `reference` (1 when `shape` does). A
// triangle turned over is where the warp would fold the texture onto itself:
// the transferred mouth opened, or brows drawn together, further than the
// target's mesh can be drawn.
double unfolded_share(const Shape& shape, const Shape& reference, const std::vector<Triangle>& triangles,
                      const std::vector<int>& which, double min_area = 0.02);

struct CompositorOptions {
  bool colour_transfer = true;
  // Gaussian sd as a fraction of the face width. 0.02: at 0.04 the soft edge
  // let a third of the swapped HELEN faces show enough of their own eyes,
  // brows and cheeks to be recognised (docs/results.md, "Identity removal").
  double feather = 0.02;
  // Pixels used to estimate the colour transform, evenly spread over the
  // face (each with a box of neighbours on either side). 200 since the
  // eyelid refinement of 2026-12-24 took 0.04 ms of the element's 1.0 ms
  // in I420: 400 cost 0.03 ms more (docs/results.md, "Formats").
  int colour_samples = 200;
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
// placement and colour map.
struct CompositeState {
  Similarity2 placement;
  ColourMap colour;
  bool have_previous = false;
  void reset() { have_previous = false; }
};

// The colour map applied to a frame image (as map_colours), except for two
// kinds of colour, each at the luma the map gives it:
// - colours darker than `skin` (the face's skin, before the map) take the hue
//   that the gains taking the skin where the map takes it, channel by
//   channel, give them, so that a dark feature keeps its own hue: from 0.8 of
//   the skin's brightness, fully at 0.4;
// - colours paler than the skin (less chroma over brightness) take the turn
//   about the grey axis and the gain across it that take the skin's chroma
//   where the map takes it, so that grey stays grey: from the skin's
//   colourfulness, fully at half of it.
// Pixels where `keep` (CV_8U, the frame image's size; may be empty) is set
// take the map as it is. Only the pixels of `rows` are mapped, all where it
// is empty.
void map_colours_keeping_dark_hues(cv::Mat& frame_image, const ColourMap& colour, const Eigen::Vector3d& skin,
                                   const cv::Mat& keep, const std::vector<RowSpan>& rows = {});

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
  // the face keeps the colour map it had or, new, is matched cautiously
  // (ColourMatch::Cautious). `state`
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
  const ColourMap& colour() const { return last_->colour; }
  const Shape& placed_shape() const { return placed_; }
  // The share of the synthesised shape's departure from the target's mean
  // that the last draw() kept (1 unless it would have folded the mesh).
  double expression_share() const { return expression_share_; }
  const CompositeTimings& timings() const { return timings_; }

  // The outline (scheme order, frame coordinates) of the target's mean face
  // placed on `head` as draw places a face, without smoothing: about where
  // a face drawn there will lie, before it is drawn. Empty when the
  // placement degenerates.
  void mean_outline_on(const Shape& head, const Eigen::VectorXd& weights, std::vector<cv::Point2f>& outline) const;

 private:
  // draw()'s three steps, each timed: the synthesised shape placed on the
  // head (into placed_; false where it cannot be), smoothed by `state`;
  // the texture laid out as frame_image_ and colour-matched to what lies
  // under the placed face; the frame image drawn.
  bool place(const Shape& shape, const Shape& head, const Eigen::VectorXd& weights, CompositeState& state);
  void colour_frame_image(const Eigen::VectorXf& texture, const ImageView& frame, CompositeState& state,
                          bool match_colour);
  ColourMap estimate_colour(const ImageView& frame, const Similarity2& placement, ColourMatch how);
  // The synthesised face's skin colour (in frame_image_, before matching).
  Eigen::Vector3d skin_colour(const TextureFrame& texture_frame);

  std::shared_ptr<const Model> target_;
  CompositorOptions options_;
  cv::Mat mask_;         // feathered alpha in the texture frame
  cv::Mat frame_image_;  // RGBA float texture in the frame, reused
  std::vector<int> colour_pixels_;  // texture-frame pixels used for colour matching
  // The frame image's float offsets of each colour pixel's box grid, pixel
  // s's from synth_taps_[synth_tap_start_[s]] to before synth_tap_start_[s + 1].
  std::vector<int> synth_taps_, synth_tap_start_;
  std::vector<cv::Point> edge_band_;  // texture-frame pixels near the outline (fade_foreign_tints)
  std::vector<cv::Point> cheek_band_;  // its part below the eyes (recolour_backdrop_mix)
  std::vector<int> visible_triangles_;  // triangles the mask shows (not those at its very edge)
  cv::Mat mouth_;  // CV_8U in the texture frame: 255 over the lips and the mouth between them
  Shape reference_shape_;               // the target's mean shape
  Shape unfolded_;                      // the synthesised shape, kept from folding
  double expression_share_ = 1.0;
  ColourPairs synth_rgb_, under_rgb_, mapped_rgb_;
  ColourPairs kept_synth_rgb_, kept_under_rgb_;  // the pairs keep_skin_pairs keeps, when not all
  std::vector<float> skin_samples_;  // the inside samples' red, then green, then blue values (skin_colour)
  Eigen::Vector3d skin_ = Eigen::Vector3d::Zero();
  CompositeState own_state_;
  const CompositeState* last_ = &own_state_;
  Shape placed_;
  CompositeTimings timings_;
};

}  // namespace aam
