// Hiding a face that is not swapped (the privacy fail-safe): its region,
// grown to take in the forehead and cheeks, is blurred or pixelated in place
// so coarsely that a face recogniser no longer knows it (measured in
// docs/results.md, "Identity removal").
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "aam/image_view.h"
#include "aam/pixel_layout.h"

namespace aam {

enum class ConcealMode { None, Blur, Pixelate };
const char* conceal_name(ConcealMode mode);
// "none", "blur" or "pixelate"; throws std::invalid_argument naming the word otherwise.
ConcealMode conceal_mode_of(const std::string& name);

// The part of a frame that concealing a face region covers: the region grown
// by a quarter of its size on the sides and below and by half above (the
// forehead), clipped to the frame.
cv::Rect conceal_area(const cv::Rect& face, cv::Size frame_size);

class Concealer {
 public:
  // Hides the face at `face` (a landmark or detector box in frame
  // coordinates). Only colour bytes inside the returned rectangle are
  // written; alpha and padding bytes never are. Per-frame buffers are kept.
  // On Y'CbCr the region is read and written through the frame's matrix.
  cv::Rect conceal(ImageView& frame, const cv::Rect& face, ConcealMode mode);
  cv::Rect conceal(cv::Mat& frame, const PixelLayout& layout, const cv::Rect& face, ConcealMode mode);

 private:
  // colour_ (the area in r g b) hidden into big_.
  void hide(const cv::Rect& face, cv::Size area, ConcealMode mode);
  cv::Mat colour_, small_, big_;
};

}  // namespace aam
