#include "aam/working_image.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

namespace aam {

void to_grey(const cv::Mat& colour, const PixelLayout& layout, cv::Mat& grey) {
  shrink_to_grey(colour, layout, cv::Rect(0, 0, colour.cols, colour.rows), 1, grey);
}

namespace {

// `roi` averaged over factor × factor blocks of grey levels, where
// grey_row(y) returns a function giving the grey level of pixel x of row y.
template <typename GreyOfRow>
void shrink(cv::Rect roi, int factor, cv::Mat& out, const GreyOfRow& grey_row) {
  const int w = roi.width / factor, h = roi.height / factor;
  if (w < 1 || h < 1) {
    out.release();
    return;
  }
  out.create(h, w, CV_8UC1);
  const int area = factor * factor, span = w * factor;
  // Each block row's pixels summed down its rows first, column by column
  // (a loop the compiler vectorises), then across each block: the same
  // integer sums as block by block, in about a tenth of the instructions.
  thread_local std::vector<int> column_sums;
  column_sums.resize(static_cast<size_t>(span));
  int* const sums = column_sums.data();
  for (int y = 0; y < h; ++y) {
    std::fill(sums, sums + span, 0);
    for (int dy = 0; dy < factor; ++dy) {
      const auto grey = grey_row(roi.y + y * factor + dy);
      for (int i = 0; i < span; ++i) sums[i] += grey(roi.x + i);
    }
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x) {
      int block = 0;
      for (int dx = 0; dx < factor; ++dx) block += sums[x * factor + dx];
      dst[x] = static_cast<uint8_t>((block + area / 2) / area);
    }
  }
}

}  // namespace

void shrink_to_grey(const cv::Mat& colour, const PixelLayout& layout, cv::Rect roi, int factor, cv::Mat& out) {
  if (colour.depth() != CV_8U || colour.channels() != layout.channels)
    throw std::invalid_argument("shrink_to_grey: image does not match its pixel layout");
  roi &= cv::Rect(0, 0, colour.cols, colour.rows);
  const int c = layout.channels;
  if (c == 1) {  // already grey: grey_level(v, v, v) == v
    shrink(roi, std::max(1, factor), out, [&](int y) {
      const uint8_t* row = colour.ptr<uint8_t>(y);
      return [row](int x) { return static_cast<int>(row[x]); };
    });
    return;
  }
  if (layout.r == layout.g && layout.g == layout.b) {  // a grey byte in a wider pixel (the luma of YUY2, UYVY)
    const int at = layout.r;
    shrink(roi, std::max(1, factor), out, [&](int y) {
      const uint8_t* row = colour.ptr<uint8_t>(y) + at;
      return [row, c](int x) { return static_cast<int>(row[static_cast<size_t>(x) * c]); };
    });
    return;
  }
  shrink(roi, std::max(1, factor), out, [&](int y) {
    const uint8_t* row = colour.ptr<uint8_t>(y);
    return [row, c, &layout](int x) {
      const uint8_t* px = row + static_cast<size_t>(x) * c;
      return grey_level(px[layout.r], px[layout.g], px[layout.b]);
    };
  });
}

void WorkingImage::build(const cv::Mat& colour, const PixelLayout& layout, cv::Rect roi, int factor) {
  roi_ = roi & cv::Rect(0, 0, colour.cols, colour.rows);
  factor_ = std::max(1, factor);
  shrink_to_grey(colour, layout, roi_, factor_, levels_[0]);
  built_ = levels_[0].empty() ? 0 : 1;
}

int WorkingImage::prepare(int l) {
  if (built_ == 0) throw std::logic_error("working image is empty");
  l = std::min(std::max(l, 0), kMaxLevels - 1);
  while (built_ <= l) {
    const cv::Mat& prev = levels_[built_ - 1];
    if (prev.cols < 8 || prev.rows < 8) return built_ - 1;
    cv::pyrDown(prev, levels_[built_]);
    ++built_;
  }
  return l;
}

Shape WorkingImage::to_level(const Shape& image_shape, int l) const {
  // Block j of level 0 covers original pixels roi.x + j·factor ... + factor − 1;
  // pyrDown puts pixel i of a level over pixel 2i of the level below.
  const double scale = 1.0 / (factor_ * std::ldexp(1.0, l));
  const double ox = roi_.x + 0.5 * (factor_ - 1), oy = roi_.y + 0.5 * (factor_ - 1);
  Shape s(image_shape.rows(), 2);
  s.col(0) = (image_shape.col(0).array() - ox) * scale;
  s.col(1) = (image_shape.col(1).array() - oy) * scale;
  return s;
}

cv::Rect region_around(const Shape& shape, cv::Size frame_size, double margin) {
  if (!shape.allFinite()) return {};
  const double x0 = shape.col(0).minCoeff(), x1 = shape.col(0).maxCoeff();
  const double y0 = shape.col(1).minCoeff(), y1 = shape.col(1).maxCoeff();
  const double pad = margin * std::max(x1 - x0, y1 - y0);
  const double bx0 = std::floor(x0 - pad), by0 = std::floor(y0 - pad);
  const double bx1 = std::ceil(x1 + pad), by1 = std::ceil(y1 + pad);
  if (bx1 < 0 || by1 < 0 || bx0 >= frame_size.width || by0 >= frame_size.height) return {};
  const int ix0 = static_cast<int>(std::max(0.0, bx0)), iy0 = static_cast<int>(std::max(0.0, by0));
  const int ix1 = static_cast<int>(std::min<double>(frame_size.width, bx1 + 1));
  const int iy1 = static_cast<int>(std::min<double>(frame_size.height, by1 + 1));
  return {ix0, iy0, ix1 - ix0, iy1 - iy0};
}

}  // namespace aam
