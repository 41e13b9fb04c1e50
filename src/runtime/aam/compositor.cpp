#include "aam/compositor.h"
#include "aam/timing.h"
#include "aam/warp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <Eigen/Geometry>

namespace aam {

Similarity2 place_face(const Shape& face, const Shape& head, const Eigen::VectorXd& weights) {
  return umeyama<2>(face, head, weights);
}

cv::Mat feathered_mask(const TextureFrame& texture_frame, const LandmarkScheme& scheme, double feather) {
  // Drawn 4× finer and shrunk, so that the outline is smooth.
  const int up = 4;
  cv::Mat fine(texture_frame.height() * up, texture_frame.width() * up, CV_8UC1, cv::Scalar(0));
  std::vector<cv::Point> polygon;
  for (int i : scheme.outline)
    polygon.emplace_back(cvRound((texture_frame.vertices()(i, 0) + 0.5) * up),
                         cvRound((texture_frame.vertices()(i, 1) + 0.5) * up));
  cv::fillPoly(fine, std::vector<std::vector<cv::Point>>{polygon}, cv::Scalar(255), cv::LINE_AA);
  cv::Mat inside;
  cv::resize(fine, inside, texture_frame.region_mask().size(), 0, 0, cv::INTER_AREA);
  cv::Mat mask;
  inside.convertTo(mask, CV_32F, 1.0 / 255.0);
  const double face_width = texture_frame.vertices().col(0).maxCoeff() - texture_frame.vertices().col(0).minCoeff();
  const double sigma = std::max(0.0, feather) * face_width;
  if (sigma > 0.05) {
    // Shrink by two standard deviations so that the blurred edge reaches 0 at the outline.
    const int r = std::max(1, static_cast<int>(std::lround(2 * sigma)));
    cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
    cv::GaussianBlur(mask, mask, cv::Size(0, 0), sigma, sigma, cv::BORDER_CONSTANT);
  }
  cv::Mat region;
  texture_frame.region_mask().convertTo(region, CV_32F, 1.0 / 255.0);
  return mask.mul(region);
}

Compositor::Compositor(std::shared_ptr<const Model> target, const CompositorOptions& options)
    : target_(std::move(target)) {
  if (!target_) throw std::invalid_argument("compositing needs a target model");
  set_options(options);
}

void Compositor::set_options(const CompositorOptions& options) {
  if (!(options.feather >= 0 && options.feather <= 0.5)) throw std::invalid_argument("feather must be between 0 and 0.5");
  if (!(options.placement_smoothing >= 0 && options.placement_smoothing < 1) ||
      !(options.colour_smoothing >= 0 && options.colour_smoothing < 1))
    throw std::invalid_argument("smoothing must be in [0, 1)");
  const bool new_mask = mask_.empty() || options.feather != options_.feather;
  options_ = options;
  const TextureFrame& tf = *target_->texture_frame;
  if (new_mask) mask_ = feathered_mask(tf, *target_->scheme, options_.feather);
  // Colour is matched on pixels well inside the face, evenly spread.
  std::vector<int> inside;
  for (int k = 0; k < tf.pixel_count(); ++k)
    if (mask_.at<float>(tf.pixels()[k].y, tf.pixels()[k].x) > 0.95f) inside.push_back(k);
  colour_pixels_.clear();
  const int want = std::max(3, options_.colour_samples);
  const double step = std::max(1.0, static_cast<double>(inside.size()) / want);
  for (double at = 0; at < inside.size(); at += step) colour_pixels_.push_back(inside[static_cast<size_t>(at)]);
  synth_rgb_.resize(static_cast<Eigen::Index>(colour_pixels_.size()), 3);
  under_rgb_.resize(static_cast<Eigen::Index>(colour_pixels_.size()), 3);
}

ColourTransform bounded_colour(const ColourTransform& colour, const Eigen::Vector3d& mean, const ColourBounds& bounds) {
  ColourTransform b = colour;
  if (!b.rotation.allFinite() || !std::isfinite(b.scale) || !b.translation.allFinite()) return ColourTransform();
  // Where the face's mean colour goes is what the colours under the face
  // say most reliably: it is kept while the turn and the gain are clamped.
  const Eigen::Vector3d mean_to = colour.apply(mean);
  const Eigen::AngleAxisd turn(b.rotation);
  if (std::abs(turn.angle()) > bounds.max_rotation)
    b.rotation = Eigen::AngleAxisd(std::copysign(bounds.max_rotation, turn.angle()), turn.axis()).toRotationMatrix();
  b.scale = std::clamp(b.scale, bounds.min_scale, bounds.max_scale);
  // The shift is bounded where it matters, at the face's mean colour.
  const Eigen::Vector3d moved = (mean_to - mean).cwiseMax(-bounds.max_shift).cwiseMin(bounds.max_shift);
  b.translation = mean + moved - b.linear() * mean;
  return b;
}

void Compositor::reset() { own_state_.reset(); }

ColourTransform Compositor::estimate_colour(const ImageView& frame, const Similarity2& placement) {
  const TextureFrame& tf = *target_->texture_frame;
  // Colours are paired at a coarse scale (about 1/25 of the face): two
  // different faces agree on where skin, brows and lips are, not on their
  // fine detail.
  cv::GaussianBlur(frame_image_, blurred_, cv::Size(0, 0), std::max(0.8, 0.03 * tf.width()));
  const int r = std::max(0, static_cast<int>(std::lround(0.03 * tf.width() * placement.scale / tf.scale())));
  for (size_t s = 0; s < colour_pixels_.size(); ++s) {
    const auto& p = tf.pixels()[colour_pixels_[s]];
    const Eigen::Vector2d at = tf.position_at(p, placed_);
    const int xc = static_cast<int>(std::lround(at.x())), yc = static_cast<int>(std::lround(at.y()));
    double sum[3] = {0, 0, 0};
    int n = 0;
    // A 5 × 5 grid over the box stands for the box's mean.
    const int step = std::max(1, r / 2);
    for (int yy = std::max(0, yc - r); yy <= std::min(frame.height - 1, yc + r); yy += step) {
      for (int xx = std::max(0, xc - r); xx <= std::min(frame.width - 1, xc + r); xx += step) {
        float rgb[3];
        rgb_at(frame, xx, yy, rgb);
        sum[0] += rgb[0], sum[1] += rgb[1], sum[2] += rgb[2];
        ++n;
      }
    }
    const Eigen::Index row = static_cast<Eigen::Index>(s);
    const float* synth = blurred_.ptr<float>(p.y) + 4 * p.x;
    for (int k = 0; k < 3; ++k) {
      synth_rgb_(row, k) = synth[k];
      under_rgb_(row, k) = n ? sum[k] / (255.0 * n) : synth[k];
    }
  }
  ColourTransform fresh;
  try {
    // Symmetric scale: the two faces' colours correspond only loosely, and
    // the least-squares scale would flatten the pasted face's contrast.
    fresh = umeyama<3>(synth_rgb_, under_rgb_, Eigen::VectorXd(), ScaleEstimate::Symmetric);
  } catch (const DegenerateAlignment&) {
    // A flat synthesised face has no colour axes to turn: match the means only.
    fresh = ColourTransform();
    fresh.translation = (under_rgb_.colwise().mean() - synth_rgb_.colwise().mean()).transpose();
  }
  return bounded_colour(fresh, synth_rgb_.colwise().mean().transpose(), options_.colour_bounds);
}

cv::Rect Compositor::draw(const Shape& shape, const Eigen::VectorXf& texture, const Shape& head,
                          const Eigen::VectorXd& weights, ImageView& frame, CompositeState& state,
                          bool match_colour) {
  const auto t0 = std::chrono::steady_clock::now();
  timings_ = CompositeTimings();
  last_ = &state;
  const TextureFrame& tf = *target_->texture_frame;
  if (texture.size() != 3 * tf.pixel_count() || shape.rows() != target_->point_count() ||
      head.rows() != target_->point_count())
    throw std::invalid_argument("compositing: shape or texture does not belong to the target model");
  Similarity2 fresh;
  try {
    fresh = place_face(shape, head, weights);
  } catch (const DegenerateAlignment&) {
    return {};
  }
  const bool smooth = state.have_previous;
  if (smooth && options_.placement_smoothing > 0) {
    const double s = options_.placement_smoothing;
    state.placement = similarity_from_params(s * similarity_params(state.placement) + (1 - s) * similarity_params(fresh));
  } else {
    state.placement = fresh;
  }
  state.placement.apply(shape, placed_);
  if (!placed_.allFinite()) return {};
  const auto t1 = std::chrono::steady_clock::now();
  // The colour map is applied to the texture (a few thousand pixels), not to
  // the pixels it covers in the frame.
  texture_to_frame_image(tf, texture.data(), mask_, frame_image_);
  if (options_.colour_transfer) {
    if (match_colour) {
      const ColourTransform measured = estimate_colour(frame, state.placement);
      if (!smooth || options_.colour_smoothing <= 0) {
        state.colour = measured;
      } else {
        // Smoothed as an affine colour map (the blend of two similarities).
        const double s = options_.colour_smoothing;
        const Eigen::Matrix3d linear = s * state.colour.linear() + (1 - s) * measured.linear();
        state.colour.rotation = linear;
        state.colour.scale = 1.0;
        state.colour.translation = s * state.colour.translation + (1 - s) * measured.translation;
      }
    } else if (!smooth) {
      state.colour = ColourTransform();  // a face in doubt keeps its own colours
    }
    map_colours(frame_image_, state.colour);
  }
  state.have_previous = true;
  const auto t2 = std::chrono::steady_clock::now();
  const cv::Rect touched = render_frame_image(tf, frame_image_, placed_, frame);
  const auto t3 = std::chrono::steady_clock::now();
  timings_ = {ms_between(t0, t1), ms_between(t1, t2), ms_between(t2, t3)};
  return touched;
}

}  // namespace aam
