#include "aam/face_swap.h"
#include "aam/timing.h"

#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace aam {
namespace {

// Writes only the colour bytes of a pixel: alpha and padding stay as they were.
inline void put_rgb(cv::Mat& frame, const PixelLayout& layout, int x, int y, const cv::Vec3b& rgb) {
  uint8_t* px = frame.ptr<uint8_t>(y) + static_cast<size_t>(x) * layout.channels;
  px[layout.r] = rgb[0];
  px[layout.g] = rgb[1];
  px[layout.b] = rgb[2];
}

}  // namespace

void draw_track(cv::Mat& frame, const PixelLayout& layout, const Shape& landmarks, bool tracked) {
  if (!tracked) return;
  const int radius = std::max(1, std::min(frame.cols, frame.rows) / 240);
  const cv::Vec3b colour(40, 255, 40);
  for (int i = 0; i < landmarks.rows(); ++i) {
    const int cx = static_cast<int>(std::lround(landmarks(i, 0))), cy = static_cast<int>(std::lround(landmarks(i, 1)));
    for (int y = std::max(0, cy - radius); y <= std::min(frame.rows - 1, cy + radius); ++y)
      for (int x = std::max(0, cx - radius); x <= std::min(frame.cols - 1, cx + radius); ++x)
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= radius * radius) put_rgb(frame, layout, x, y, colour);
  }
}

FaceSwapper::FaceSwapper(std::shared_ptr<const Model> source, std::shared_ptr<const Model> target,
                         const SwapOptions& options)
    : mode_(options.mode),
      identity_frames_(options.identity_frames),
      identity_forget_frames_(options.identity_forget_frames),
      tracker_(source, options.tracker),
      transfer_(source, target, options.alpha),
      compositor_(target, options.compositor) {
  set_weights(options.weights);
  tracker_.set_compute_appearance(options.mode != SwapMode::Track);
}

void FaceSwapper::set_alpha(double alpha) {
  transfer_.set_alpha(alpha);
}

void FaceSwapper::set_weights(const std::vector<double>& weights) {
  const LandmarkScheme& scheme = *transfer_.target().scheme;
  weights_ = checked_weights(scheme, weights.empty() ? scheme.default_weights : weights);
}

void FaceSwapper::set_mode(SwapMode mode) {
  if (mode == SwapMode::ExpressionTransfer && scene_.empty())
    throw std::invalid_argument("expression transfer needs a target scene");
  if (mode != mode_) compositor_.reset();
  mode_ = mode;
  // Only a rendered face needs the tracked face's appearance.
  tracker_.set_compute_appearance(mode != SwapMode::Track);
}

void FaceSwapper::set_compositor_options(const CompositorOptions& options) {
  compositor_.set_options(options);
}

void FaceSwapper::reset() {
  tracker_.reset();
  compositor_.reset();
  identity_count_ = 0;
  frames_without_face_ = 0;
}

void FaceSwapper::set_scene(const cv::Mat& scene) {
  if (scene.empty()) throw std::runtime_error("the target scene is empty");
  cv::Mat bgr;
  if (scene.channels() == 1)
    cv::cvtColor(scene, bgr, cv::COLOR_GRAY2BGR);
  else if (scene.channels() == 4)
    cv::cvtColor(scene, bgr, cv::COLOR_BGRA2BGR);
  else
    bgr = scene.clone();
  const auto& target = transfer_.target_model();
  if (!target->fitting) throw std::runtime_error("the target model has no fitting data to find its face in the scene");
  Tracker finder(target);
  const TrackResult& r = finder.detect_and_fit(bgr, PixelLayout::bgr());
  if (!r.tracked) throw std::runtime_error("no face of the target model was found in the scene");
  scene_ = bgr;
  scene_shape_ = r.landmarks;
  scaled_size_ = cv::Size();
  compositor_.reset();
}

void FaceSwapper::fit_scene_to(cv::Size size) {
  if (size == scaled_size_) return;
  // Scaled to cover the frame without distortion, centred.
  const double s = std::max(static_cast<double>(size.width) / scene_.cols, static_cast<double>(size.height) / scene_.rows);
  const cv::Size covered(std::max(size.width, static_cast<int>(std::ceil(scene_.cols * s))),
                         std::max(size.height, static_cast<int>(std::ceil(scene_.rows * s))));
  cv::Mat big;
  cv::resize(scene_, big, covered, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  const int ox = (covered.width - size.width) / 2, oy = (covered.height - size.height) / 2;
  scaled_scene_ = big(cv::Rect(ox, oy, size.width, size.height)).clone();
  const double sx = static_cast<double>(covered.width) / scene_.cols, sy = static_cast<double>(covered.height) / scene_.rows;
  scaled_shape_ = scene_shape_;
  scaled_shape_.col(0) = (scene_shape_.col(0).array() + 0.5) * sx - 0.5 - ox;
  scaled_shape_.col(1) = (scene_shape_.col(1).array() + 0.5) * sy - 0.5 - oy;
  scaled_size_ = size;
}

const TrackResult& FaceSwapper::process(cv::Mat& frame, const PixelLayout& layout) {
  timings_ = SwapTimings();
  const auto t0 = std::chrono::steady_clock::now();
  const TrackResult& r = tracker_.track(frame, layout);
  timings_.track_ms = ms_since(t0);
  if (mode_ == SwapMode::Track) {
    draw_track(frame, layout, r.landmarks, r.tracked);
    return r;
  }
  if (mode_ == SwapMode::ExpressionTransfer) {
    if (scene_.empty()) throw std::logic_error("expression transfer without a scene");
    fit_scene_to(frame.size());
    // The scene's colour bytes into the frame's order; alpha and padding
    // bytes of the frame stay as they were.
    const int bgr_to_frame[] = {0, layout.b, 1, layout.g, 2, layout.r};
    cv::mixChannels(&scaled_scene_, 1, &frame, 1, bgr_to_frame, 3);
  }
  if (!r.tracked) {
    ++frames_without_face_;
    return r;
  }
  const auto t1 = std::chrono::steady_clock::now();
  if (identity_frames_ > 0) {
    // A face found after a long absence may be someone else.
    if (frames_without_face_ > identity_forget_frames_) identity_count_ = 0;
    if (identity_count_ == 0) identity_ = r.appearance;
    if (identity_count_ < identity_frames_) {
      ++identity_count_;
      identity_ += (r.appearance - identity_) / identity_count_;
    }
    expression_ = r.appearance - identity_;
  } else {
    expression_ = r.appearance;
  }
  frames_without_face_ = 0;
  transfer_.synthesise(expression_, synth_shape_, synth_texture_);
  timings_.transfer_ms = ms_since(t1);
  const Shape& head = mode_ == SwapMode::FaceSwap ? r.landmarks : scaled_shape_;
  compositor_.draw(synth_shape_, synth_texture_, head, weights_, frame, layout);
  timings_.composite = compositor_.timings();
  return r;
}

}  // namespace aam
