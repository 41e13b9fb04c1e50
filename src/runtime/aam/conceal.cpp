#include "aam/conceal.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace aam {
namespace {

// Blocks across the face's width: at 8, eyes, nose and mouth are one or two
// blocks each, too few for a recogniser (docs/results.md), while the head's
// place, size and skin tone still read.
constexpr double kBlocksAcrossFace = 8;

// The oval in which conceal_around hides a swapped face's head, about the
// face region (brows to chin): its centre at the region's middle across and
// this share of its height down, its half-axes these shares of the region's
// width and height (so it reaches three quarters of the region's height
// above the brows, over the crown of a bald head); and the rim over which it
// fades back into the frame, a share of its radius.
constexpr double kOvalCentreDown = 0.225, kOvalAcross = 0.85, kOvalUpDown = 0.975;
constexpr float kRimWidth = 0.15f;
// The kept outline is the landmarks' hull shrunk by this about its centre.
constexpr float kKeptShrink = 0.85f;
// A face box within this share of its size of the frame's edge is taken to
// be cut by it, and the face it shows to be this much larger than the box.
constexpr double kEdgeMargin = 0.05, kCutFaceGrowth = 1.5;

}  // namespace

const char* conceal_name(ConcealMode mode) {
  switch (mode) {
    case ConcealMode::Blur: return "blur";
    case ConcealMode::Pixelate: return "pixelate";
    default: return "none";
  }
}

ConcealMode conceal_mode_of(const std::string& name) {
  if (name == "none") return ConcealMode::None;
  if (name == "blur") return ConcealMode::Blur;
  if (name == "pixelate") return ConcealMode::Pixelate;
  throw std::invalid_argument("conceal must be none, blur or pixelate (got '" + name + "')");
}

cv::Rect conceal_area(const cv::Rect& face, cv::Size frame_size) {
  if (face.width <= 0 || face.height <= 0) return {};
  double x = face.x, y = face.y, w = face.width, h = face.height;
  // A box at the frame's edge is the detector's view of a face that the
  // edge cuts: only its visible part, so the head goes on further than the
  // box says, along the edge as well as past it (seen on held-back HELEN: a
  // man cut off at the right kept his beard bare below the area). Such a
  // face is taken as kCutFaceGrowth times its box, grown past the edge and
  // evenly along it.
  const double margin = std::max(2.0, kEdgeMargin * std::max(w, h));
  const bool cut_left = x <= margin, cut_right = x + w >= frame_size.width - margin;
  const bool cut_top = y <= margin, cut_bottom = y + h >= frame_size.height - margin;
  if (cut_left || cut_right || cut_top || cut_bottom) {
    const double extra_w = (kCutFaceGrowth - 1) * w, extra_h = (kCutFaceGrowth - 1) * h;
    x -= cut_left == cut_right ? 0.5 * extra_w : (cut_left ? extra_w : 0.0);
    y -= cut_top == cut_bottom ? 0.5 * extra_h : (cut_top ? extra_h : 0.0);
    w += extra_w;
    h += extra_h;
  }
  const double x0 = x - 0.25 * w, x1 = x + 1.25 * w;
  const double y0 = y - 0.5 * h, y1 = y + 1.25 * h;
  const cv::Rect grown(cv::Point(static_cast<int>(std::floor(x0)), static_cast<int>(std::floor(y0))),
                       cv::Point(static_cast<int>(std::ceil(x1)), static_cast<int>(std::ceil(y1))));
  return grown & cv::Rect(0, 0, frame_size.width, frame_size.height);
}

cv::Rect Concealer::conceal(ImageView& frame, const cv::Rect& face, ConcealMode mode) {
  if (mode == ConcealMode::None) return {};
  const cv::Rect area = conceal_area(face, frame.size());
  if (area.width < 2 || area.height < 2) return {};
  if (!read_reduced(frame, face, area)) return {};
  hide(face, area.size(), mode);
  write_hidden(frame, area, cv::Mat());
  return area;
}

bool Concealer::read_reduced(const ImageView& frame, const cv::Rect& face, const cv::Rect& area) {
  // Hidden, the area holds nothing finer than an eighth of the face: it is
  // read at a quarter of that (reading and converting every pixel of a
  // close face cost as much as the rest of its concealing together).
  const double block = std::max(2.0, std::max(face.width, face.height) / kBlocksAcrossFace);
  const int factor = std::max(1, std::min(static_cast<int>(block / 4), std::min(area.width, area.height) / 2));
  shrink_to_bgr(frame, area, factor, colour_);
  return !colour_.empty();
}

void Concealer::write_hidden(ImageView& frame, const cv::Rect& area, const cv::Mat& weight) {
  // Only pixels under some weight are written: with weights, the face inside
  // its outline and the area's corners keep their bytes.
  constexpr float kLeastWeight = 0.5f / 255.0f;
  const auto weight_at = [&](const float* w, int x) { return w ? w[x] : 1.0f; };
  if (frame.is_yuv()) {
    // Row by row as a drawn face is (YuvFaceBlend::put_row): straight
    // colours on [0, 1] and their weight, four floats a pixel.
    YuvFaceBlend blend(frame, area);
    span_.resize(4 * static_cast<size_t>(area.width));
    cv::Rect drawn;
    constexpr float kToUnit = 1.0f / 255.0f;
    for (int y = 0; y < area.height; ++y) {
      const float* w = weight.empty() ? nullptr : weight.ptr<float>(y);
      const uint8_t* hidden = big_.ptr<uint8_t>(y);
      float* s = span_.data();
      int first = -1, last = -1;
      for (int x = 0; x < area.width; ++x, hidden += 3, s += 4) {
        const float a = weight_at(w, x);
        s[0] = kToUnit * hidden[2], s[1] = kToUnit * hidden[1], s[2] = kToUnit * hidden[0];
        s[3] = a > kLeastWeight ? a : 0.0f;
        if (!(a > kLeastWeight)) continue;
        if (first < 0) first = x;
        last = x;
      }
      if (first < 0) continue;
      blend.put_row(area.y + y, area.x + first, area.x + last, span_.data() + 4 * first);
      drawn |= cv::Rect(area.x + first, area.y + y, last - first + 1, 1);
    }
    blend.finish(drawn);
    return;
  }
  const PixelLayout& l = frame.layout;
  for (int y = 0; y < area.height; ++y) {
    const float* w = weight.empty() ? nullptr : weight.ptr<float>(y);
    const uint8_t* hidden = big_.ptr<uint8_t>(y);
    uint8_t* px = frame.data + (area.y + y) * frame.stride + static_cast<ptrdiff_t>(area.x) * l.channels;
    for (int x = 0; x < area.width; ++x, hidden += 3, px += l.channels) {
      const float a = weight_at(w, x);
      if (!(a > kLeastWeight)) continue;
      if (l.channels == 1) {
        const float grey = (hidden[0] + hidden[1] + hidden[2]) / 3.0f;
        px[0] = to_byte(px[0] + a * (grey - px[0]));
        continue;
      }
      px[l.r] = to_byte(px[l.r] + a * (hidden[2] - px[l.r]));
      px[l.g] = to_byte(px[l.g] + a * (hidden[1] - px[l.g]));
      px[l.b] = to_byte(px[l.b] + a * (hidden[0] - px[l.b]));
    }
  }
}

void Concealer::hide(const cv::Rect& face, cv::Size area, ConcealMode mode) {
  const double block = std::max(2.0, std::max(face.width, face.height) / kBlocksAcrossFace);
  const cv::Size cells(std::max(1, static_cast<int>(std::lround(area.width / block))),
                       std::max(1, static_cast<int>(std::lround(area.height / block))));
  cv::resize(colour_, small_, cells, 0, 0, cv::INTER_AREA);
  if (mode == ConcealMode::Pixelate) {
    cv::resize(small_, big_, area, 0, 0, cv::INTER_NEAREST);
  } else {
    // Smooth, not blocky: the cells are blurred and interpolated back.
    cv::GaussianBlur(small_, small_, cv::Size(0, 0), 0.8, 0.8, cv::BORDER_REPLICATE);
    cv::resize(small_, big_, area, 0, 0, cv::INTER_CUBIC);
  }
}

cv::Rect Concealer::conceal_around(ImageView& frame, const cv::Rect& face, const std::vector<cv::Point2f>& landmarks,
                                   ConcealMode mode, const std::vector<cv::Point2f>& covered) {
  if (mode == ConcealMode::None || landmarks.size() < 3) return {};
  // No edge rule as conceal_area has: `face` comes from fitted landmarks,
  // which draw the whole face past the frame's edge, not a detector's view of
  // its visible part (docs/results.md, "Identity removal").
  const double oval_x = face.x + 0.5 * face.width, oval_y = face.y + kOvalCentreDown * face.height;
  const double half_w = kOvalAcross * face.width, half_h = kOvalUpDown * face.height;
  const cv::Point oval_tl(static_cast<int>(std::floor(oval_x - half_w)), static_cast<int>(std::floor(oval_y - half_h)));
  const cv::Point oval_br(static_cast<int>(std::ceil(oval_x + half_w)), static_cast<int>(std::ceil(oval_y + half_h)));
  const cv::Rect area = cv::Rect(oval_tl, oval_br) & frame.bounds();
  if (area.width < 2 || area.height < 2) return {};
  // The weights are worked out at the reduced scale the area is read at
  // (a frame-sized blur of the mask cost as much as the rest together).
  if (!read_reduced(frame, face, area)) return {};
  hide(face, area.size(), mode);  // big_: the hidden area, BGR
  const cv::Size reduced = colour_.size();
  const float to_reduced_x = static_cast<float>(reduced.width) / static_cast<float>(area.width);
  const float to_reduced_y = static_cast<float>(reduced.height) / static_cast<float>(area.height);
  // What is kept: the landmarks' hull, drawn 15 % smaller about its centre
  // and feathered by 3 % of its width, so that little of the face's own edge
  // (jaw, brows) is kept sharp; and as much of the covered outline's hull.
  const cv::Point2f area_origin(cv::Point(area.x, area.y));
  const auto draw_kept = [&](const std::vector<cv::Point2f>& points, cv::Mat& kept) {
    cv::convexHull(points, hull_);
    cv::Point2f centre(0, 0);
    for (const auto& p : hull_) centre += p;
    centre *= 1.0f / static_cast<float>(hull_.size());
    outline_.clear();
    for (const auto& p : hull_) {
      const cv::Point2f q = centre + kKeptShrink * (p - centre) - area_origin;
      outline_.emplace_back(static_cast<int>(std::lround(q.x * to_reduced_x)),
                            static_cast<int>(std::lround(q.y * to_reduced_y)));
    }
    kept.create(reduced, CV_32F);
    kept.setTo(0);
    cv::fillConvexPoly(kept, outline_, cv::Scalar(1.0), cv::LINE_AA);
    const double feather = std::max(0.5, 0.03 * cv::boundingRect(hull_).width * to_reduced_x);
    cv::GaussianBlur(kept, kept, cv::Size(0, 0), feather, feather, cv::BORDER_CONSTANT);
  };
  draw_kept(landmarks, kept_);
  if (covered.size() >= 3) {
    draw_kept(covered, kept_covered_);
    cv::min(kept_, kept_covered_, kept_);
  }
  // The weight of the hidden colours: outside what is kept, and fading back
  // into the frame over the oval's rim (a soft oval, not a box).
  const float cx = static_cast<float>(oval_x - area.x) * to_reduced_x, cy = static_cast<float>(oval_y - area.y) * to_reduced_y;
  const float ax = static_cast<float>(half_w) * to_reduced_x, ay = static_cast<float>(half_h) * to_reduced_y;
  for (int y = 0; y < reduced.height; ++y) {
    float* k = kept_.ptr<float>(y);
    const float dy = (static_cast<float>(y) + 0.5f - cy) / ay;
    for (int x = 0; x < reduced.width; ++x) {
      const float dx = (static_cast<float>(x) + 0.5f - cx) / ax;
      const float rim = std::clamp((1.0f - std::sqrt(dx * dx + dy * dy)) / kRimWidth, 0.0f, 1.0f);
      k[x] = (1.0f - k[x]) * rim;
    }
  }
  cv::resize(kept_, hidden_weight_, area.size(), 0, 0, cv::INTER_LINEAR);
  write_hidden(frame, area, hidden_weight_);
  return area;
}

cv::Rect Concealer::conceal(cv::Mat& frame, const PixelLayout& layout, const cv::Rect& face, ConcealMode mode) {
  if (frame.channels() != layout.channels || frame.depth() != CV_8U)
    throw std::invalid_argument("conceal: image does not match its pixel layout");
  ImageView view = ImageView::packed(frame, layout);
  return conceal(view, face, mode);
}

}  // namespace aam
