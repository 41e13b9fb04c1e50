#include "aam/warp.h"
#include "aam/image_view.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#include <immintrin.h>
#endif

namespace aam {
namespace {

struct BilinearTap {
  int x0, x1, y0, y1;
  float fx, fy;
};

inline BilinearTap bilinear_tap(float x, float y, int w, int h) {
  x = std::min(std::max(x, 0.0f), static_cast<float>(w - 1));
  y = std::min(std::max(y, 0.0f), static_cast<float>(h - 1));
  BilinearTap t;
  t.x0 = static_cast<int>(x);
  t.y0 = static_cast<int>(y);
  t.x1 = std::min(t.x0 + 1, w - 1);
  t.y1 = std::min(t.y0 + 1, h - 1);
  t.fx = x - static_cast<float>(t.x0);
  t.fy = y - static_cast<float>(t.y0);
  return t;
}

#if defined(__SSE2__)
// Four positions at once, clamped and split as bilinear_tap splits one: the
// top-left corners and the fractions past them.
struct Corners4 {
  __m128i x0, y0;
  __m128 fx, fy;
};

inline Corners4 clamped_corners4(__m128 x, __m128 y, int w, int h) {
  const __m128 zero = _mm_setzero_ps();
  x = _mm_min_ps(_mm_max_ps(x, zero), _mm_set1_ps(static_cast<float>(w - 1)));
  y = _mm_min_ps(_mm_max_ps(y, zero), _mm_set1_ps(static_cast<float>(h - 1)));
  Corners4 c;
  c.x0 = _mm_cvttps_epi32(x), c.y0 = _mm_cvttps_epi32(y);
  c.fx = _mm_sub_ps(x, _mm_cvtepi32_ps(c.x0)), c.fy = _mm_sub_ps(y, _mm_cvtepi32_ps(c.y0));
  return c;
}
#endif


void check_colour_image(const cv::Mat& image, const PixelLayout& layout) {
  if (image.depth() != CV_8U || image.channels() != layout.channels || (layout.channels != 3 && layout.channels != 4))
    throw std::invalid_argument("colour image must be 8-bit with 3 or 4 channels matching its layout");
  if (image.rows < 1 || image.cols < 1) throw std::invalid_argument("colour image is empty");
}

}  // namespace

namespace {

void sample_packed_rgb(const TextureFrame& texture_frame, const std::vector<TextureFrame::Pixel>& pixels,
                       const Shape& shape, const cv::Mat& image, const PixelLayout& layout, float* texture) {
  check_colour_image(image, layout);
  const int c = layout.channels;
  const float inv = 1.0f / 255.0f;
  for (const auto& p : pixels) {
    const Eigen::Vector2d at = texture_frame.position_at(p, shape);
    const BilinearTap b = bilinear_tap(static_cast<float>(at.x()), static_cast<float>(at.y()), image.cols, image.rows);
    const uint8_t* r0 = image.ptr<uint8_t>(b.y0);
    const uint8_t* r1 = image.ptr<uint8_t>(b.y1);
    const float w00 = (1 - b.fx) * (1 - b.fy), w01 = b.fx * (1 - b.fy), w10 = (1 - b.fx) * b.fy, w11 = b.fx * b.fy;
    for (int ch : {layout.r, layout.g, layout.b}) {
      *texture++ = inv * (w00 * r0[b.x0 * c + ch] + w01 * r0[b.x1 * c + ch] + w10 * r1[b.x0 * c + ch] +
                          w11 * r1[b.x1 * c + ch]);
    }
  }
}

}  // namespace

void sample_rgb(const TextureFrame& texture_frame, const Shape& shape, const cv::Mat& image, const PixelLayout& layout,
                float* texture) {
  sample_packed_rgb(texture_frame, texture_frame.pixels(), shape, image, layout, texture);
}

namespace {

// The value of a w x h grid of samples (rows `step` bytes apart, samples
// `pixel_stride` Samples apart) at each of `count` positions, bilinearly, as
// bilinear_tap and the blend below compute it one position at a time.
template <typename Sample>
void sample_bilinear(const float* xs, const float* ys, int count, const uint8_t* data, size_t step, int pixel_stride,
                     int w, int h, float* out) {
  const auto at = [&](int x, int y) {
    return static_cast<float>(reinterpret_cast<const Sample*>(data + y * step)[static_cast<ptrdiff_t>(x) * pixel_stride]);
  };
  int k = 0;
#if defined(__SSE2__)
  // Four at a time: the taps and the blend in the lanes, the reads one by one.
  const __m128 one = _mm_set1_ps(1.0f);
  for (; k + 4 <= count; k += 4) {
    const Corners4 c = clamped_corners4(_mm_loadu_ps(xs + k), _mm_loadu_ps(ys + k), w, h);
    const __m128 fx = c.fx, fy = c.fy;
    alignas(16) int cx[4], cy[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(cx), c.x0);
    _mm_store_si128(reinterpret_cast<__m128i*>(cy), c.y0);
    alignas(16) float v00[4], v01[4], v10[4], v11[4];
    for (int i = 0; i < 4; ++i) {
      const int x1 = std::min(cx[i] + 1, w - 1), y1 = std::min(cy[i] + 1, h - 1);
      v00[i] = at(cx[i], cy[i]), v01[i] = at(x1, cy[i]), v10[i] = at(cx[i], y1), v11[i] = at(x1, y1);
    }
    const __m128 gx = _mm_sub_ps(one, fx), gy = _mm_sub_ps(one, fy);
    const __m128 top = _mm_add_ps(_mm_mul_ps(gx, _mm_load_ps(v00)), _mm_mul_ps(fx, _mm_load_ps(v01)));
    const __m128 bottom = _mm_add_ps(_mm_mul_ps(gx, _mm_load_ps(v10)), _mm_mul_ps(fx, _mm_load_ps(v11)));
    _mm_storeu_ps(out + k, _mm_add_ps(_mm_mul_ps(gy, top), _mm_mul_ps(fy, bottom)));
  }
#endif
  for (; k < count; ++k) {
    const BilinearTap b = bilinear_tap(xs[k], ys[k], w, h);
    const float v00 = at(b.x0, b.y0), v01 = at(b.x1, b.y0), v10 = at(b.x0, b.y1), v11 = at(b.x1, b.y1);
    out[k] = (1 - b.fy) * ((1 - b.fx) * v00 + b.fx * v01) + b.fy * ((1 - b.fx) * v10 + b.fx * v11);
  }
}

// Texture pixels are sampled in batches of this many: their positions,
// then each grid's values there four at a time.
constexpr int kBatch = 256;

// Where texture pixels first.. (up to kBatch of them) land when the reference
// shape is placed at `shape`, into xs and ys; returns how many.
int batch_positions(const TextureFrame& texture_frame, const std::vector<TextureFrame::Pixel>& pixels,
                    const Shape& shape, size_t first, float* xs, float* ys) {
  const int count = static_cast<int>(std::min<size_t>(kBatch, pixels.size() - first));
  for (int k = 0; k < count; ++k) {
    const Eigen::Vector2d at = texture_frame.position_at(pixels[first + k], shape);
    xs[k] = static_cast<float>(at.x()), ys[k] = static_cast<float>(at.y());
  }
  return count;
}

}  // namespace

void sample_grey(const TextureFrame& texture_frame, const Shape& shape, const cv::Mat& grey, float* texture) {
  if (grey.channels() != 1 || (grey.depth() != CV_8U && grey.depth() != CV_32F) || grey.empty())
    throw std::invalid_argument("grey image must be CV_8UC1 or CV_32FC1");
  // The pixels' positions first, in batches, then their values.
  float xs[kBatch], ys[kBatch];
  for (size_t first = 0; first < texture_frame.pixels().size(); first += kBatch) {
    const int count = batch_positions(texture_frame, texture_frame.pixels(), shape, first, xs, ys);
    if (grey.depth() == CV_32F)
      sample_bilinear<float>(xs, ys, count, grey.data, grey.step[0], 1, grey.cols, grey.rows, texture + first);
    else
      sample_bilinear<uint8_t>(xs, ys, count, grey.data, grey.step[0], 1, grey.cols, grey.rows, texture + first);
  }
}

void sample_rgb(const TextureFrame& texture_frame, const Shape& shape, const ImageView& view, float* texture) {
  sample_rgb(texture_frame, texture_frame.pixels(), shape, view, texture);
}

void sample_rgb(const TextureFrame& texture_frame, const std::vector<TextureFrame::Pixel>& pixels, const Shape& shape,
                const ImageView& view, float* texture) {
  if (!view.is_yuv()) {
    sample_packed_rgb(texture_frame, pixels, shape, view.packed_mat(), view.layout, texture);
    return;
  }
  const int xs = view.cb.x_shift, ys = view.cb.y_shift;
  const int cw = (view.width + (1 << xs) - 1) >> xs, ch = (view.height + (1 << ys) - 1) >> ys;
  const float sx = 1.0f / static_cast<float>(1 << xs), sy = 1.0f / static_cast<float>(1 << ys);
  const float inv = 1.0f / 255.0f;
  // In batches, as sample_grey: the positions, then each component's values
  // there, four at a time, then their colours.
  float x[kBatch], y[kBatch], cx[kBatch], cy[kBatch], luma[kBatch], cb[kBatch], cr[kBatch];
  for (size_t first = 0; first < pixels.size(); first += kBatch) {
    const int count = batch_positions(texture_frame, pixels, shape, first, x, y);
    // A chroma sample's centre is at the centre of the pixels it covers.
    for (int k = 0; k < count; ++k) cx[k] = (x[k] + 0.5f) * sx - 0.5f, cy[k] = (y[k] + 0.5f) * sy - 0.5f;
    const auto component = [&](const ComponentView& c, const float* px, const float* py, int w, int h, float* out) {
      sample_bilinear<uint8_t>(px, py, count, c.data, static_cast<size_t>(c.row_stride), c.pixel_stride, w, h, out);
    };
    component(view.y, x, y, view.width, view.height, luma);
    component(view.cb, cx, cy, cw, ch, cb);
    component(view.cr, cx, cy, cw, ch, cr);
    for (int k = 0; k < count; ++k) {
      float rgb[3];
      view.coefficients.rgb_of(luma[k], cb[k], cr[k], rgb);
      for (float c : rgb) *texture++ = inv * std::min(255.0f, std::max(0.0f, c));
    }
  }
}

void texture_to_frame_image(const TextureFrame& texture_frame, const float* texture, const cv::Mat& alpha,
                            cv::Mat& frame_image) {
  if (!alpha.empty() &&
      (alpha.type() != CV_32FC1 || alpha.rows != texture_frame.height() || alpha.cols != texture_frame.width()))
    throw std::invalid_argument("alpha must be a frame-sized CV_32FC1 image");
  frame_image.create(texture_frame.height(), texture_frame.width(), CV_32FC4);
  frame_image.setTo(cv::Scalar::all(0));
  const auto& pixels = texture_frame.pixels();
  for (size_t k = 0; k < pixels.size(); ++k) {
    float* out = frame_image.ptr<float>(pixels[k].y) + 4 * pixels[k].x;
    out[0] = texture[3 * k];
    out[1] = texture[3 * k + 1];
    out[2] = texture[3 * k + 2];
    out[3] = alpha.empty() ? 1.0f : alpha.at<float>(pixels[k].y, pixels[k].x);
  }
  extend_frame_image_border(texture_frame, frame_image);
}

void extend_frame_image_border(const TextureFrame& texture_frame, cv::Mat& frame_image) {
  const auto& pixels = texture_frame.pixels();
  for (const auto& f : texture_frame.border_fill()) {
    const auto& src = pixels[f.source_pixel];
    const float* in = frame_image.ptr<float>(src.y) + 4 * src.x;
    float* out = frame_image.ptr<float>(f.y) + 4 * f.x;
    std::copy(in, in + 4, out);
  }
}

void map_colours(cv::Mat& frame_image, const ColourMap& colour) {
  if (frame_image.type() != CV_32FC4) throw std::invalid_argument("frame image must be CV_32FC4");
  const Eigen::Matrix3f linear = colour.linear.cast<float>();
  const Eigen::Vector3f shift = colour.translation.cast<float>();
  for (int y = 0; y < frame_image.rows; ++y) {
    float* px = frame_image.ptr<float>(y);
    for (int x = 0; x < frame_image.cols; ++x, px += 4) {
      const Eigen::Vector3f v = linear * Eigen::Vector3f(px[0], px[1], px[2]) + shift;
      px[0] = v[0], px[1] = v[1], px[2] = v[2];
    }
  }
}

namespace {

// Calls put_row(y, lo, hi, s) once for every row y of pixels inside the
// shape's triangles and inside `clip`, [lo, hi] the row's extent, where s
// holds the interpolated frame image (r, g, b in [0, 1], alpha) of each
// pixel, four floats a pixel (alpha 0 in any gap between triangles); rows
// where no pixel has alpha > 0 are left out, and put_row skips the pixels
// with alpha <= 0. Returns the bounding box of the
// pixels with alpha > 0. (Sampling a span before writing it keeps the
// writes, bytes that may alias anything, out of the sampling loop, so that
// the compiler keeps the image's pointers and steps in registers.)
#if defined(__SSE2__)
// The bilinear taps of four pixels: each one's four corners as float
// offsets into the frame image, and their weights, as bilinear_tap and the
// one-pixel loop compute them.
struct Taps4 {
  alignas(16) int o00[4], o01[4], o10[4], o11[4];
  __m128 w00, w01, w10, w11;
};

inline Taps4 taps4(__m128 u, __m128 v, int w, int h, size_t row_floats) {
  const __m128 one = _mm_set1_ps(1.0f);
  const Corners4 c = clamped_corners4(u, v, w, h);
  const __m128i x0 = c.x0, y0 = c.y0;
  const __m128 fx = c.fx, fy = c.fy;
  // The next column and row, or the same at the last (min(x0 + 1, w - 1)).
  const __m128i dx = _mm_and_si128(_mm_cmplt_epi32(x0, _mm_set1_epi32(w - 1)), _mm_set1_epi32(4));
  const __m128i dy = _mm_and_si128(_mm_cmplt_epi32(y0, _mm_set1_epi32(h - 1)),
                                   _mm_set1_epi32(static_cast<int>(row_floats)));
  // y0 · row_floats, lane by lane (SSE2 multiplies two lanes at a time; the
  // products, offsets into a frame image, fit in 32 bits).
  const __m128i row = _mm_set1_epi32(static_cast<int>(row_floats));
  const __m128i even = _mm_mul_epu32(y0, row), odd = _mm_mul_epu32(_mm_srli_si128(y0, 4), row);
  const __m128i rows = _mm_unpacklo_epi32(_mm_shuffle_epi32(even, _MM_SHUFFLE(0, 0, 2, 0)),
                                          _mm_shuffle_epi32(odd, _MM_SHUFFLE(0, 0, 2, 0)));
  const __m128i o00 = _mm_add_epi32(rows, _mm_slli_epi32(x0, 2));
  Taps4 t;
  _mm_store_si128(reinterpret_cast<__m128i*>(t.o00), o00);
  _mm_store_si128(reinterpret_cast<__m128i*>(t.o01), _mm_add_epi32(o00, dx));
  _mm_store_si128(reinterpret_cast<__m128i*>(t.o10), _mm_add_epi32(o00, dy));
  _mm_store_si128(reinterpret_cast<__m128i*>(t.o11), _mm_add_epi32(_mm_add_epi32(o00, dx), dy));
  const __m128 gx = _mm_sub_ps(one, fx), gy = _mm_sub_ps(one, fy);
  t.w00 = _mm_mul_ps(gx, gy), t.w01 = _mm_mul_ps(fx, gy), t.w10 = _mm_mul_ps(gx, fy), t.w11 = _mm_mul_ps(fx, fy);
  return t;
}

// Pixel i of four: its RGBA from its four taps, summed as in the one-pixel loop.
template <int i>
inline void sample4(const float* base, const Taps4& t, float* out) {
  constexpr int lane = _MM_SHUFFLE(i, i, i, i);
  const __m128 sum =
      _mm_add_ps(_mm_add_ps(_mm_mul_ps(_mm_loadu_ps(base + t.o00[i]), _mm_shuffle_ps(t.w00, t.w00, lane)),
                            _mm_mul_ps(_mm_loadu_ps(base + t.o01[i]), _mm_shuffle_ps(t.w01, t.w01, lane))),
                 _mm_add_ps(_mm_mul_ps(_mm_loadu_ps(base + t.o10[i]), _mm_shuffle_ps(t.w10, t.w10, lane)),
                            _mm_mul_ps(_mm_loadu_ps(base + t.o11[i]), _mm_shuffle_ps(t.w11, t.w11, lane))));
  _mm_storeu_ps(out, sum);
}

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
// sample4 of all four pixels, two at a time in AVX2's eight lanes: the same
// products and sums lane by lane, so the same bits. Chosen at run time
// where the processor has AVX2 (no lambdas here: they would not inherit the
// target).
#define AAM_AVX2_SAMPLING 1
__attribute__((target("avx2"))) void sample4x4_avx2(const float* base, const Taps4& t, float* out) {
  const __m256i first = _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1), second = _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3);
  const __m256 w00 = _mm256_castps128_ps256(t.w00), w01 = _mm256_castps128_ps256(t.w01);
  const __m256 w10 = _mm256_castps128_ps256(t.w10), w11 = _mm256_castps128_ps256(t.w11);
  for (int pair = 0; pair < 2; ++pair, out += 8) {
    const int i = 2 * pair;
    const __m256i lanes = pair == 0 ? first : second;
    const __m256 q00 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(base + t.o00[i])), _mm_loadu_ps(base + t.o00[i + 1]), 1);
    const __m256 q01 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(base + t.o01[i])), _mm_loadu_ps(base + t.o01[i + 1]), 1);
    const __m256 q10 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(base + t.o10[i])), _mm_loadu_ps(base + t.o10[i + 1]), 1);
    const __m256 q11 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(base + t.o11[i])), _mm_loadu_ps(base + t.o11[i + 1]), 1);
    const __m256 sum = _mm256_add_ps(
        _mm256_add_ps(_mm256_mul_ps(q00, _mm256_permutevar8x32_ps(w00, lanes)), _mm256_mul_ps(q01, _mm256_permutevar8x32_ps(w01, lanes))),
        _mm256_add_ps(_mm256_mul_ps(q10, _mm256_permutevar8x32_ps(w10, lanes)), _mm256_mul_ps(q11, _mm256_permutevar8x32_ps(w11, lanes))));
    _mm256_storeu_ps(out, sum);
  }
}
#endif
#endif

// A triangle of the placed mesh as the row scan needs it: its affine map
// from image to frame coordinates, its box, and its edges.
struct ScanTriangle {
  Eigen::Matrix<double, 2, 3> A;
  int x0, x1, y0, y1;
  // Each edge k is E_k(x, y) = ea·x + eb·y + ec > 0 inside. Where an edge
  // that is not horizontal crosses row y: at = slope·y + offset, with no
  // division per row (to within round-off of −(eb·y + ec)/ea, far inside the
  // 1e-9 of span()).
  double ea[3], eb[3], ec[3], slope[3], offset[3];
  bool include_on_edge[3];
  float du, dv;

  // The pixels [lo, hi] of row y inside the triangle (lo > hi: none). A
  // pixel centre exactly on an edge belongs to one of the two triangles
  // sharing it, never both.
  void span(int y, int& lo, int& hi) const {
    lo = x0, hi = x1;
    for (int k = 0; k < 3 && lo <= hi; ++k) {
      if (ea[k] == 0) {
        const double rest = eb[k] * y + ec[k];
        if (!(rest > 0 || (rest == 0 && include_on_edge[k]))) lo = hi + 1;
        continue;
      }
      // Where the edge crosses this row; within 1e-9 of a pixel centre
      // counts as on it, so that round-off does not open gaps.
      // (Clamped to the box: a nearly horizontal edge crosses far away.)
      const double at = std::clamp(slope[k] * y + offset[k], x0 - 2.0, x1 + 2.0), eps = 1e-9;
      if (ea[k] > 0)
        lo = std::max(lo, static_cast<int>(include_on_edge[k] ? std::ceil(at - eps) : std::floor(at + eps) + 1));
      else
        hi = std::min(hi, static_cast<int>(include_on_edge[k] ? std::floor(at + eps) : std::ceil(at - eps) - 1));
    }
  }
};

// The triangles of `shape` that can be drawn, those of their pixels inside `clip`.
void scan_triangles(const TextureFrame& texture_frame, const Shape& shape, cv::Rect clip,
                    std::vector<ScanTriangle>& out) {
  out.clear();
  const Shape& uv = texture_frame.vertices();
  for (const Triangle& tri : texture_frame.triangles()) {
    int i0 = tri[0], i1 = tri[1], i2 = tri[2];
    Eigen::Vector2d p0 = shape.row(i0), p1 = shape.row(i1), p2 = shape.row(i2);
    double area2 = (p1 - p0).x() * (p2 - p0).y() - (p1 - p0).y() * (p2 - p0).x();
    if (!std::isfinite(area2) || std::abs(area2) < 1e-9) continue;
    if (area2 < 0) {
      std::swap(p1, p2);
      std::swap(i1, i2);
      area2 = -area2;
    }
    ScanTriangle t;
    Eigen::Matrix3d P;
    P << p0.x(), p1.x(), p2.x(), p0.y(), p1.y(), p2.y(), 1, 1, 1;
    Eigen::Matrix<double, 2, 3> U;
    U << uv(i0, 0), uv(i1, 0), uv(i2, 0), uv(i0, 1), uv(i1, 1), uv(i2, 1);
    t.A = U * P.inverse();
    if (!t.A.allFinite()) continue;
    t.x0 = std::max(clip.x, static_cast<int>(std::ceil(std::min({p0.x(), p1.x(), p2.x()}))));
    t.x1 = std::min(clip.x + clip.width - 1, static_cast<int>(std::floor(std::max({p0.x(), p1.x(), p2.x()}))));
    t.y0 = std::max(clip.y, static_cast<int>(std::ceil(std::min({p0.y(), p1.y(), p2.y()}))));
    t.y1 = std::min(clip.y + clip.height - 1, static_cast<int>(std::floor(std::max({p0.y(), p1.y(), p2.y()}))));
    if (t.x0 > t.x1 || t.y0 > t.y1) continue;
    const Eigen::Vector2d e_from[3] = {p1, p2, p0}, e_to[3] = {p2, p0, p1};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d d = e_to[k] - e_from[k];
      t.ea[k] = -d.y();
      t.eb[k] = d.x();
      t.ec[k] = d.y() * e_from[k].x() - d.x() * e_from[k].y();
      t.include_on_edge[k] = d.y() > 0 || (d.y() == 0 && d.x() > 0);
      t.slope[k] = t.ea[k] != 0 ? -t.eb[k] / t.ea[k] : 0.0;
      t.offset[k] = t.ea[k] != 0 ? -t.ec[k] / t.ea[k] : 0.0;
    }
    t.du = static_cast<float>(t.A(0, 0)), t.dv = static_cast<float>(t.A(1, 0));
    out.push_back(t);
  }
}

struct RowSpan {
  int lo, hi;
  const ScanTriangle* triangle;
};

// Row by row, every triangle's span of the row sampled into one run of
// pixels, handed to put_row once a row: a face's few thousand spans (about
// fifteen pixels each) cost a call, a partial group of four and a scalar
// tail each when handed over one by one.
template <typename PutRow>
cv::Rect rasterise(const TextureFrame& texture_frame, const cv::Mat& frame_image, const Shape& shape, cv::Rect clip,
                   const PutRow& put_row) {
  if (frame_image.type() != CV_32FC4 || frame_image.rows != texture_frame.height() ||
      frame_image.cols != texture_frame.width())
    throw std::invalid_argument("frame image must be a frame-sized CV_32FC4 image");
  const int fw = frame_image.cols, fh = frame_image.rows;
  const uint8_t* const image_data = frame_image.data;
  const size_t image_step = frame_image.step[0];
  thread_local std::vector<ScanTriangle> triangles;
  thread_local std::vector<const ScanTriangle*> by_top, active;
  thread_local std::vector<RowSpan> row_spans;
  thread_local std::vector<float> span;  // grows to the widest clip, then reused
  scan_triangles(texture_frame, shape, clip, triangles);
  if (triangles.empty()) return {};
  // Room for a group of four that runs past the clip's last pixel.
  span.resize(4 * (static_cast<size_t>(std::max(0, clip.width)) + 4));
  float* const span_data = span.data();
#if defined(AAM_AVX2_SAMPLING)
  static const bool with_avx2 = __builtin_cpu_supports("avx2");
#endif
  by_top.clear();
  for (const ScanTriangle& t : triangles) by_top.push_back(&t);
  std::sort(by_top.begin(), by_top.end(), [](const ScanTriangle* a, const ScanTriangle* b) { return a->y0 < b->y0; });
  int last_row = by_top.front()->y1;
  for (const ScanTriangle* t : by_top) last_row = std::max(last_row, t->y1);
  active.clear();
  size_t next_to_enter = 0;
  int touched_x0 = INT32_MAX, touched_y0 = INT32_MAX, touched_x1 = -1, touched_y1 = -1;
  for (int y = by_top.front()->y0; y <= last_row; ++y) {
    while (next_to_enter < by_top.size() && by_top[next_to_enter]->y0 == y) active.push_back(by_top[next_to_enter++]);
    row_spans.clear();
    for (size_t i = 0; i < active.size();) {
      const ScanTriangle* t = active[i];
      if (t->y1 < y) {  // left behind: out of the list, in any order
        active[i] = active.back();
        active.pop_back();
        continue;
      }
      ++i;
      int lo, hi;
      t->span(y, lo, hi);
      if (lo > hi) continue;
      // In x order (a row crosses a handful of triangles).
      RowSpan s{lo, hi, t};
      size_t at = row_spans.size();
      row_spans.push_back(s);
      while (at > 0 && row_spans[at - 1].lo > lo) row_spans[at] = row_spans[at - 1], --at;
      row_spans[at] = s;
    }
    if (row_spans.empty()) continue;
    const int row_lo = row_spans.front().lo;
    int row_hi = row_lo - 1;
    bool any = false;
    for (size_t k = 0; k < row_spans.size(); ++k) {
      const RowSpan& rs = row_spans[k];
      const ScanTriangle& t = *rs.triangle;
      const int lo = rs.lo, hi = rs.hi;
      // A gap between triangles (a clipped or concave outline) is not drawn.
      if (lo > row_hi + 1) std::fill(span_data + 4 * (row_hi + 1 - row_lo), span_data + 4 * (lo - row_lo), 0.0f);
      float u = static_cast<float>(t.A(0, 0) * lo + t.A(0, 1) * y + t.A(0, 2));
      float v = static_cast<float>(t.A(1, 0) * lo + t.A(1, 1) * y + t.A(1, 2));
      const float du = t.du, dv = t.dv;
      float* s = span_data + 4 * (lo - row_lo);
      int x = lo;
#if defined(__SSE2__)
      // Four pixels at a time: their taps' corners and weights computed
      // together, with the arithmetic of the one-pixel loop below, so that
      // both give the same bits (u and v still step pixel by pixel). The
      // last group may run past the span where the next span begins right
      // after it (and so overwrites what it ran over), or past the row.
      // (Not where an earlier span reaches further: only in a folded mesh.)
      const bool may_run_past = hi >= row_hi && (k + 1 < row_spans.size() ? row_spans[k + 1].lo == hi + 1 : true);
      const int last_start = may_run_past ? hi : hi - 3;
      __m128 alphas = _mm_setzero_ps();
      for (; x <= last_start; x += 4, s += 16) {
        float us[4], vs[4];
        for (int i = 0; i < 4; ++i, u += du, v += dv) us[i] = u, vs[i] = v;
        const Taps4 taps = taps4(_mm_loadu_ps(us), _mm_loadu_ps(vs), fw, fh, image_step / sizeof(float));
        const float* const base = reinterpret_cast<const float*>(image_data);
#if defined(AAM_AVX2_SAMPLING)
        if (with_avx2) {
          sample4x4_avx2(base, taps, s);
        } else
#endif
        {
          sample4<0>(base, taps, s);
          sample4<1>(base, taps, s + 4);
          sample4<2>(base, taps, s + 8);
          sample4<3>(base, taps, s + 12);
        }
        const int in_span = std::min(4, hi - x + 1);
        const __m128 a = _mm_setr_ps(s[3], in_span > 1 ? s[7] : 0.0f, in_span > 2 ? s[11] : 0.0f,
                                     in_span > 3 ? s[15] : 0.0f);
        alphas = _mm_max_ps(a, alphas);  // a NaN alpha (not drawn) leaves the others
      }
      any |= _mm_movemask_ps(_mm_cmpgt_ps(alphas, _mm_setzero_ps())) != 0;
      if (x > hi) x = hi + 1;
#endif
      for (; x <= hi; ++x, u += du, v += dv, s += 4) {
        const BilinearTap b = bilinear_tap(u, v, fw, fh);
        const float* row0 = reinterpret_cast<const float*>(image_data + static_cast<size_t>(b.y0) * image_step);
        const float* row1 = reinterpret_cast<const float*>(image_data + static_cast<size_t>(b.y1) * image_step);
        const float* q00 = row0 + 4 * b.x0;
        const float* q01 = row0 + 4 * b.x1;
        const float* q10 = row1 + 4 * b.x0;
        const float* q11 = row1 + 4 * b.x1;
        const float w00 = (1 - b.fx) * (1 - b.fy), w01 = b.fx * (1 - b.fy), w10 = (1 - b.fx) * b.fy,
                    w11 = b.fx * b.fy;
#if defined(__SSE2__)
        const __m128 sum = _mm_add_ps(_mm_add_ps(_mm_mul_ps(_mm_loadu_ps(q00), _mm_set1_ps(w00)),
                                                 _mm_mul_ps(_mm_loadu_ps(q01), _mm_set1_ps(w01))),
                                      _mm_add_ps(_mm_mul_ps(_mm_loadu_ps(q10), _mm_set1_ps(w10)),
                                                 _mm_mul_ps(_mm_loadu_ps(q11), _mm_set1_ps(w11))));
        _mm_storeu_ps(s, sum);
#else
        for (int ch = 0; ch < 4; ++ch) s[ch] = w00 * q00[ch] + w01 * q01[ch] + w10 * q10[ch] + w11 * q11[ch];
#endif
        any |= s[3] > 0.0f;
      }
      row_hi = std::max(row_hi, hi);
    }
    if (!any) continue;
    put_row(y, row_lo, row_hi, static_cast<const float*>(span_data));
    touched_x0 = std::min(touched_x0, row_lo), touched_x1 = std::max(touched_x1, row_hi);
    touched_y0 = std::min(touched_y0, y), touched_y1 = std::max(touched_y1, y);
  }
  if (touched_x1 < 0) return {};
  return {touched_x0, touched_y0, touched_x1 - touched_x0 + 1, touched_y1 - touched_y0 + 1};
}

}  // namespace

cv::Rect render_frame_image(const TextureFrame& texture_frame, const cv::Mat& frame_image, const Shape& shape,
                            cv::Mat& image, const PixelLayout& layout, cv::Rect clip) {
  check_colour_image(image, layout);
  const cv::Rect whole(0, 0, image.cols, image.rows);
  clip = clip.area() > 0 ? (clip & whole) : whole;
  const int c = layout.channels, r = layout.r, g = layout.g, b = layout.b;
  uint8_t* const data = image.data;
  const size_t step = image.step[0];
  return rasterise(texture_frame, frame_image, shape, clip, [=](int y, int lo, int hi, const float* rgba) {
    uint8_t* px = data + y * step + static_cast<size_t>(lo) * c;
    for (int x = lo; x <= hi; ++x, px += c, rgba += 4) {
      const float a = rgba[3];
      if (!(a > 0.0f)) continue;
      const float keep = 1 - a, gain = a * 255.0f;
#if defined(__SSE2__)
      // The three channels at once, lane by lane the arithmetic and the
      // rounding (to_byte) of the one-channel lines below.
      const __m128 under = _mm_setr_ps(px[r], px[g], px[b], 0.0f);
      int bytes[4];
      to_bytes4(_mm_add_ps(_mm_mul_ps(_mm_set1_ps(gain), _mm_loadu_ps(rgba)), _mm_mul_ps(_mm_set1_ps(keep), under)),
                bytes);
      px[r] = static_cast<uint8_t>(bytes[0]);
      px[g] = static_cast<uint8_t>(bytes[1]);
      px[b] = static_cast<uint8_t>(bytes[2]);
#else
      px[r] = to_byte(gain * rgba[0] + keep * px[r]);
      px[g] = to_byte(gain * rgba[1] + keep * px[g]);
      px[b] = to_byte(gain * rgba[2] + keep * px[b]);
#endif
    }
  });
}

cv::Rect render_frame_image(const TextureFrame& texture_frame, const cv::Mat& frame_image, const Shape& shape,
                            ImageView& view, cv::Rect clip) {
  if (!view.is_yuv()) {
    cv::Mat image = view.packed_mat();
    return render_frame_image(texture_frame, frame_image, shape, image, view.layout, clip);
  }
  const cv::Rect whole = view.bounds();
  clip = clip.area() > 0 ? (clip & whole) : whole;
  // Luma is blended as the face is drawn; chroma samples need the mask over
  // all the pixels they cover, so they are blended once it is drawn.
  if (!shape.allFinite()) return {};
  const cv::Rect box =
      cv::Rect(cv::Point(static_cast<int>(std::floor(shape.col(0).minCoeff())),
                         static_cast<int>(std::floor(shape.col(1).minCoeff()))),
               cv::Point(static_cast<int>(std::ceil(shape.col(0).maxCoeff())) + 1,
                         static_cast<int>(std::ceil(shape.col(1).maxCoeff())) + 1)) &
      clip;
  if (box.empty()) return {};
  YuvFaceBlend blend(view, box);
  const cv::Rect drawn = rasterise(texture_frame, frame_image, shape, box,
                                   [&](int y, int lo, int hi, const float* rgba) { blend.put_row(y, lo, hi, rgba); });
  blend.finish(drawn);
  return drawn;
}

cv::Rect render_texture(const TextureFrame& texture_frame, const float* texture, const Shape& shape, cv::Mat& image,
                        const PixelLayout& layout) {
  cv::Mat frame_image;
  texture_to_frame_image(texture_frame, texture, cv::Mat(), frame_image);
  return render_frame_image(texture_frame, frame_image, shape, image, layout);
}

}  // namespace aam
