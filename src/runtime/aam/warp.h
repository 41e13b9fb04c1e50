// Piecewise-affine warps between an image and a texture frame: sampling the
// texture of a face at a shape (image → frame), and drawing a texture back at
// a shape (frame → image).
#pragma once

#include <opencv2/core.hpp>

#include "aam/pixel_layout.h"
#include "aam/shape.h"
#include "aam/similarity.h"
#include "aam/texture_frame.h"

namespace aam {

// Samples the RGB texture (values in [0, 1], r g b per pixel) of `image`
// (CV_8UC3 / CV_8UC4 in `layout`) at `shape`. Positions outside the image take
// the nearest edge pixel.
void sample_rgb(const TextureFrame& texture_frame, const Shape& shape, const cv::Mat& image, const PixelLayout& layout,
                float* texture);

struct ImageView;
// The same of a frame of any format (on Y'CbCr, luma and chroma sampled each
// on its own grid and turned into RGB).
void sample_rgb(const TextureFrame& texture_frame, const Shape& shape, const ImageView& view, float* texture);
// The same at some of the frame's pixels only (`pixels`, of texture_frame):
// r g b per pixel of `pixels`, in its order.
void sample_rgb(const TextureFrame& texture_frame, const std::vector<TextureFrame::Pixel>& pixels, const Shape& shape,
                const ImageView& view, float* texture);

// Samples a single-channel image (CV_8UC1 or CV_32FC1) at `shape`.
void sample_grey(const TextureFrame& texture_frame, const Shape& shape, const cv::Mat& grey, float* texture);

// A texture vector laid out as a frame-sized CV_32FC4 image (r, g, b, alpha),
// extended two pixels beyond the region so that bilinear lookups at the edge
// are clean. `alpha` (frame-sized CV_32FC1) may be empty for an opaque face.
void texture_to_frame_image(const TextureFrame& texture_frame, const float* texture, const cv::Mat& alpha,
                            cv::Mat& frame_image);
// Copies the pixels just outside the region from the inside pixels they
// extend again (texture_to_frame_image does it once): for a frame image whose
// inside was changed after, such as its edge recoloured.
void extend_frame_image_border(const TextureFrame& texture_frame, cv::Mat& frame_image);

// An affine map of RGB colours (on [0, 1]): what colour matching paints a
// face with. A similarity (ColourTransform) turns and scales the colours as a
// whole; the map also changes their saturation, which a similarity cannot (a
// coloured face onto a greyscale photo), and is what smoothing between two
// maps gives.
struct ColourMap {
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  ColourMap() = default;
  ColourMap(const ColourTransform& similarity)  // NOLINT: every similarity is a map
      : linear(similarity.linear()), translation(similarity.translation) {}
  Eigen::Vector3d apply(const Eigen::Vector3d& rgb) const { return linear * rgb + translation; }
};

// Maps the colours of a frame image (from texture_to_frame_image) through
// `colour` (on [0, 1] RGB), in place: one pass over the small texture frame
// rather than over every image pixel the face covers.
void map_colours(cv::Mat& frame_image, const ColourMap& colour);

// Draws a frame image (from texture_to_frame_image) at `shape` into `image`,
// blending each pixel with the interpolated alpha. Only pixels inside the
// shape's triangles and inside `clip` are touched; every other byte of
// `image` is left as it was. Returns the bounding box of the touched pixels.
cv::Rect render_frame_image(const TextureFrame& texture_frame, const cv::Mat& frame_image, const Shape& shape,
                            cv::Mat& image, const PixelLayout& layout, cv::Rect clip = cv::Rect());

// The same into a frame of any format. On Y'CbCr each luma pixel is blended
// as the face is drawn and each chroma sample once it is drawn, by the mask
// averaged over the pixels it covers (YuvFaceBlend, image_view.h).
cv::Rect render_frame_image(const TextureFrame& texture_frame, const cv::Mat& frame_image, const Shape& shape,
                            ImageView& view, cv::Rect clip = cv::Rect());

// Convenience: texture_to_frame_image + render_frame_image, opaque.
cv::Rect render_texture(const TextureFrame& texture_frame, const float* texture, const Shape& shape, cv::Mat& image,
                        const PixelLayout& layout);

}  // namespace aam
