// A frame as the core reads and writes it, in place, without GStreamer: packed
// RGB (one plane, the byte offsets of r, g and b in a pixel) or Y'CbCr (a view
// of each of Y', Cb and Cr: where its first sample is, the bytes between
// samples and between rows, and how far it is subsampled), which is what
// GstVideoInfo and GST_VIDEO_FRAME_COMP_* describe for I420, YV12, NV12,
// NV21, YUY2, UYVY, Y42B and Y444 alike. Y'CbCr frames carry the matrix and
// range that turn their samples into RGB and back.
//
// What the core does on a frame, per colour model: the fitter and the
// detectors read grey (on Y'CbCr the luma plane itself, no conversion);
// colour is read where it is needed (the face's texture, the colours under
// it, the detector's shrunk copy); a face is written as a premultiplied RGBA
// patch, which on Y'CbCr sets each luma sample from its pixel and each chroma
// sample from the patch averaged over the pixels that sample covers, so that
// a chroma sample at the mask's edge is blended by the mask's mean over it.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "aam/pixel_layout.h"

namespace aam {

// One component (Y', Cb or Cr) of a frame: sample (sx, sy) is at
// data + sy·row_stride + sx·pixel_stride and covers the pixels x with
// x >> x_shift == sx and y with y >> y_shift == sy.
struct ComponentView {
  uint8_t* data = nullptr;
  int pixel_stride = 1;
  ptrdiff_t row_stride = 0;
  int x_shift = 0, y_shift = 0;

  uint8_t* sample(int sx, int sy) const { return data + sy * row_stride + static_cast<ptrdiff_t>(sx) * pixel_stride; }
  uint8_t* at_pixel(int x, int y) const { return sample(x >> x_shift, y >> y_shift); }
};

// How Y'CbCr samples encode R'G'B': the luma weights of red and blue (green's
// is the rest) and whether the samples use the full 0-255 range or the
// studio range (Y' 16-235, Cb and Cr 16-240).
struct YuvMatrix {
  double kr = 0.299, kb = 0.114;
  bool full_range = false;

  static YuvMatrix bt601(bool full_range = false) { return {0.299, 0.114, full_range}; }
  static YuvMatrix bt709(bool full_range = false) { return {0.2126, 0.0722, full_range}; }
  bool operator==(const YuvMatrix& o) const { return kr == o.kr && kb == o.kb && full_range == o.full_range; }
  bool operator!=(const YuvMatrix& o) const { return !(*this == o); }
};

// The matrix as the per-pixel code uses it: RGB in [0, 255] to Y'CbCr sample
// values, yuv = to_yuv · rgb + yuv_offset, and back, rgb = to_rgb · (yuv − yuv_offset).
// Made once per matrix (per caps), not per frame.
struct YuvCoefficients {
  YuvMatrix matrix;
  float to_yuv[3][3], to_rgb[3][3], offset[3];
  explicit YuvCoefficients(const YuvMatrix& m = YuvMatrix());

  void yuv_of(const float rgb[3], float yuv[3]) const {
    for (int i = 0; i < 3; ++i) yuv[i] = offset[i] + to_yuv[i][0] * rgb[0] + to_yuv[i][1] * rgb[1] + to_yuv[i][2] * rgb[2];
  }
  void rgb_of(float y, float cb, float cr, float rgb[3]) const {
    const float d[3] = {y - offset[0], cb - offset[1], cr - offset[2]};
    for (int i = 0; i < 3; ++i) rgb[i] = to_rgb[i][0] * d[0] + to_rgb[i][1] * d[1] + to_rgb[i][2] * d[2];
  }
};

struct ImageView {
  enum class Model { Rgb, YCbCr };
  Model model = Model::Rgb;
  int width = 0, height = 0;
  // Packed RGB: the plane, its row stride and the pixel layout.
  uint8_t* data = nullptr;
  ptrdiff_t stride = 0;
  PixelLayout layout;
  // Y'CbCr: the three components and their encoding.
  ComponentView y, cb, cr;
  YuvCoefficients coefficients;

  // A view of a CV_8UC3 / CV_8UC4 image (or CV_8UC1 with PixelLayout::grey()),
  // whose pixels it writes in place. Throws std::invalid_argument if the
  // image does not match the layout.
  static ImageView packed(const cv::Mat& image, const PixelLayout& layout);
  static ImageView packed(uint8_t* data, int width, int height, ptrdiff_t stride, const PixelLayout& layout);
  // A Y'CbCr view; throws std::invalid_argument for a missing component or a
  // subsampling other than none, 2:1 horizontally, or 2:1 both ways.
  static ImageView ycbcr(int width, int height, const ComponentView& y, const ComponentView& cb,
                         const ComponentView& cr, const YuvCoefficients& coefficients);

  bool is_yuv() const { return model == Model::YCbCr; }
  cv::Size size() const { return {width, height}; }
  cv::Rect bounds() const { return {0, 0, width, height}; }
  // Packed RGB only: the plane as a cv::Mat header (no copy).
  cv::Mat packed_mat() const;
  // What grey is read from, as an image and a layout for shrink_to_grey:
  // the packed plane (grey from r, g, b), or the luma plane as it is (one
  // byte per sample, or every pixel_stride-th byte: r = g = b = that byte).
  void grey_source(cv::Mat& image, PixelLayout& layout) const;
};

// R, G, B (0-255) of pixel (x, y); on Y'CbCr, from its own luma and the
// chroma sample covering it.
void rgb_at(const ImageView& view, int x, int y, float rgb[3]);

// The mean colour (r, g, b on [0, 255]) of the pixels of `box` on a grid of
// `step` from its top left corner, the part of it inside the frame; false
// (and `rgb` untouched) where none is. On Y'CbCr the components are averaged
// and converted once: the conversion is affine.
bool mean_rgb_on_grid(const ImageView& view, const cv::Rect& box, int step, float rgb[3]);

// `roi` of the frame as BGR, averaged over factor × factor blocks (on
// Y'CbCr the luma is averaged and the chroma taken at each block's centre),
// into `out` (reallocated only when its size changes).
void shrink_to_bgr(const ImageView& view, cv::Rect roi, int factor, cv::Mat& out);

// Blends a premultiplied patch into the frame at `origin`: `patch` is
// CV_32FC4 of (a·R, a·G, a·B, a), R, G, B in [0, 255], a in [0, 1]. Each
// pixel with a > 0 becomes (1 − a)·under + the patch's colour; on Y'CbCr each
// chroma sample becomes (1 − ā)·under + the mean of the patch over the
// pixels it covers, ā the mean alpha there. Pixels (and chroma samples) under
// a = 0 only are not written. Packed RGB writes only colour bytes. Returns
// the written luma rectangle.
cv::Rect blend_patch(ImageView& view, cv::Point origin, const cv::Mat& patch);

// The nearest byte of a value on [0, 255], saturated.
inline uint8_t to_byte(float v) {
  const float r = v + 0.5f;
  return static_cast<uint8_t>(r <= 0.0f ? 0.0f : (r >= 255.0f ? 255.0f : r));
}
#if defined(__SSE2__)
// to_byte of four values at once, into `bytes`: rounded by adding a half and
// truncating, saturated to 0..255.
inline void to_bytes4(__m128 v, int bytes[4]) {
  const __m128 r = _mm_min_ps(_mm_max_ps(_mm_add_ps(v, _mm_set1_ps(0.5f)), _mm_setzero_ps()), _mm_set1_ps(255.0f));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(bytes), _mm_cvttps_epi32(r));
}
#endif

// One luma pixel blended with a face's colour: the face's luma a·offset +
// k·(r, g, b) (r, g, b premultiplied, on [0, 255]) over (1 − a)·under.
struct LumaBlend {
  float k0, k1, k2, offset;
  uint8_t operator()(float a, float r, float g, float b, uint8_t under) const {
    return to_byte(a * offset + k0 * r + k1 * g + k2 * b + (1.0f - a) * under);
  }
};

// Blends a face into a Y'CbCr frame as it is drawn, with the arithmetic of
// blend_patch but without a frame-sized patch in between: each luma pixel
// when it is put (a pixel is put at most once), the chroma samples at
// finish(), from the face's colour and alpha summed per sample as it was put.
class YuvFaceBlend {
 public:
  // Over `box` (inside the frame) of a Y'CbCr `view`.
  YuvFaceBlend(ImageView& view, const cv::Rect& box);
  // The pixels lo..hi of row y of the box: `rgba` holds each pixel's
  // straight r, g, b on [0, 1] and its alpha, four floats a pixel; pixels
  // with alpha <= 0 are skipped. (The coefficients and pointers are copied
  // into locals first: the byte writes could alias them.)
  void put_row(int y, int lo, int hi, const float* rgba) {
    const YuvCoefficients& k = view_.coefficients;
    const LumaBlend blend_luma{k.to_yuv[0][0], k.to_yuv[0][1], k.to_yuv[0][2], k.offset[0]};
    const int luma_step = view_.y.pixel_stride, x_shift = x_shift_, first_sample = chroma_origin_.x;
    uint8_t* luma = view_.y.at_pixel(lo, y);
    float* sums = sums_.ptr<float>((y >> y_shift_) - chroma_origin_.y);
    int x = lo;
#if defined(__SSE2__)
    // Four pixels at a time, lane by lane with the one-pixel arithmetic of
    // the scalar build (the same products and sums in the same order: the
    // same bytes); the last group, of fewer, from a copy padded with
    // pixels that are not drawn, and its luma read and written only where
    // it lies in the row. A pixel not drawn adds zero to its chroma sample,
    // which leaves the sum's bits as skipping it would (sums are never -0:
    // they start at +0), so whole groups are added without a branch a pixel.
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    __m128 pixels[4];
    const auto put_group = [&](const float* group, int n) {
      __m128 r = _mm_loadu_ps(group), g = _mm_loadu_ps(group + 4), b = _mm_loadu_ps(group + 8),
             a = _mm_loadu_ps(group + 12);
      _MM_TRANSPOSE4_PS(r, g, b, a);
      const __m128 is_drawn = _mm_cmpgt_ps(a, zero);
      const int drawn = _mm_movemask_ps(is_drawn);
      if (drawn == 0) return 0;
      const __m128 gain = _mm_mul_ps(a, _mm_set1_ps(255.0f));
      r = _mm_mul_ps(gain, r), g = _mm_mul_ps(gain, g), b = _mm_mul_ps(gain, b);
      const __m128 under =
          n == 4 ? _mm_setr_ps(luma[0], luma[luma_step], luma[2 * luma_step], luma[3 * luma_step])
                 : _mm_setr_ps(luma[0], n > 1 ? luma[luma_step] : 0, n > 2 ? luma[2 * luma_step] : 0, 0);
      __m128 over = _mm_add_ps(_mm_mul_ps(a, _mm_set1_ps(blend_luma.offset)), _mm_mul_ps(_mm_set1_ps(blend_luma.k0), r));
      over = _mm_add_ps(over, _mm_mul_ps(_mm_set1_ps(blend_luma.k1), g));
      over = _mm_add_ps(over, _mm_mul_ps(_mm_set1_ps(blend_luma.k2), b));
      over = _mm_add_ps(over, _mm_mul_ps(_mm_sub_ps(one, a), under));
      int bytes[4];
      to_bytes4(over, bytes);
      for (int i = 0; i < n; ++i)
        if (drawn & (1 << i)) luma[i * luma_step] = static_cast<uint8_t>(bytes[i]);
      r = _mm_and_ps(is_drawn, r), g = _mm_and_ps(is_drawn, g), b = _mm_and_ps(is_drawn, b);
      a = _mm_and_ps(is_drawn, a);
      _MM_TRANSPOSE4_PS(r, g, b, a);  // back to one (r, g, b, a) per pixel
      pixels[0] = r, pixels[1] = g, pixels[2] = b, pixels[3] = a;
      return drawn;
    };
    // The group's n pixels added to their samples in x order.
    const auto add_to_samples = [&](int n) {
      if (n == 4 && x_shift == 1 && (x & 1) == 0) {  // two samples, two pixels each, in registers
        float* const first = sums + 4 * ((x >> 1) - first_sample);
        _mm_storeu_ps(first, _mm_add_ps(_mm_add_ps(_mm_loadu_ps(first), pixels[0]), pixels[1]));
        _mm_storeu_ps(first + 4, _mm_add_ps(_mm_add_ps(_mm_loadu_ps(first + 4), pixels[2]), pixels[3]));
        return;
      }
      for (int i = 0; i < n; ++i) {
        float* const sum = sums + 4 * (((x + i) >> x_shift) - first_sample);
        _mm_storeu_ps(sum, _mm_add_ps(_mm_loadu_ps(sum), pixels[i]));
      }
    };
    for (; x + 3 <= hi; x += 4, luma += 4 * luma_step, rgba += 16)
      if (put_group(rgba, 4) != 0) add_to_samples(4);
    if (x <= hi) {
      const int n = hi - x + 1;
      alignas(16) float last[16] = {};
      std::copy(rgba, rgba + 4 * n, last);
      if (put_group(last, n) != 0) add_to_samples(n);
    }
#else
    for (; x <= hi; ++x, luma += luma_step, rgba += 4) {
      const float a = rgba[3];
      if (!(a > 0.0f)) continue;
      const float gain = a * 255.0f;
      const float r = gain * rgba[0], g = gain * rgba[1], b = gain * rgba[2];
      *luma = blend_luma(a, r, g, b, *luma);
      float* sum = sums + 4 * ((x >> x_shift) - first_sample);
      sum[0] += r, sum[1] += g, sum[2] += b, sum[3] += a;
    }
#endif
  }
  // Blends the chroma samples under the pixels put, those of `drawn` (the
  // bounding box of what was put).
  void finish(const cv::Rect& drawn);

 private:
  ImageView& view_;
  int x_shift_, y_shift_;
  cv::Point chroma_origin_;  // the box's first chroma sample
  cv::Mat& sums_;            // CV_32FC4 per chroma sample of the box
};

// Reads `roi` of the frame into `rgb` (CV_8UC3, r g b order).
void read_rgb(const ImageView& view, cv::Rect roi, cv::Mat& rgb);

// A whole frame's worth of samples in a view's format, made once (a still
// scene for expression transfer) and copied into frames of that format.
struct FormattedImage {
  cv::Mat planes[3];  // packed: plane 0 holds the bytes; Y'CbCr: Y', Cb, Cr at their own sizes
  ImageView::Model model = ImageView::Model::Rgb;
  int x_shift = 0, y_shift = 0;
  PixelLayout layout;
  YuvMatrix matrix;
  bool matches(const ImageView& view) const;
};
// `bgr` (the frame's size) in `view`'s format.
void format_like(const cv::Mat& bgr, const ImageView& view, FormattedImage& out);
// Copies it into the frame: colour bytes and samples only.
void copy_into(const FormattedImage& image, ImageView& view);

}  // namespace aam
