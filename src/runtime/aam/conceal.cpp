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
  const double w = face.width, h = face.height;
  const double x0 = face.x - 0.25 * w, x1 = face.x + 1.25 * w;
  const double y0 = face.y - 0.5 * h, y1 = face.y + 1.25 * h;
  const cv::Rect grown(cv::Point(static_cast<int>(std::floor(x0)), static_cast<int>(std::floor(y0))),
                       cv::Point(static_cast<int>(std::ceil(x1)), static_cast<int>(std::ceil(y1))));
  return grown & cv::Rect(0, 0, frame_size.width, frame_size.height);
}

cv::Rect Concealer::conceal(ImageView& frame, const cv::Rect& face, ConcealMode mode) {
  if (!frame.is_yuv()) {
    cv::Mat image = frame.packed_mat();
    return conceal(image, frame.layout, face, mode);
  }
  if (mode == ConcealMode::None) return {};
  const cv::Rect area = conceal_area(face, frame.size());
  if (area.width < 2 || area.height < 2) return {};
  read_rgb(frame, area, colour_);
  hide(face, area.size(), mode);
  write_rgb(frame, area.tl(), big_);
  return area;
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
                                   ConcealMode mode) {
  if (mode == ConcealMode::None || landmarks.size() < 3) return {};
  const double oval_x = face.x + 0.5 * face.width, oval_y = face.y + kOvalCentreDown * face.height;
  const double half_w = kOvalAcross * face.width, half_h = kOvalUpDown * face.height;
  const cv::Point oval_tl(static_cast<int>(std::floor(oval_x - half_w)), static_cast<int>(std::floor(oval_y - half_h)));
  const cv::Point oval_br(static_cast<int>(std::ceil(oval_x + half_w)), static_cast<int>(std::ceil(oval_y + half_h)));
  const cv::Rect oval_box(oval_tl, oval_br);
  const cv::Rect area = oval_box & cv::Rect(0, 0, frame.size().width, frame.size().height);
  if (area.width < 2 || area.height < 2) return {};
  read_rgb(frame, area, colour_);
  hide(face, area.size(), mode);
  // The kept part: the landmarks' hull, drawn 15 % smaller about its centre
  // and feathered by 3 % of its width, so that little of the face's own edge
  // (jaw, brows) is kept sharp.
  std::vector<cv::Point2f>& hull = hull_;
  cv::convexHull(landmarks, hull);
  cv::Point2f centre(0, 0);
  for (const auto& p : hull) centre += p;
  centre *= 1.0f / static_cast<float>(hull.size());
  const cv::Rect2f extent = cv::boundingRect(hull);
  outline_.clear();
  for (const auto& p : hull) {
    const cv::Point2f q = centre + kKeptShrink * (p - centre) - cv::Point2f(cv::Point(area.x, area.y));
    outline_.emplace_back(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
  }
  kept_.create(area.size(), CV_32F);
  kept_.setTo(0);
  cv::fillConvexPoly(kept_, outline_, cv::Scalar(1.0), cv::LINE_AA);
  const double feather = std::max(0.8, 0.03 * extent.width);
  cv::GaussianBlur(kept_, kept_, cv::Size(0, 0), feather, feather, cv::BORDER_CONSTANT);
  // Outwards the hidden part fades back into the frame over the oval's rim,
  // so that the head is hidden in a soft oval, not a box around the face.
  const float cx = static_cast<float>(oval_x - area.x), cy = static_cast<float>(oval_y - area.y);
  const float ax = static_cast<float>(half_w), ay = static_cast<float>(half_h);
  for (int y = 0; y < area.height; ++y) {
    const float* k = kept_.ptr<float>(y);
    const uint8_t* frame_px = colour_.ptr<uint8_t>(y);
    uint8_t* out = big_.ptr<uint8_t>(y);
    const float dy = (static_cast<float>(y) + 0.5f - cy) / ay;
    for (int x = 0; x < area.width; ++x) {
      const float dx = (static_cast<float>(x) + 0.5f - cx) / ax;
      const float rim = std::clamp((1.0f - std::sqrt(dx * dx + dy * dy)) / kRimWidth, 0.0f, 1.0f);
      const float hidden = (1.0f - k[x]) * rim;
      for (int c = 0; c < 3; ++c, ++out, ++frame_px)
        *out = static_cast<uint8_t>(std::lround((1.0f - hidden) * *frame_px + hidden * *out));
    }
  }
  write_rgb(frame, area.tl(), big_);
  return area;
}

cv::Rect Concealer::conceal(cv::Mat& frame, const PixelLayout& layout, const cv::Rect& face, ConcealMode mode) {
  if (mode == ConcealMode::None) return {};
  const cv::Rect area = conceal_area(face, frame.size());
  if (area.width < 2 || area.height < 2) return {};
  if (frame.channels() != layout.channels || frame.depth() != CV_8U)
    throw std::invalid_argument("conceal: image does not match its pixel layout");
  cv::Mat roi = frame(area);
  // The colour bytes only, in r g b order.
  colour_.create(area.size(), CV_8UC3);
  if (layout.channels == 1) {
    cv::cvtColor(roi, colour_, cv::COLOR_GRAY2RGB);
  } else {
    const int from_frame[] = {layout.r, 0, layout.g, 1, layout.b, 2};
    cv::mixChannels(&roi, 1, &colour_, 1, from_frame, 3);
  }
  hide(face, area.size(), mode);
  if (layout.channels == 1) {
    cv::cvtColor(big_, roi, cv::COLOR_RGB2GRAY);
  } else {
    const int to_frame[] = {0, layout.r, 1, layout.g, 2, layout.b};
    cv::mixChannels(&big_, 1, &roi, 1, to_frame, 3);
  }
  return area;
}

}  // namespace aam
