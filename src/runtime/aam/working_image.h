// The region around a face, in grey, shrunk by a whole factor: what the
// fitter samples. Built from the region only, never the whole frame, so
// per-frame work is bounded by the face and not by the frame size.
#pragma once

#include <opencv2/core.hpp>

#include "aam/shape.h"
#include "aam/pixel_layout.h"

namespace aam {

// Grey level of an RGB pixel, as the fitter and detector see it:
// (77 R + 150 G + 29 B + 128) / 256, integer arithmetic.
inline int grey_level(int r, int g, int b) { return (77 * r + 150 * g + 29 * b + 128) >> 8; }

// Grey version of a whole colour image (training and detection only).
void to_grey(const cv::Mat& colour, const PixelLayout& layout, cv::Mat& grey);

// `roi` of `colour` (or of a grey image, with PixelLayout::grey(); or of a
// grey byte in wider pixels, with r = g = b its offset: the luma of a
// Y'CbCr frame, ImageView::grey_source) converted to grey and averaged over factor × factor blocks, written into `out`
// (reallocated only when its size changes).
void shrink_to_grey(const cv::Mat& colour, const PixelLayout& layout, cv::Rect roi, int factor, cv::Mat& out);

class WorkingImage {
 public:
  static constexpr int kMaxLevels = 4;

  void build(const cv::Mat& colour, const PixelLayout& layout, cv::Rect roi, int factor);

  // Level 0 is the shrunk region; each further level is cv::pyrDown of the
  // one before, built on first use. `prepare` builds up to level l (or as far
  // as the region is big enough) and returns the level that is available.
  int prepare(int l);
  const cv::Mat& level(int l) const { return levels_[l]; }
  bool empty() const { return built_ == 0; }
  // Image coordinates of the original frame → coordinates of level l.
  Shape to_level(const Shape& image_shape, int l) const;
  int factor() const { return factor_; }
  cv::Rect roi() const { return roi_; }

 private:
  cv::Mat levels_[kMaxLevels];
  int built_ = 0;
  cv::Rect roi_;
  int factor_ = 1;
};

// The part of a `frame_size` frame within `margin` face sizes of `shape`'s
// bounding box; empty if that misses the frame entirely.
cv::Rect region_around(const Shape& shape, cv::Size frame_size, double margin);

}  // namespace aam
