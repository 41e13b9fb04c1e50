// Hiding a face that is not swapped (the privacy fail-safe): its region,
// grown to take in the forehead and cheeks, is blurred or pixelated in place
// so coarsely that a face recogniser no longer knows it (measured in
// docs/results.md, "Identity removal").
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aam/image_view.h"
#include "aam/pixel_layout.h"

namespace aam {

enum class ConcealMode { None, Blur, Pixelate };
const char* conceal_name(ConcealMode mode);
// "none", "blur" or "pixelate"; throws std::invalid_argument naming the word otherwise.
ConcealMode conceal_mode_of(const std::string& name);

// The part of a frame that concealing a face region covers: the region grown
// by a quarter of its size on the sides and below and by half above (the
// forehead), clipped to the frame. A region at the frame's edge is taken
// as the visible part of a face the edge cuts, half as large again.
cv::Rect conceal_area(const cv::Rect& face, cv::Size frame_size);

class Concealer {
 public:
  // Hides the face at `face` (a landmark or detector box in frame
  // coordinates). Only colour bytes inside the returned rectangle are
  // written; alpha and padding bytes never are. Per-frame buffers are kept.
  // The region is read at a quarter of the hiding's block (on Y'CbCr through
  // the frame's matrix), and written as conceal_around writes.
  cv::Rect conceal(ImageView& frame, const cv::Rect& face, ConcealMode mode);
  cv::Rect conceal(cv::Mat& frame, const PixelLayout& layout, const cv::Rect& face, ConcealMode mode);
  // Hides the head around a face that is about to be swapped: the same area
  // as conceal(), except inside the outline of `landmarks` (the tracked
  // face, frame coordinates), where the pasted face will lie. What a pasted
  // face leaves of a person, hairline, ears, jaw line and beard, is what a
  // recogniser still knows them by (docs/results.md, "Identity removal").
  // The kept part fades into the hidden one over a few percent of the face's
  // width, inside the outline, so that the pasted face's own feathered edge
  // lies over hidden pixels. With `covered` (the outline of where the pasted
  // face will lie, frame coordinates; may be empty), only what is inside
  // both outlines is kept: a target's face narrower than the person's would
  // leave a band of their own cheek bare between it and what is hidden.
  // Returns the rectangle written.
  cv::Rect conceal_around(ImageView& frame, const cv::Rect& face, const std::vector<cv::Point2f>& landmarks,
                          ConcealMode mode, const std::vector<cv::Point2f>& covered = {});

 private:
  // The frame's `area` around `face` into colour_ (b g r), averaged over
  // blocks a quarter of the hiding's; false if there is nothing to read.
  bool read_reduced(const ImageView& frame, const cv::Rect& face, const cv::Rect& area);
  // colour_ hidden into big_, the area's size.
  void hide(const cv::Rect& face, cv::Size area, ConcealMode mode);
  // big_ written over `area` of the frame through `weight` (CV_32F, the
  // area's size), or opaque where `weight` is empty.
  void write_hidden(ImageView& frame, const cv::Rect& area, const cv::Mat& weight);
  cv::Mat colour_, small_, big_;
  // conceal_around: what is kept, then the hidden colours' weight, at the
  // reduced scale (CV_32F); that weight over the area.
  cv::Mat kept_, kept_covered_, hidden_weight_;
  std::vector<cv::Point2f> hull_;
  std::vector<cv::Point> outline_;
  std::vector<float> span_;  // write_hidden: a row of the hidden colours and their weights
};

}  // namespace aam
