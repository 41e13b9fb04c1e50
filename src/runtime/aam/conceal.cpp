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
