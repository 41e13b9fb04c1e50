#include "aam/working_image.h"

#include "aam/simd_clones.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <type_traits>
#include <vector>

namespace aam {

void to_grey(const cv::Mat& colour, const PixelLayout& layout, cv::Mat& grey) {
  shrink_to_grey(colour, layout, cv::Rect(0, 0, colour.cols, colour.rows), 1, grey);
}

namespace {

// The block means of shrink() below, for a factor F fixed at compile time
// (F = 0: `factor` at run time).
template <int F, typename GreyOfRow>
void sum_blocks(cv::Rect roi, int factor, int w, int h, cv::Mat& out, const GreyOfRow& grey_row) {
  if (F > 0) factor = F;
  const int area = factor * factor, span = w * factor;
  // Each block row's pixels summed down its rows first, column by column
  // (a loop the compiler vectorises), then across each block: the same
  // integer sums as block by block, in about a tenth of the instructions.
  // 16-bit sums where a block's sum fits (F <= 15: 15 * 15 * 255 < 65536),
  // twice the lanes of 32-bit ones.
  using Sum = std::conditional_t<(F > 0 && F <= 15), uint16_t, int>;
  thread_local std::vector<Sum> column_sums;
  column_sums.resize(static_cast<size_t>(span));
  Sum* const sums = column_sums.data();
  for (int y = 0; y < h; ++y) {
    std::fill(sums, sums + span, 0);
    for (int dy = 0; dy < factor; ++dy) {
      const auto grey = grey_row(roi.y + y * factor + dy);
      for (int i = 0; i < span; ++i) sums[i] = static_cast<Sum>(sums[i] + grey(roi.x + i));
    }
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x) {
      Sum block = 0;
      for (int dx = 0; dx < factor; ++dx) block = static_cast<Sum>(block + sums[x * factor + dx]);
      dst[x] = static_cast<uint8_t>((block + area / 2) / area);
    }
  }
}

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
  if (factor == 1) {  // no blocks to sum: the grey levels themselves
    for (int y = 0; y < h; ++y) {
      const auto grey = grey_row(roi.y + y);
      uint8_t* dst = out.ptr<uint8_t>(y);
      for (int x = 0; x < w; ++x) dst[x] = static_cast<uint8_t>(grey(roi.x + x));
    }
    return;
  }
  switch (factor) {  // the usual factors known at compile time: the block sums vectorise
    case 2: return sum_blocks<2>(roi, 2, w, h, out, grey_row);
    case 3: return sum_blocks<3>(roi, 3, w, h, out, grey_row);
    case 4: return sum_blocks<4>(roi, 4, w, h, out, grey_row);
    default: return sum_blocks<0>(roi, factor, w, h, out, grey_row);
  }
}

// shrink() of packed pixels of C bytes with red, green and blue at R, G and
// B: known at compile time, the grey level of a row vectorises.
template <int C, int R, int G, int B>
inline void grey_levels(const uint8_t* px, int n, uint8_t* out) {
  for (int i = 0; i < n; ++i, px += C) out[i] = static_cast<uint8_t>(grey_level(px[R], px[G], px[B]));
}

// Compiled also for AVX2, whose byte shuffles take three-byte pixels apart
// (0.2 -> 0.06 ms for a 320x380 region of BGR at factor 3).
AAM_WITH_AVX2_CLONE void grey_levels_bgr(const uint8_t* px, int n, uint8_t* out) { grey_levels<3, 2, 1, 0>(px, n, out); }
AAM_WITH_AVX2_CLONE void grey_levels_rgb(const uint8_t* px, int n, uint8_t* out) { grey_levels<3, 0, 1, 2>(px, n, out); }
AAM_WITH_AVX2_CLONE void grey_levels_bgrx(const uint8_t* px, int n, uint8_t* out) { grey_levels<4, 2, 1, 0>(px, n, out); }
AAM_WITH_AVX2_CLONE void grey_levels_rgbx(const uint8_t* px, int n, uint8_t* out) { grey_levels<4, 0, 1, 2>(px, n, out); }
AAM_WITH_AVX2_CLONE void grey_levels_xrgb(const uint8_t* px, int n, uint8_t* out) { grey_levels<4, 1, 2, 3>(px, n, out); }
AAM_WITH_AVX2_CLONE void grey_levels_xbgr(const uint8_t* px, int n, uint8_t* out) { grey_levels<4, 3, 2, 1>(px, n, out); }

using GreyLevels = void (*)(const uint8_t*, int, uint8_t*);

void shrink_packed(const cv::Mat& colour, int c, GreyLevels levels_of, cv::Rect roi, int factor, cv::Mat& out) {
  // Each row's grey levels into a buffer first, in a loop of their own.
  thread_local std::vector<uint8_t> levels;
  levels.resize(static_cast<size_t>(roi.width));
  uint8_t* const row_grey = levels.data();
  shrink(roi, factor, out, [&](int y) {
    levels_of(colour.ptr<uint8_t>(y) + static_cast<size_t>(roi.x) * c, roi.width, row_grey);
    return [row_grey, x0 = roi.x](int x) { return static_cast<int>(row_grey[x - x0]); };
  });
}

// shrink() of one grey byte a pixel (luma) by 2, the tracker's factor for
// faces about twice its working width: each 2 x 2 block's rounded mean, the
// same bytes, in a loop the compiler vectorises (also for AVX2), four times
// as fast as sum_blocks<2>.
AAM_WITH_AVX2_CLONE void halve_grey(const cv::Mat& grey, cv::Rect roi, cv::Mat& out) {
  const int w = roi.width / 2, h = roi.height / 2;
  if (w < 1 || h < 1) {
    out.release();
    return;
  }
  out.create(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y) {
    const uint8_t* r0 = grey.ptr<uint8_t>(roi.y + 2 * y) + roi.x;
    const uint8_t* r1 = grey.ptr<uint8_t>(roi.y + 2 * y + 1) + roi.x;
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x)
      dst[x] = static_cast<uint8_t>((r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1] + 2) >> 2);
  }
}

// The packed layouts of the element's RGB formats, each in one instantiation
// of shrink_packed; false for any other.
bool shrink_known_packed(const cv::Mat& colour, const PixelLayout& l, cv::Rect roi, int factor, cv::Mat& out) {
  const auto is = [&](int c, int r, int g, int b) { return l.channels == c && l.r == r && l.g == g && l.b == b; };
  if (is(3, 2, 1, 0)) shrink_packed(colour, 3, grey_levels_bgr, roi, factor, out);
  else if (is(3, 0, 1, 2)) shrink_packed(colour, 3, grey_levels_rgb, roi, factor, out);
  else if (is(4, 2, 1, 0)) shrink_packed(colour, 4, grey_levels_bgrx, roi, factor, out);
  else if (is(4, 0, 1, 2)) shrink_packed(colour, 4, grey_levels_rgbx, roi, factor, out);
  else if (is(4, 1, 2, 3)) shrink_packed(colour, 4, grey_levels_xrgb, roi, factor, out);
  else if (is(4, 3, 2, 1)) shrink_packed(colour, 4, grey_levels_xbgr, roi, factor, out);
  else return false;
  return true;
}

}  // namespace

void shrink_to_grey(const cv::Mat& colour, const PixelLayout& layout, cv::Rect roi, int factor, cv::Mat& out) {
  if (colour.depth() != CV_8U || colour.channels() != layout.channels)
    throw std::invalid_argument("shrink_to_grey: image does not match its pixel layout");
  roi &= cv::Rect(0, 0, colour.cols, colour.rows);
  const int c = layout.channels;
  if (c == 1 && factor == 2) {
    halve_grey(colour, roi, out);
    return;
  }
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
  if (shrink_known_packed(colour, layout, roi, std::max(1, factor), out)) return;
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
