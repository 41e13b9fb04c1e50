#include "aam/compositor.h"
#include "aam/timing.h"
#include "aam/warp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <Eigen/Geometry>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

namespace {

// Colours are paired at a coarse scale (Compositor::set_options,
// estimate_colour): two different faces agree on where skin, brows and lips
// are, not on their fine detail. Under the face, the mean over a box of this
// half-width (a share of the texture frame's width, placed in the frame); on
// the face's own side over a box √3 times as wide, which has the spread
// (variance) of the Gaussian of σ = kPairingBox that side was blurred by
// before. With the same box on both sides the eyes followed the source less
// (dlib's eye correlation 0.51 -> 0.44, bench_expression, generic source).
constexpr double kPairingBox = 0.03, kFacePairingBox = 1.7320508 * kPairingBox;

// The mouth in the texture frame (CV_8U, 255 inside), from its outer lip
// contour grown by a tenth of its width: its dark interior is what dlib reads
// the opening by, and it keeps the colour map as it is
// (map_colours_keeping_dark_hues). Empty where the scheme marks no mouth.
cv::Mat mouth_mask(const TextureFrame& tf, const LandmarkScheme& scheme) {
  cv::Mat mouth = cv::Mat::zeros(tf.height(), tf.width(), CV_8U);
  if (scheme.mouth_outline.size() < 3) return mouth;
  std::vector<cv::Point> lips;
  for (int i : scheme.mouth_outline) lips.emplace_back(cvRound(tf.vertices()(i, 0)), cvRound(tf.vertices()(i, 1)));
  cv::fillPoly(mouth, std::vector<std::vector<cv::Point>>{lips}, cv::Scalar(255));
  const int grow = std::max(1, cvRound(0.1 * cv::boundingRect(lips).width));
  cv::dilate(mouth, mouth, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * grow + 1, 2 * grow + 1)));
  return mouth;
}

}  // namespace

Compositor::Compositor(std::shared_ptr<const Model> target, const CompositorOptions& options)
    : target_(std::move(target)) {
  if (!target_) throw std::invalid_argument("compositing needs a target model");
  reference_shape_ = shape_from_flat(target_->shape.mean);
  mouth_ = mouth_mask(*target_->texture_frame, *target_->scheme);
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
  // The colour pairs' boxes on the face's side (kFacePairingBox): in the
  // texture frame the grid of each is the same every frame, so the offsets
  // into the frame image of its pixels that are the texture's are kept.
  const cv::Mat region = tf.region_mask();
  const int box = std::max(1, static_cast<int>(std::lround(kFacePairingBox * tf.width())));
  const int box_step = std::max(1, box / 2);
  synth_taps_.clear();
  synth_tap_start_.assign(1, 0);
  for (int k : colour_pixels_) {
    const auto& p = tf.pixels()[static_cast<size_t>(k)];
    for (int y = std::max(0, p.y - box); y <= std::min(tf.height() - 1, p.y + box); y += box_step)
      for (int x = std::max(0, p.x - box); x <= std::min(tf.width() - 1, p.x + box); x += box_step)
        if (region.at<uint8_t>(y, x)) synth_taps_.push_back(4 * (y * tf.width() + x));
    synth_tap_start_.push_back(static_cast<int>(synth_taps_.size()));
  }
  synth_rgb_.resize(static_cast<Eigen::Index>(colour_pixels_.size()), 3);
  under_rgb_.resize(static_cast<Eigen::Index>(colour_pixels_.size()), 3);
  // The band where a texture's edge may hold what was behind the face: a
  // tenth of the face's width inside the mask's edge (the jaw's blue
  // backdrop in franck-ibug68 reaches about 0.07 in).
  cv::Mat visible = mask_ > 0.0f, from_edge;
  cv::distanceTransform(visible, from_edge, cv::DIST_L2, 3);
  const double face_width = tf.vertices().col(0).maxCoeff() - tf.vertices().col(0).minCoeff();
  edge_band_.clear();
  for (const auto& p : tf.pixels())
    if (visible.at<uchar>(p.y, p.x) && from_edge.at<float>(p.y, p.x) < 0.1 * face_width) edge_band_.emplace_back(p.x, p.y);
  // Its part below the eyes, beside the jaw, where the backdrop is: above,
  // the band holds the brows and the corners of the eyes, whose whites are
  // as pale as a mix with the backdrop.
  double below_eyes = tf.vertices().col(1).minCoeff();
  for (const char* eye : {"left_eye", "right_eye"})
    if (const LandmarkGroup* group = target_->scheme->group(eye))
      for (int i : group->points) below_eyes = std::max(below_eyes, tf.vertices()(i, 1));
  cheek_band_.clear();
  for (const cv::Point& p : edge_band_)
    if (p.y > below_eyes) cheek_band_.push_back(p);
  // Triangles whose middle the mask shows at least half: a fold of one of
  // the slivers at the outline's corners (between a brow's end and the jaw)
  // is drawn at alpha 0, and they fold in most frames.
  visible_triangles_.clear();
  for (size_t k = 0; k < tf.triangles().size(); ++k) {
    const Triangle& t = tf.triangles()[k];
    const Eigen::Vector2d middle = (tf.vertices().row(t[0]) + tf.vertices().row(t[1]) + tf.vertices().row(t[2])) / 3.0;
    const int x = std::clamp(static_cast<int>(std::lround(middle.x())), 0, mask_.cols - 1);
    const int y = std::clamp(static_cast<int>(std::lround(middle.y())), 0, mask_.rows - 1);
    if (mask_.at<float>(y, x) >= 0.5f) visible_triangles_.push_back(static_cast<int>(k));
  }
}

namespace {

// The grey axis (1, 1, 1)/√3 and a colour's part across it (its chroma).
Eigen::Vector3d chroma(const Eigen::Vector3d& rgb) { return rgb - Eigen::Vector3d::Constant(rgb.mean()); }

// A colour's colourfulness: its chroma over its brightness. A shadow on skin
// keeps it; a mix of skin and a grey or blue backdrop loses it.
double colourfulness(const Eigen::Vector3d& rgb) { return chroma(rgb).norm() / rgb.mean(); }

// The cosine of 45°: a chroma within 45° of the skin's has the hue of some
// skin of the face (cheeks are redder or yellower than the forehead).
constexpr double kSkinHueCosine = 0.70710678;

// The cosine of the angle between two chromas (1 where either is grey).
double hue_cosine(const Eigen::Vector3d& c, const Eigen::Vector3d& skin_chroma) {
  const double norms = c.norm() * skin_chroma.norm();
  return norms > 1e-18 ? c.dot(skin_chroma) / norms : 1.0;
}

// A saturation gain `gain` about the colour `about`: the part of every colour
// across the grey axis scaled, the part along it kept.
ColourMap saturation_about(double gain, const Eigen::Vector3d& about) {
  const Eigen::Matrix3d grey = Eigen::Matrix3d::Constant(1.0 / 3.0);
  ColourMap m;
  m.linear = grey + gain * (Eigen::Matrix3d::Identity() - grey);
  m.translation = about - m.linear * about;
  return m;
}

ColourMap then(const ColourMap& second, const ColourMap& first) {
  ColourMap m;
  m.linear = second.linear * first.linear;
  m.translation = second.linear * first.translation + second.translation;
  return m;
}

}  // namespace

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
  // The shift is bounded where it matters, at the face's mean colour: its
  // brightening or darkening and its tint each within their own bound.
  const Eigen::Vector3d moved = mean_to - mean;
  const double brighter = std::clamp(moved.mean(), -bounds.max_brightness_shift, bounds.max_brightness_shift);
  // (The tint is shortened as a whole, so that it stays a tint of the same hue.)
  Eigen::Vector3d tint = chroma(moved);
  const double largest = tint.cwiseAbs().maxCoeff();
  if (largest > bounds.max_tint_shift) tint *= bounds.max_tint_shift / largest;
  b.translation = mean + Eigen::Vector3d::Constant(brighter) + tint - b.linear() * mean;
  return b;
}

namespace {

// How far a set of colours lies across the grey axis, as mean squares,
// without temporaries (it runs on every swapped frame): `from_grey` is each
// colour's own distance from the grey axis; `from_mean` how far the colours
// stray from their mean colour across it. (The second is not taken as the
// first less the mean's distance: for one shared tint that difference is
// all rounding.)
struct ChromaSpread {
  double from_grey = 0;
  double from_mean = 0;
};

ChromaSpread chroma_spread(const ColourPairs& c) {
  ChromaSpread s;
  const Eigen::Index n = c.rows();
  if (n == 0) return s;
  const Eigen::Vector3d mean_chroma = chroma(c.colwise().mean().transpose());
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d own = chroma(c.row(i).transpose());
    s.from_grey += own.squaredNorm();
    s.from_mean += (own - mean_chroma).squaredNorm();
  }
  s.from_grey /= n;
  s.from_mean /= n;
  return s;
}

double spread_ratio(double face, double under) { return face > 1e-10 ? std::sqrt(under / face) : 1.0; }

}  // namespace

double saturation_ratio(const ColourPairs& face, const ColourPairs& under) {
  return spread_ratio(chroma_spread(face).from_grey, chroma_spread(under).from_grey);
}

double chroma_variation_ratio(const ColourPairs& face, const ColourPairs& under) {
  return spread_ratio(chroma_spread(face).from_mean, chroma_spread(under).from_mean);
}

ColourMap matched_colour(const ColourPairs& face, const ColourPairs& under, const ColourBounds& bounds,
                         ColourMatch how) {
  ColourPairs scratch;
  return matched_colour(face, under, bounds, how, scratch);
}

ColourMap matched_colour(const ColourPairs& face, const ColourPairs& under, const ColourBounds& bounds,
                         ColourMatch how, ColourPairs& mapped) {
  if (face.rows() != under.rows() || face.rows() == 0 || !face.allFinite() || !under.allFinite()) return ColourMap();
  const Eigen::Vector3d face_mean = face.colwise().mean().transpose();
  const Eigen::Vector3d under_mean = under.colwise().mean().transpose();
  if (how == ColourMatch::Cautious) {
    // Brightness and contrast along the grey axis, saturation across it.
    const Eigen::VectorXd face_grey = face.rowwise().mean(), under_grey = under.rowwise().mean();
    const double face_sd = std::sqrt((face_grey.array() - face_grey.mean()).square().mean());
    const double under_sd = std::sqrt((under_grey.array() - under_grey.mean()).square().mean());
    const double contrast = face_sd > 1e-6 ? std::clamp(under_sd / face_sd, bounds.min_scale, bounds.max_scale) : 1.0;
    const double brighter = std::clamp(under_mean.mean() - contrast * face_mean.mean(), -1.0, 1.0);
    const double saturation = std::clamp(saturation_ratio(face, under), 0.0, 1.0);
    const Eigen::Matrix3d grey = Eigen::Matrix3d::Constant(1.0 / 3.0);
    ColourMap m;
    m.linear = contrast * grey + saturation * (Eigen::Matrix3d::Identity() - grey);
    m.translation = Eigen::Vector3d::Constant(brighter);
    // Brightness bounded where it matters, at the face's mean colour.
    const double moved = (m.apply(face_mean) - face_mean).mean();
    m.translation.array() -= moved - std::clamp(moved, -bounds.max_brightness_shift, bounds.max_brightness_shift);
    return m;
  }
  ColourTransform similarity;
  try {
    // Symmetric scale: the two faces' colours correspond only loosely, and
    // the least-squares scale would flatten the pasted face's contrast.
    similarity = umeyama<3>(face, under, Eigen::VectorXd(), ScaleEstimate::Symmetric);
  } catch (const DegenerateAlignment&) {
    // A flat face has no colour axes to turn: match the means only.
    similarity = ColourTransform();
    similarity.translation = under_mean - face_mean;
  }
  similarity = bounded_colour(similarity, face_mean, bounds);
  // A similarity keeps the face's colourfulness: the saturation of what lies
  // under it is matched after, about where the face's mean colour went. The
  // tint of that mean is the bounded shift's; what the gain scales is how
  // far colours stray from it, so that is what is compared (a toned
  // greyscale photo has a tint but no variation, and gets a face of one hue).
  similarity.apply(face, mapped);
  const double saturation = std::clamp(chroma_variation_ratio(mapped, under), 0.0, bounds.max_saturation);
  return then(saturation_about(saturation, similarity.apply(face_mean)), ColourMap(similarity));
}

Eigen::Index keep_skin_pairs(ColourPairs& face, ColourPairs& under, const Eigen::Vector3d& face_skin) {
  const Eigen::Index n = under.rows();
  if (n == 0 || face.rows() != n) return n;
  // The median colour under the face, channel by channel: its skin, whatever
  // lies under its edges. (Of about a hundred of the pairs, evenly spread:
  // it runs on every swapped frame.)
  const Eigen::Index step = std::max<Eigen::Index>(1, n / 100), taken = (n + step - 1) / step;
  thread_local std::vector<double> channel;
  channel.resize(static_cast<size_t>(taken));
  Eigen::Vector3d skin;
  for (int k = 0; k < 3; ++k) {
    for (Eigen::Index i = 0; i < taken; ++i) channel[static_cast<size_t>(i)] = under(i * step, k);
    std::nth_element(channel.begin(), channel.begin() + taken / 2, channel.end());
    skin[k] = channel[static_cast<size_t>(taken / 2)];
  }
  const Eigen::Vector3d skin_chroma = chroma(skin);
  if (!(skin_chroma.norm() > 0.02) || !(skin.mean() > 0.05)) return n;
  // A median of a hue no skin of the face's has is the backdrop.
  if (hue_cosine(chroma(face_skin), skin_chroma) < kSkinHueCosine) return n;
  // Skin-like: of the skin's hue and at least 0.3 of its colourfulness.
  constexpr double kPaleKept = 0.3;
  const double skin_colourfulness = colourfulness(skin);
  Eigen::Index kept = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d rgb = under.row(i).transpose();
    if (!(rgb.mean() > 1e-6) || colourfulness(rgb) < kPaleKept * skin_colourfulness) continue;
    if (hue_cosine(chroma(rgb), skin_chroma) < kSkinHueCosine) continue;
    if (kept != i) {
      face.row(kept).swap(face.row(i));
      under.row(kept).swap(under.row(i));
    }
    ++kept;
  }
  // Where most of what lies under the face is not like its middle, which is
  // the face is not known: every pair is kept.
  return 2 * kept >= n ? kept : n;
}

void fade_foreign_tints(cv::Mat& frame_image, const std::vector<cv::Point>& band, const Eigen::Vector3d& skin) {
  if (frame_image.type() != CV_32FC4) throw std::invalid_argument("frame image must be CV_32FC4");
  const Eigen::Vector3d skin_chroma = chroma(skin);
  const double skin_norm = skin_chroma.norm();
  // Too grey a skin says nothing about which tints are foreign to it.
  if (!(skin_norm > 0.02)) return;
  // A pixel is kept while its hue is the skin's, or while it is nearly grey
  // (the white of an eye, a shadow, grey hair: up to 0.15 of the skin's
  // chroma), and fades out as it turns to 90° or grows to 0.35 of the skin's
  // chroma. A mix of skin and blue backdrop is purple, at about 90°.
  constexpr double kGreyKept = 0.15, kGreyGone = 0.35;
  for (const cv::Point& p : band) {
    float* px = frame_image.ptr<float>(p.y) + 4 * p.x;
    const Eigen::Vector3d c = chroma(Eigen::Vector3d(px[0], px[1], px[2]));
    const double relative = c.norm() / skin_norm;
    if (relative <= kGreyKept) continue;
    const double cosine = hue_cosine(c, skin_chroma);
    if (cosine >= kSkinHueCosine) continue;
    const double by_hue = std::clamp(cosine / kSkinHueCosine, 0.0, 1.0);
    const double by_greyness = std::clamp((kGreyGone - relative) / (kGreyGone - kGreyKept), 0.0, 1.0);
    px[3] *= static_cast<float>(std::max(by_hue, by_greyness));
  }
}

void recolour_backdrop_mix(cv::Mat& frame_image, const std::vector<cv::Point>& band, const Eigen::Vector3d& skin) {
  if (frame_image.type() != CV_32FC4) throw std::invalid_argument("frame image must be CV_32FC4");
  const Eigen::Vector3d skin_chroma = chroma(skin);
  const double skin_grey = skin.mean(), skin_norm = skin_chroma.norm();
  if (!(skin_norm > 0.02) || !(skin_grey > 0.05)) return;
  const double skin_colourfulness = colourfulness(skin);
  // Fully recoloured at 0.3 of the skin's colourfulness or less, or at a hue
  // 90° from the skin's; untouched from 0.6 of it, or of the skin's hue. Only
  // colours at least 0.8 of the skin's brightness are recoloured fully, none
  // under 0.6 of it: darker ones are stubble and shadow, features of the face.
  constexpr double kPaleFull = 0.3, kPaleNone = 0.6;
  for (const cv::Point& p : band) {
    float* px = frame_image.ptr<float>(p.y) + 4 * p.x;
    const Eigen::Vector3d rgb(px[0], px[1], px[2]);
    const double grey = rgb.mean();
    const double by_brightness = std::clamp((grey / skin_grey - 0.6) / 0.2, 0.0, 1.0);
    if (by_brightness <= 0) continue;
    const Eigen::Vector3d c = chroma(rgb);
    // Skin itself, most of the band, without roots: colourful enough and of
    // the skin's hue (a cosine of at least kSkinHueCosine, squared).
    const double squared = c.squaredNorm(), along = c.dot(skin_chroma);
    const double colourful = kPaleNone * grey * skin_colourfulness;
    if (squared >= colourful * colourful && along >= 0 &&
        along * along >= kSkinHueCosine * kSkinHueCosine * squared * skin_norm * skin_norm)
      continue;
    const double paleness =
        std::clamp((kPaleNone - std::sqrt(squared) / grey / skin_colourfulness) / (kPaleNone - kPaleFull), 0.0, 1.0);
    const double off_hue = std::clamp(1.0 - hue_cosine(c, skin_chroma) / kSkinHueCosine, 0.0, 1.0);
    const double share = by_brightness * std::max(paleness, off_hue);
    if (share <= 0) continue;
    // The skin's chroma at this pixel's brightness; the brightness is kept.
    const Eigen::Vector3d recoloured = Eigen::Vector3d::Constant(grey) + (grey / skin_grey) * skin_chroma;
    const Eigen::Vector3d mixed = rgb + share * (recoloured - rgb);
    px[0] = static_cast<float>(mixed[0]), px[1] = static_cast<float>(mixed[1]), px[2] = static_cast<float>(mixed[2]);
  }
}

#if defined(__SSE2__)
namespace {

// map_colours_keeping_dark_hues's pixel loop four pixels at a time, each lane
// with the one-pixel loop's operations in its order (Eigen sums a
// three-vector's terms as a0 + (a1 + a2)), so that both give the same bits;
// both branches are worked out for all four and chosen lane by lane, since
// about half the pixels of a face take each, in no order a branch predictor
// learns.
class DarkHueMap4 {
 public:
  DarkHueMap4(const Eigen::Matrix3f& linear, const Eigen::Vector3f& shift, const Eigen::Vector3f& luma,
              const Eigen::Vector3f& gain, const Eigen::Matrix3f& pale_chroma, float from, float span,
              float skin_saturation, bool by_darkness, bool by_paleness)
      : from_(_mm_set1_ps(from)), span_(_mm_set1_ps(span)), saturation_(_mm_set1_ps(skin_saturation)),
        by_darkness_(by_darkness), by_paleness_(by_paleness) {
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) {
        linear_[r][k] = _mm_set1_ps(linear(r, k));
        pale_[r][k] = _mm_set1_ps(pale_chroma(r, k));
      }
      shift_[r] = _mm_set1_ps(shift[r]);
      luma_[r] = _mm_set1_ps(luma[r]);
      gain_[r] = _mm_set1_ps(gain[r]);
    }
  }

  // The four pixels at px (r, g, b, a each); kept, where not null, their
  // bytes of the kept region.
  void map(float* px, const uint8_t* kept) const {
    __m128 c0 = _mm_loadu_ps(px), c1 = _mm_loadu_ps(px + 4), c2 = _mm_loadu_ps(px + 8), alpha = _mm_loadu_ps(px + 12);
    _MM_TRANSPOSE4_PS(c0, c1, c2, alpha);
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    __m128 v[3];
    for (int r = 0; r < 3; ++r) v[r] = _mm_add_ps(sum3(linear_[r], c0, c1, c2), shift_[r]);
    // The lanes that take the map as it is (the kept region).
    __m128 open = _mm_castsi128_ps(_mm_set1_epi32(-1));
    if (kept) {
      const __m128i bytes = _mm_setr_epi32(kept[0], kept[1], kept[2], kept[3]);
      open = _mm_castsi128_ps(_mm_cmpeq_epi32(bytes, _mm_setzero_si128()));
    }
    const __m128 mean = _mm_div_ps(_mm_add_ps(c0, _mm_add_ps(c1, c2)), _mm_set1_ps(3.0f));
    if (by_darkness_) {
      const __m128 w = clamp01(_mm_div_ps(_mm_sub_ps(from_, mean), span_));
      const __m128 dark = _mm_and_ps(open, _mm_cmpgt_ps(w, zero));
      if (_mm_movemask_ps(dark) != 0) {
        const __m128 hue[3] = {_mm_mul_ps(gain_[0], c0), _mm_mul_ps(gain_[1], c1), _mm_mul_ps(gain_[2], c2)};
        const __m128 bright = _mm_max_ps(sum3(luma_, v[0], v[1], v[2]), zero);
        const __m128 had = sum3(luma_, hue[0], hue[1], hue[2]);
        const __m128 scaled = _mm_cmpgt_ps(had, _mm_set1_ps(1e-4f)), by = _mm_div_ps(bright, had);
        for (int r = 0; r < 3; ++r) {
          const __m128 h = select(scaled, _mm_mul_ps(hue[r], by), bright);
          v[r] = select(dark, _mm_add_ps(v[r], _mm_mul_ps(w, _mm_sub_ps(h, v[r]))), v[r]);
        }
      }
    }
    if (by_paleness_) {
      const __m128 skin_like = _mm_mul_ps(mean, saturation_);
      const __m128 d0 = _mm_sub_ps(c0, mean), d1 = _mm_sub_ps(c1, mean), d2 = _mm_sub_ps(c2, mean);
      const __m128 chroma_squared =
          _mm_add_ps(_mm_mul_ps(d0, d0), _mm_add_ps(_mm_mul_ps(d1, d1), _mm_mul_ps(d2, d2)));
      const __m128 less = _mm_and_ps(_mm_cmpgt_ps(mean, _mm_set1_ps(1e-4f)),
                                     _mm_cmplt_ps(chroma_squared, _mm_mul_ps(skin_like, skin_like)));
      const __m128 w = _mm_and_ps(
          less, clamp01(_mm_mul_ps(_mm_set1_ps(2.0f),
                                   _mm_sub_ps(one, _mm_div_ps(_mm_sqrt_ps(chroma_squared), skin_like)))));
      const __m128 pale = _mm_and_ps(open, _mm_cmpgt_ps(w, zero));
      if (_mm_movemask_ps(pale) != 0) {
        const __m128 across[3] = {sum3(pale_[0], c0, c1, c2), sum3(pale_[1], c0, c1, c2), sum3(pale_[2], c0, c1, c2)};
        const __m128 bright = _mm_max_ps(sum3(luma_, v[0], v[1], v[2]), zero);
        const __m128 lift = _mm_sub_ps(bright, sum3(luma_, across[0], across[1], across[2]));
        for (int r = 0; r < 3; ++r) {
          const __m128 p = _mm_add_ps(across[r], lift);
          v[r] = select(pale, _mm_add_ps(v[r], _mm_mul_ps(w, _mm_sub_ps(p, v[r]))), v[r]);
        }
      }
    }
    _MM_TRANSPOSE4_PS(v[0], v[1], v[2], alpha);
    _mm_storeu_ps(px, v[0]);
    _mm_storeu_ps(px + 4, v[1]);
    _mm_storeu_ps(px + 8, v[2]);
    _mm_storeu_ps(px + 12, alpha);
  }

 private:
  // k0·a + (k1·b + k2·c), Eigen's order for a row times a three-vector.
  static __m128 sum3(const __m128 (&k)[3], __m128 a, __m128 b, __m128 c) {
    return _mm_add_ps(_mm_mul_ps(k[0], a), _mm_add_ps(_mm_mul_ps(k[1], b), _mm_mul_ps(k[2], c)));
  }
  // std::clamp(x, 0, 1) for x that is not NaN.
  static __m128 clamp01(__m128 x) { return _mm_min_ps(_mm_max_ps(x, _mm_setzero_ps()), _mm_set1_ps(1.0f)); }
  static __m128 select(__m128 mask, __m128 yes, __m128 no) {
    return _mm_or_ps(_mm_and_ps(mask, yes), _mm_andnot_ps(mask, no));
  }

  __m128 linear_[3][3], pale_[3][3], shift_[3], luma_[3], gain_[3];
  __m128 from_, span_, saturation_;
  bool by_darkness_, by_paleness_;
};

}  // namespace
#endif

void map_colours_keeping_dark_hues(cv::Mat& frame_image, const ColourMap& colour, const Eigen::Vector3d& skin,
                                   const cv::Mat& keep, const std::vector<RowSpan>& rows) {
  if (frame_image.type() != CV_32FC4) throw std::invalid_argument("frame image must be CV_32FC4");
  if (!keep.empty() && (keep.type() != CV_8U || keep.size() != frame_image.size()))
    throw std::invalid_argument("the kept region must be a CV_8U image of the frame image's size");
  // All checked before any is mapped, so that a bad span leaves the image as it was.
  for (const RowSpan& r : rows)
    if (r.y < 0 || r.y >= frame_image.rows || r.x0 < 0 || r.x1 >= frame_image.cols)
      throw std::invalid_argument("a row span lies outside the frame image");
  // Where the skin goes, channel by channel: the gains that take a dark
  // feature with it, keeping its own hue. (The map's shift, the same for
  // every colour, takes a dark grey below black in one channel before the
  // others, and it turns green or blue: results.md, "Dark features and their
  // hue".)
  const Eigen::Vector3d skin_to = colour.apply(skin);
  Eigen::Vector3f gain;
  for (int k = 0; k < 3; ++k)
    gain[k] = skin[k] > 0.02 ? static_cast<float>(std::clamp(skin_to[k] / skin[k], 0.0, 4.0)) : 1.0f;
  const float skin_grey = static_cast<float>(skin.mean());
  // Colours from 0.8 of the skin's brightness down to 0.4 of it go over from
  // the map's hue to the gains'.
  const float from = 0.8f * skin_grey, span = 0.4f * skin_grey;
  const bool by_darkness = skin_grey > 0.05f;
  // Where the skin's chroma goes, as a turn about the grey axis and a gain:
  // the map that takes paler colours with it, so that grey stays grey. (A
  // map that makes the skin paler by its shift keeps how far other colours
  // lie from the skin, and takes those paler than it past grey, to the
  // opposite hue: a target's greyish jaw turns grey-green on pale skin.)
  const Eigen::Vector3d skin_chroma = chroma(skin), skin_to_chroma = chroma(skin_to);
  const bool by_paleness = skin_chroma.norm() > 0.02 && skin_grey > 0.05f;
  Eigen::Matrix3f pale_chroma = Eigen::Matrix3f::Zero();
  float skin_saturation = 1.0f;
  if (by_paleness) {
    const Eigen::Matrix3d across_grey = Eigen::Matrix3d::Identity() - Eigen::Matrix3d::Constant(1.0 / 3.0);
    const double gain_across = std::min(skin_to_chroma.norm() / skin_chroma.norm(), 4.0);
    const Eigen::Matrix3d turn = skin_to_chroma.norm() > 1e-6
                                     ? Eigen::Quaterniond::FromTwoVectors(skin_chroma, skin_to_chroma).toRotationMatrix()
                                     : Eigen::Matrix3d::Identity();
    pale_chroma = (gain_across * turn * across_grey).cast<float>();
    skin_saturation = static_cast<float>(colourfulness(skin));
  }
  const Eigen::Matrix3f linear = colour.linear.cast<float>();
  const Eigen::Vector3f shift = colour.translation.cast<float>();
  const Eigen::Vector3f luma(0.299f, 0.587f, 0.114f);  // BT.601, r g b
#if defined(__SSE2__)
  const DarkHueMap4 four(linear, shift, luma, gain, pale_chroma, from, span, skin_saturation, by_darkness, by_paleness);
#endif
  const bool whole = rows.empty();
  for (size_t row = 0; row < (whole ? static_cast<size_t>(frame_image.rows) : rows.size()); ++row) {
    const RowSpan pixels = whole ? RowSpan{static_cast<int>(row), 0, frame_image.cols - 1} : rows[row];
    float* px = frame_image.ptr<float>(pixels.y) + 4 * pixels.x0;
    const uint8_t* kept = keep.empty() ? nullptr : keep.ptr<uint8_t>(pixels.y);
    int x = pixels.x0;
#if defined(__SSE2__)
    for (; x + 3 <= pixels.x1; x += 4, px += 16) four.map(px, kept ? kept + x : nullptr);
#endif
    for (; x <= pixels.x1; ++x, px += 4) {
      const Eigen::Vector3f c(px[0], px[1], px[2]);
      Eigen::Vector3f v = linear * c + shift;
      if (by_darkness && !(kept && kept[x])) {
        const float w = std::clamp((from - c.mean()) / span, 0.0f, 1.0f);
        if (w > 0.0f) {
          // The gains' hue at the map's luma: the map's contrast, which keeps
          // brows and lashes as dark as the map makes them, stays, and so
          // does the grey picture a landmark finder reads.
          Eigen::Vector3f hue = gain.cwiseProduct(c);
          const float bright = std::max(0.0f, luma.dot(v)), had = luma.dot(hue);
          hue = had > 1e-4f ? Eigen::Vector3f(hue * (bright / had)) : Eigen::Vector3f::Constant(bright);
          v += w * (hue - v);
        }
      }
      if (by_paleness && !(kept && kept[x])) {
        // Colourfulness (chroma over brightness) against the skin's: from
        // the skin's down to half of it, colours go over to the turn and
        // gain about grey, at the luma the map gives them. At the skin
        // itself the two maps agree.
        const float grey = c.mean();
        const float skin_like = grey * skin_saturation;  // the chroma of skin this bright
        const float chroma_squared = (c - Eigen::Vector3f::Constant(grey)).squaredNorm();
        // (No root for what is as colourful as the skin or more, most of a
        // face; black, outside the face, the dark hues' gains made grey.)
        const float w = !(grey > 1e-4f) || chroma_squared >= skin_like * skin_like
                            ? 0.0f
                            : std::clamp(2.0f * (1.0f - std::sqrt(chroma_squared) / skin_like), 0.0f, 1.0f);
        if (w > 0.0f) {
          const Eigen::Vector3f across = pale_chroma * c;
          const float bright = std::max(0.0f, luma.dot(v));
          const Eigen::Vector3f pale = across + Eigen::Vector3f::Constant(bright - luma.dot(across));
          v += w * (pale - v);
        }
      }
      px[0] = v[0], px[1] = v[1], px[2] = v[2];
    }
  }
}

double unfolded_share(const Shape& shape, const Shape& reference, const std::vector<Triangle>& triangles,
                      const std::vector<int>& which, double min_area) {
  // (A shape that cannot be drawn at all is refused where it is placed.)
  if (shape.rows() != reference.rows() || !shape.allFinite()) return 1.0;
  double share = 1.0;
  for (int k : which) {
    const Triangle& t = triangles[static_cast<size_t>(k)];
    // Twice the signed area along the way, a(τ) = c0 + c1 τ + c2 τ², from
    // each corner's start r and move d.
    const Eigen::Vector2d r0 = reference.row(t[0]), r1 = reference.row(t[1]), r2 = reference.row(t[2]);
    const Eigen::Vector2d e1 = r1 - r0, e2 = r2 - r0;
    const Eigen::Vector2d d1 = (shape.row(t[1]) - shape.row(t[0])).transpose() - e1;
    const Eigen::Vector2d d2 = (shape.row(t[2]) - shape.row(t[0])).transpose() - e2;
    const auto cross = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); };
    const double c0 = cross(e1, e2);
    if (std::abs(c0) < 1e-12) continue;  // no area to lose
    const double sign = c0 > 0 ? 1.0 : -1.0;
    // Where a(τ) falls to min_area of its start: the smallest root in (0, 1]
    // of c2 τ² + c1 τ + (1 − min_area) c0, oriented so that the start is > 0.
    const double a = sign * cross(d1, d2), b = sign * (cross(e1, d2) + cross(d1, e2));
    const double c = (1.0 - min_area) * std::abs(c0);
    double root = 2.0;
    if (std::abs(a) < 1e-15) {
      if (b < 0) root = -c / b;
    } else {
      const double disc = b * b - 4 * a * c;
      if (disc < 0) continue;
      const double q = std::sqrt(disc);
      const double ra = (-b - q) / (2 * a), rb = (-b + q) / (2 * a);
      for (double x : {ra, rb})
        if (x > 0 && x < root) root = x;
    }
    if (root <= 1.0) share = std::min(share, root);
  }
  return share;
}

void Compositor::reset() { own_state_.reset(); }

ColourMap Compositor::estimate_colour(const ImageView& frame, const Similarity2& placement, ColourMatch how) {
  const TextureFrame& tf = *target_->texture_frame;
  // The box under the face's half-width in the frame (kPairingBox).
  const int r = std::max(0, static_cast<int>(std::lround(kPairingBox * tf.width() * placement.scale / tf.scale())));
  const int step = std::max(1, r / 2);
  const float* const image = frame_image_.ptr<float>(0);
  for (size_t s = 0; s < colour_pixels_.size(); ++s) {
    const auto& p = tf.pixels()[colour_pixels_[s]];
    const Eigen::Index row = static_cast<Eigen::Index>(s);
    double synth[3] = {0, 0, 0};
    const int first = synth_tap_start_[s], taps = synth_tap_start_[s + 1] - first;
    for (int t = first; t < first + taps; ++t) {
      const float* px = image + synth_taps_[static_cast<size_t>(t)];
      synth[0] += px[0], synth[1] += px[1], synth[2] += px[2];
    }
    for (int k = 0; k < 3; ++k) synth_rgb_(row, k) = taps ? synth[k] / taps : frame_image_.ptr<float>(p.y)[4 * p.x + k];
    const Eigen::Vector2d at = tf.position_at(p, placed_);
    const int xc = static_cast<int>(std::lround(at.x())), yc = static_cast<int>(std::lround(at.y()));
    float rgb[3];
    const cv::Rect around(cv::Point(xc - r, yc - r), cv::Point(xc + r + 1, yc + r + 1));
    const bool seen = mean_rgb_on_grid(frame, around, step, rgb);
    for (int k = 0; k < 3; ++k) under_rgb_(row, k) = seen ? rgb[k] / 255.0 : synth_rgb_(row, k);
  }
  // (skin_, the face's median colour, was taken from this frame image.)
  const Eigen::Index kept = keep_skin_pairs(synth_rgb_, under_rgb_, skin_);
  if (kept == synth_rgb_.rows()) return matched_colour(synth_rgb_, under_rgb_, options_.colour_bounds, how, mapped_rgb_);
  kept_synth_rgb_ = synth_rgb_.topRows(kept);
  kept_under_rgb_ = under_rgb_.topRows(kept);
  return matched_colour(kept_synth_rgb_, kept_under_rgb_, options_.colour_bounds, how, mapped_rgb_);
}

Eigen::Vector3d Compositor::skin_colour(const TextureFrame& tf) {
  // The median of the inside samples, channel by channel: the face's skin,
  // whatever its brows, lips and eyes are.
  const size_t n = colour_pixels_.size();
  if (n == 0) return Eigen::Vector3d::Zero();
  skin_samples_.resize(3 * n);
  for (size_t s = 0; s < n; ++s) {
    const auto& p = tf.pixels()[colour_pixels_[s]];
    const float* px = frame_image_.ptr<float>(p.y) + 4 * p.x;
    for (int k = 0; k < 3; ++k) skin_samples_[k * n + s] = px[k];
  }
  for (int k = 0; k < 3; ++k) {
    const auto begin = skin_samples_.begin() + k * n, end = begin + n, mid = begin + n / 2;
    std::nth_element(begin, mid, end);
    skin_[k] = *mid;
  }
  return skin_;
}

void Compositor::mean_outline_on(const Shape& head, const Eigen::VectorXd& weights,
                                 std::vector<cv::Point2f>& outline) const {
  outline.clear();
  Similarity2 placement;
  try {
    placement = place_face(reference_shape_, head, weights);
  } catch (const DegenerateAlignment&) {
    return;
  }
  for (int i : target_->scheme->outline) {
    const Eigen::Vector2d p = placement.apply(Eigen::Vector2d(reference_shape_.row(i).transpose()));
    if (!p.allFinite()) {
      outline.clear();
      return;
    }
    outline.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
}

bool Compositor::place(const Shape& shape, const Shape& head, const Eigen::VectorXd& weights, CompositeState& state) {
  const TextureFrame& tf = *target_->texture_frame;
  // A transferred expression the target's mesh cannot take without folding
  // (a mouth opened or brows drawn together past it) is drawn as far as it
  // can go, towards the target's mean shape.
  expression_share_ = unfolded_share(shape, reference_shape_, tf.triangles(), visible_triangles_);
  const Shape* drawn_shape = &shape;
  if (expression_share_ < 1.0) {
    unfolded_ = reference_shape_ + expression_share_ * (shape - reference_shape_);
    drawn_shape = &unfolded_;
  }
  Similarity2 fresh;
  try {
    fresh = place_face(*drawn_shape, head, weights);
  } catch (const DegenerateAlignment&) {
    return false;
  }
  if (state.have_previous && options_.placement_smoothing > 0) {
    const double s = options_.placement_smoothing;
    state.placement = similarity_from_params(s * similarity_params(state.placement) + (1 - s) * similarity_params(fresh));
  } else {
    state.placement = fresh;
  }
  state.placement.apply(*drawn_shape, placed_);
  return placed_.allFinite();
}

void Compositor::colour_frame_image(const Eigen::VectorXf& texture, const ImageView& frame, CompositeState& state,
                                    bool match_colour) {
  const TextureFrame& tf = *target_->texture_frame;
  // The colour map is applied to the texture (a few thousand pixels), not to
  // the pixels it covers in the frame.
  texture_to_frame_image(tf, texture.data(), mask_, frame_image_);
  fade_foreign_tints(frame_image_, edge_band_, skin_colour(tf));
  recolour_backdrop_mix(frame_image_, cheek_band_, skin_);
  extend_frame_image_border(tf, frame_image_);
  if (!options_.colour_transfer) return;
  const bool smooth = state.have_previous;
  if (match_colour) {
    const ColourMap measured = estimate_colour(frame, state.placement, ColourMatch::Full);
    if (!smooth || options_.colour_smoothing <= 0) {
      state.colour = measured;
    } else {
      const double s = options_.colour_smoothing;
      state.colour.linear = s * state.colour.linear + (1 - s) * measured.linear;
      state.colour.translation = s * state.colour.translation + (1 - s) * measured.translation;
    }
  } else if (!smooth) {
    // A face in doubt from its first frame: what lies under it may not be
    // its face, so it takes only the brightness and colourfulness there.
    state.colour = estimate_colour(frame, state.placement, ColourMatch::Cautious);
  }
  map_colours_keeping_dark_hues(frame_image_, state.colour, skin_, mouth_, tf.sampled_rows());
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
  if (!place(shape, head, weights, state)) return {};
  const auto t1 = std::chrono::steady_clock::now();
  colour_frame_image(texture, frame, state, match_colour);
  state.have_previous = true;
  const auto t2 = std::chrono::steady_clock::now();
  const cv::Rect touched = render_frame_image(tf, frame_image_, placed_, frame);
  const auto t3 = std::chrono::steady_clock::now();
  timings_ = {ms_between(t0, t1), ms_between(t1, t2), ms_between(t2, t3)};
  return touched;
}

}  // namespace aam
