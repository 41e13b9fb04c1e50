#include "aam/image_view.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace aam {
namespace {


// The number of pixels of a frame `size` long that sample s of a component
// subsampled by `shift` covers (fewer at an odd size's last sample).
inline int footprint(int s, int shift, int size) { return std::min(size, (s + 1) << shift) - (s << shift); }

void check_view(const ImageView& v) {
  if (v.width < 1 || v.height < 1) throw std::invalid_argument("the frame is empty");
}

}  // namespace

YuvCoefficients::YuvCoefficients(const YuvMatrix& m) : matrix(m) {
  const double kr = m.kr, kb = m.kb, kg = 1 - kr - kb;
  const double sy = m.full_range ? 1.0 : 219.0 / 255.0, sc = m.full_range ? 1.0 : 224.0 / 255.0;
  Eigen::Matrix3d to;
  to << sy * kr, sy * kg, sy * kb,                                   //
      -sc * kr / (2 * (1 - kb)), -sc * kg / (2 * (1 - kb)), sc * 0.5,  //
      sc * 0.5, -sc * kg / (2 * (1 - kr)), -sc * kb / (2 * (1 - kr));
  const Eigen::Matrix3d back = to.inverse();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      to_yuv[i][j] = static_cast<float>(to(i, j));
      to_rgb[i][j] = static_cast<float>(back(i, j));
    }
  offset[0] = m.full_range ? 0.0f : 16.0f;
  offset[1] = offset[2] = 128.0f;
}

ImageView ImageView::packed(uint8_t* data, int width, int height, ptrdiff_t stride, const PixelLayout& layout) {
  if (!data || width < 1 || height < 1) throw std::invalid_argument("the frame is empty");
  if (layout.channels < 1 || layout.channels > 4) throw std::invalid_argument("a packed pixel has 1 to 4 bytes");
  ImageView v;
  v.model = Model::Rgb;
  v.width = width;
  v.height = height;
  v.data = data;
  v.stride = stride;
  v.layout = layout;
  return v;
}

ImageView ImageView::packed(const cv::Mat& image, const PixelLayout& layout) {
  if (image.depth() != CV_8U || image.channels() != layout.channels)
    throw std::invalid_argument("the image does not match its pixel layout");
  return packed(const_cast<uint8_t*>(image.ptr<uint8_t>()), image.cols, image.rows,
                static_cast<ptrdiff_t>(image.step[0]), layout);
}

ImageView ImageView::ycbcr(int width, int height, const ComponentView& y, const ComponentView& cb,
                           const ComponentView& cr, const YuvCoefficients& coefficients) {
  if (width < 1 || height < 1) throw std::invalid_argument("the frame is empty");
  if (!y.data || !cb.data || !cr.data) throw std::invalid_argument("a Y'CbCr frame needs all three components");
  if (y.x_shift || y.y_shift) throw std::invalid_argument("luma cannot be subsampled");
  if (cb.x_shift != cr.x_shift || cb.y_shift != cr.y_shift || cb.x_shift > 1 || cb.y_shift > cb.x_shift)
    throw std::invalid_argument("chroma subsampling must be 4:4:4, 4:2:2 or 4:2:0");
  ImageView v;
  v.model = Model::YCbCr;
  v.width = width;
  v.height = height;
  v.y = y;
  v.cb = cb;
  v.cr = cr;
  v.coefficients = coefficients;
  return v;
}

cv::Mat ImageView::packed_mat() const {
  if (is_yuv()) throw std::logic_error("a Y'CbCr frame has no packed plane");
  return cv::Mat(height, width, CV_8UC(layout.channels), data, static_cast<size_t>(stride));
}

void ImageView::grey_source(cv::Mat& image, PixelLayout& grey_layout) const {
  if (!is_yuv()) {
    image = packed_mat();
    grey_layout = layout;
    return;
  }
  // Only byte 0 of each pixel_stride-byte "pixel" is read.
  image = cv::Mat(height, width, CV_8UC(y.pixel_stride), y.data, static_cast<size_t>(y.row_stride));
  grey_layout = {y.pixel_stride, 0, 0, 0};
}

void rgb_at(const ImageView& v, int x, int y, float rgb[3]) {
  if (!v.is_yuv()) {
    const uint8_t* px = v.data + y * v.stride + static_cast<ptrdiff_t>(x) * v.layout.channels;
    rgb[0] = px[v.layout.r], rgb[1] = px[v.layout.g], rgb[2] = px[v.layout.b];
    return;
  }
  v.coefficients.rgb_of(*v.y.at_pixel(x, y), *v.cb.at_pixel(x, y), *v.cr.at_pixel(x, y), rgb);
}

bool mean_rgb_on_grid(const ImageView& v, const cv::Rect& box, int step, float rgb[3]) {
  if (step < 1) throw std::invalid_argument("a grid's step must be at least 1");
  // The grid's first point inside the frame, on the grid.
  const auto first_on_grid = [step](int from, int lo) { return lo <= from ? from : from + (lo - from + step - 1) / step * step; };
  const int x0 = first_on_grid(box.x, 0), y0 = first_on_grid(box.y, 0);
  const int x1 = std::min(box.br().x, v.width), y1 = std::min(box.br().y, v.height);
  if (x0 >= x1 || y0 >= y1) return false;
  // Sums of bytes, exact; one loop for each kind of frame, chosen once.
  int64_t sum[3] = {0, 0, 0}, n = 0;
  if (!v.is_yuv()) {
    const int c = v.layout.channels, r = v.layout.r, g = v.layout.g, b = v.layout.b;
    for (int y = y0; y < y1; y += step) {
      const uint8_t* row = v.data + y * v.stride;
      for (int x = x0; x < x1; x += step, ++n) {
        const uint8_t* px = row + static_cast<ptrdiff_t>(x) * c;
        sum[0] += px[r], sum[1] += px[g], sum[2] += px[b];
      }
    }
  } else {
    for (int y = y0; y < y1; y += step)
      for (int x = x0; x < x1; x += step, ++n)
        sum[0] += *v.y.at_pixel(x, y), sum[1] += *v.cb.at_pixel(x, y), sum[2] += *v.cr.at_pixel(x, y);
  }
  const float mean[3] = {static_cast<float>(static_cast<double>(sum[0]) / n),
                         static_cast<float>(static_cast<double>(sum[1]) / n),
                         static_cast<float>(static_cast<double>(sum[2]) / n)};
  if (v.is_yuv())
    v.coefficients.rgb_of(mean[0], mean[1], mean[2], rgb);
  else
    std::copy(mean, mean + 3, rgb);
  return true;
}

namespace {

// shrink_to_bgr by OpenCV's vectorised resize and transform, for luma one
// byte per sample and chroma in planes of its own or interleaved Cb Cr (I420,
// YV12, Y42B, Y444, NV12, NV21); false for other layouts (YUY2, UYVY).
bool shrink_planes_to_bgr(const ImageView& v, cv::Rect roi, cv::Size size, cv::Mat& out) {
  if (v.y.pixel_stride != 1) return false;
  const bool planar = v.cb.pixel_stride == 1 && v.cr.pixel_stride == 1;
  const bool interleaved = v.cb.pixel_stride == 2 && v.cr.pixel_stride == 2 && std::abs(v.cr.data - v.cb.data) == 1;
  if (!planar && !interleaved) return false;
  const int xs = v.cb.x_shift, ys = v.cb.y_shift;
  const int cw = (v.width + (1 << xs) - 1) >> xs, ch = (v.height + (1 << ys) - 1) >> ys;
  const cv::Rect croi = cv::Rect(cv::Point(roi.x >> xs, roi.y >> ys),
                                 cv::Point((roi.br().x + (1 << xs) - 1) >> xs, (roi.br().y + (1 << ys) - 1) >> ys)) &
                        cv::Rect(0, 0, cw, ch);
  thread_local cv::Mat luma, chroma[2], ycc;
  const cv::Mat y_plane(v.height, v.width, CV_8UC1, v.y.data, static_cast<size_t>(v.y.row_stride));
  cv::resize(y_plane(roi), luma, size, 0, 0, cv::INTER_AREA);
  if (planar) {
    const cv::Mat cb(ch, cw, CV_8UC1, v.cb.data, static_cast<size_t>(v.cb.row_stride));
    const cv::Mat cr(ch, cw, CV_8UC1, v.cr.data, static_cast<size_t>(v.cr.row_stride));
    cv::resize(cb(croi), chroma[0], size, 0, 0, cv::INTER_LINEAR);
    cv::resize(cr(croi), chroma[1], size, 0, 0, cv::INTER_LINEAR);
    const cv::Mat in[3] = {luma, chroma[0], chroma[1]};
    const int map[6] = {0, 0, 1, 1, 2, 2};
    ycc.create(size, CV_8UC3);
    cv::mixChannels(in, 3, &ycc, 1, map, 3);
  } else {
    const bool cb_first = v.cb.data < v.cr.data;
    const cv::Mat pairs(ch, cw, CV_8UC2, cb_first ? v.cb.data : v.cr.data, static_cast<size_t>(v.cb.row_stride));
    cv::resize(pairs(croi), chroma[0], size, 0, 0, cv::INTER_LINEAR);
    const cv::Mat in[2] = {luma, chroma[0]};
    // Y, then Cb and Cr from the pairs in their order.
    const int map[6] = {0, 0, cb_first ? 1 : 2, 1, cb_first ? 2 : 1, 2};
    ycc.create(size, CV_8UC3);
    cv::mixChannels(in, 2, &ycc, 1, map, 3);
  }
  // b g r = to_rgb · (y cb cr − offset), rows in b g r order.
  const YuvCoefficients& k = v.coefficients;
  cv::Matx34f m;
  for (int row = 0; row < 3; ++row) {
    const int c = 2 - row;
    float shift = 0;
    for (int j = 0; j < 3; ++j) {
      m(row, j) = k.to_rgb[c][j];
      shift -= k.to_rgb[c][j] * k.offset[j];
    }
    m(row, 3) = shift;
  }
  cv::transform(ycc, out, m);
  return true;
}

}  // namespace

void shrink_to_bgr(const ImageView& v, cv::Rect roi, int factor, cv::Mat& out) {
  check_view(v);
  roi &= v.bounds();
  factor = std::max(1, factor);
  const int w = roi.width / factor, h = roi.height / factor;
  if (w < 1 || h < 1) {
    out.release();
    return;
  }
  if (v.is_yuv() && shrink_planes_to_bgr(v, roi, cv::Size(w, h), out)) return;
  out.create(h, w, CV_8UC3);
  const float area = static_cast<float>(factor * factor);
  for (int oy = 0; oy < h; ++oy) {
    uint8_t* dst = out.ptr<uint8_t>(oy);
    const int y0 = roi.y + oy * factor;
    for (int ox = 0; ox < w; ++ox, dst += 3) {
      const int x0 = roi.x + ox * factor;
      float rgb[3];
      if (!v.is_yuv()) {
        float sum[3] = {0, 0, 0};
        for (int dy = 0; dy < factor; ++dy) {
          const uint8_t* px = v.data + (y0 + dy) * v.stride + static_cast<ptrdiff_t>(x0) * v.layout.channels;
          for (int dx = 0; dx < factor; ++dx, px += v.layout.channels)
            sum[0] += px[v.layout.r], sum[1] += px[v.layout.g], sum[2] += px[v.layout.b];
        }
        for (int k = 0; k < 3; ++k) rgb[k] = sum[k] / area;
      } else {
        float luma = 0;
        for (int dy = 0; dy < factor; ++dy) {
          const uint8_t* py = v.y.at_pixel(x0, y0 + dy);
          for (int dx = 0; dx < factor; ++dx, py += v.y.pixel_stride) luma += *py;
        }
        const int cx = x0 + factor / 2, cy = y0 + factor / 2;
        v.coefficients.rgb_of(luma / area, *v.cb.at_pixel(cx, cy), *v.cr.at_pixel(cx, cy), rgb);
      }
      dst[0] = to_byte(rgb[2]), dst[1] = to_byte(rgb[1]), dst[2] = to_byte(rgb[0]);
    }
  }
}

cv::Rect blend_patch(ImageView& v, cv::Point origin, const cv::Mat& patch) {
  check_view(v);
  if (patch.type() != CV_32FC4) throw std::invalid_argument("a patch must be CV_32FC4");
  const cv::Rect area = cv::Rect(origin, patch.size()) & v.bounds();
  if (area.empty()) return {};
  int x0 = INT32_MAX, y0 = INT32_MAX, x1 = -1, y1 = -1;
  auto patch_at = [&](int x, int y) { return patch.ptr<float>(y - origin.y) + 4 * (x - origin.x); };
  if (!v.is_yuv()) {
    const PixelLayout& l = v.layout;
    for (int y = area.y; y < area.br().y; ++y) {
      uint8_t* px = v.data + y * v.stride + static_cast<ptrdiff_t>(area.x) * l.channels;
      const float* p = patch_at(area.x, y);
      for (int x = area.x; x < area.br().x; ++x, px += l.channels, p += 4) {
        const float a = p[3];
        if (!(a > 0.0f)) continue;
        const float keep = 1.0f - a;
        px[l.r] = to_byte(p[0] + keep * px[l.r]);
        px[l.g] = to_byte(p[1] + keep * px[l.g]);
        px[l.b] = to_byte(p[2] + keep * px[l.b]);
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
      }
    }
  } else {
    const YuvCoefficients& k = v.coefficients;
    for (int y = area.y; y < area.br().y; ++y) {
      uint8_t* py = v.y.at_pixel(area.x, y);
      const float* p = patch_at(area.x, y);
      for (int x = area.x; x < area.br().x; ++x, py += v.y.pixel_stride, p += 4) {
        const float a = p[3];
        if (!(a > 0.0f)) continue;
        const float over = a * k.offset[0] + k.to_yuv[0][0] * p[0] + k.to_yuv[0][1] * p[1] + k.to_yuv[0][2] * p[2];
        *py = to_byte(over + (1.0f - a) * *py);
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
      }
    }
    if (x1 < 0) return {};
    // Chroma: each sample blended with the patch's mean over the pixels it covers.
    const int xs = v.cb.x_shift, ys = v.cb.y_shift;
    for (int sy = y0 >> ys; sy <= y1 >> ys; ++sy) {
      const int py0 = std::max(sy << ys, area.y), py1 = std::min((sy + 1) << ys, area.br().y);
      const int rows = footprint(sy, ys, v.height);
      for (int sx = x0 >> xs; sx <= x1 >> xs; ++sx) {
        const int px0 = std::max(sx << xs, area.x), px1 = std::min((sx + 1) << xs, area.br().x);
        float sum[4] = {0, 0, 0, 0};
        for (int yy = py0; yy < py1; ++yy) {
          const float* p = patch_at(px0, yy);
          for (int xx = px0; xx < px1; ++xx, p += 4)
            for (int c = 0; c < 4; ++c) sum[c] += p[c];
        }
        if (!(sum[3] > 0.0f)) continue;
        const float n = static_cast<float>(rows * footprint(sx, xs, v.width));
        const float a = sum[3] / n;
        uint8_t* pcb = v.cb.sample(sx, sy);
        uint8_t* pcr = v.cr.sample(sx, sy);
        const float over_cb = (sum[3] * k.offset[1] + k.to_yuv[1][0] * sum[0] + k.to_yuv[1][1] * sum[1] +
                               k.to_yuv[1][2] * sum[2]) / n;
        const float over_cr = (sum[3] * k.offset[2] + k.to_yuv[2][0] * sum[0] + k.to_yuv[2][1] * sum[1] +
                               k.to_yuv[2][2] * sum[2]) / n;
        *pcb = to_byte(over_cb + (1.0f - a) * *pcb);
        *pcr = to_byte(over_cr + (1.0f - a) * *pcr);
      }
    }
  }
  if (x1 < 0) return {};
  return {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

namespace {
// The chroma sums of the faces drawn on this thread: grows to the largest, then reused.
cv::Mat& thread_chroma_sums() {
  thread_local cv::Mat sums;
  return sums;
}
}  // namespace

YuvFaceBlend::YuvFaceBlend(ImageView& view, const cv::Rect& box)
    : view_(view), x_shift_(view.cb.x_shift), y_shift_(view.cb.y_shift),
      chroma_origin_(box.x >> view.cb.x_shift, box.y >> view.cb.y_shift), sums_(thread_chroma_sums()) {
  if (!view.is_yuv()) throw std::invalid_argument("YuvFaceBlend needs a Y'CbCr frame");
  if (box.empty() || (box & view.bounds()) != box) throw std::invalid_argument("the face's box must lie in the frame");
  const int cols = ((box.br().x - 1) >> x_shift_) - chroma_origin_.x + 1;
  const int rows = ((box.br().y - 1) >> y_shift_) - chroma_origin_.y + 1;
  sums_.create(rows, cols, CV_32FC4);
  sums_.setTo(cv::Scalar::all(0));
}

void YuvFaceBlend::finish(const cv::Rect& drawn) {
  if (drawn.empty()) return;
  // The coefficients, pointers and steps in locals: the byte writes below
  // could alias them, and they would be read again for every sample.
  const YuvCoefficients& k = view_.coefficients;
  const float cb_off = k.offset[1], cb0 = k.to_yuv[1][0], cb1 = k.to_yuv[1][1], cb2 = k.to_yuv[1][2];
  const float cr_off = k.offset[2], cr0 = k.to_yuv[2][0], cr1 = k.to_yuv[2][1], cr2 = k.to_yuv[2][2];
  const int x_shift = x_shift_, y_shift = y_shift_, width = view_.width, height = view_.height;
  const ComponentView cb = view_.cb, cr = view_.cr;
  const int sx0 = drawn.x >> x_shift, sx1 = (drawn.br().x - 1) >> x_shift;
  // Each sample blended with the face's mean over the pixels it covers.
  for (int sy = drawn.y >> y_shift; sy <= (drawn.br().y - 1) >> y_shift; ++sy) {
    const int rows = footprint(sy, y_shift, height);
    const float* sum = sums_.ptr<float>(sy - chroma_origin_.y) + 4 * (sx0 - chroma_origin_.x);
    uint8_t* pcb = cb.sample(sx0, sy);
    uint8_t* pcr = cr.sample(sx0, sy);
    int sx = sx0;
#if defined(__SSE2__)
    // Four samples at a time, lane by lane the arithmetic of the loop below
    // (the same products, sums and divisions in the same order: the same
    // bytes), for the divisions' sake: one for four samples.
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    const int cb_step = cb.pixel_stride, cr_step = cr.pixel_stride;
    for (; sx + 3 <= sx1; sx += 4, sum += 16, pcb += 4 * cb_step, pcr += 4 * cr_step) {
      __m128 r = _mm_loadu_ps(sum), g = _mm_loadu_ps(sum + 4), b = _mm_loadu_ps(sum + 8), a_sum = _mm_loadu_ps(sum + 12);
      _MM_TRANSPOSE4_PS(r, g, b, a_sum);
      const int put = _mm_movemask_ps(_mm_cmpgt_ps(a_sum, zero));
      if (put == 0) continue;
      const __m128 n = _mm_cvtepi32_ps(_mm_setr_epi32(
          rows * footprint(sx, x_shift, width), rows * footprint(sx + 1, x_shift, width),
          rows * footprint(sx + 2, x_shift, width), rows * footprint(sx + 3, x_shift, width)));
      const __m128 keep = _mm_sub_ps(one, _mm_div_ps(a_sum, n));
      const auto blend = [&](float off, float k0, float k1, float k2, uint8_t* under, int step) {
        __m128 over = _mm_add_ps(_mm_mul_ps(a_sum, _mm_set1_ps(off)), _mm_mul_ps(_mm_set1_ps(k0), r));
        over = _mm_add_ps(over, _mm_mul_ps(_mm_set1_ps(k1), g));
        over = _mm_div_ps(_mm_add_ps(over, _mm_mul_ps(_mm_set1_ps(k2), b)), n);
        const __m128 was = _mm_setr_ps(under[0], under[step], under[2 * step], under[3 * step]);
        int bytes[4];
        to_bytes4(_mm_add_ps(over, _mm_mul_ps(keep, was)), bytes);
        for (int i = 0; i < 4; ++i)
          if (put & (1 << i)) under[i * step] = static_cast<uint8_t>(bytes[i]);
      };
      blend(cb_off, cb0, cb1, cb2, pcb, cb_step);
      blend(cr_off, cr0, cr1, cr2, pcr, cr_step);
    }
#endif
    for (; sx <= sx1; ++sx, sum += 4, pcb += cb.pixel_stride, pcr += cr.pixel_stride) {
      if (!(sum[3] > 0.0f)) continue;
      const float n = static_cast<float>(rows * footprint(sx, x_shift, width));
      const float a = sum[3] / n;
      const float over_cb = (sum[3] * cb_off + cb0 * sum[0] + cb1 * sum[1] + cb2 * sum[2]) / n;
      const float over_cr = (sum[3] * cr_off + cr0 * sum[0] + cr1 * sum[1] + cr2 * sum[2]) / n;
      *pcb = to_byte(over_cb + (1.0f - a) * *pcb);
      *pcr = to_byte(over_cr + (1.0f - a) * *pcr);
    }
  }
}

void read_rgb(const ImageView& v, cv::Rect roi, cv::Mat& rgb) {
  check_view(v);
  roi &= v.bounds();
  rgb.create(roi.size(), CV_8UC3);
  for (int y = 0; y < roi.height; ++y) {
    uint8_t* dst = rgb.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x, dst += 3) {
      float c[3];
      rgb_at(v, roi.x + x, roi.y + y, c);
      dst[0] = to_byte(c[0]), dst[1] = to_byte(c[1]), dst[2] = to_byte(c[2]);
    }
  }
}

bool FormattedImage::matches(const ImageView& v) const {
  if (planes[0].rows != v.height || planes[0].cols != v.width || model != v.model) return false;
  if (!v.is_yuv()) return layout == v.layout;
  return matrix == v.coefficients.matrix && x_shift == v.cb.x_shift && y_shift == v.cb.y_shift;
}

void format_like(const cv::Mat& bgr, const ImageView& v, FormattedImage& out) {
  if (bgr.type() != CV_8UC3 || bgr.cols != v.width || bgr.rows != v.height)
    throw std::invalid_argument("the image to format is not a BGR image of the frame's size");
  out.model = v.model;
  if (!v.is_yuv()) {
    out.layout = v.layout;
    out.planes[0].create(bgr.size(), CV_8UC(v.layout.channels));
    out.planes[0].setTo(cv::Scalar::all(0));
    const int order[] = {0, v.layout.b, 1, v.layout.g, 2, v.layout.r};
    cv::mixChannels(&bgr, 1, &out.planes[0], 1, order, 3);
    return;
  }
  out.matrix = v.coefficients.matrix;
  out.x_shift = v.cb.x_shift;
  out.y_shift = v.cb.y_shift;
  const YuvCoefficients& k = v.coefficients;
  out.planes[0].create(bgr.size(), CV_8UC1);
  const int cw = (v.width + (1 << out.x_shift) - 1) >> out.x_shift;
  const int ch = (v.height + (1 << out.y_shift) - 1) >> out.y_shift;
  out.planes[1].create(ch, cw, CV_8UC1);
  out.planes[2].create(ch, cw, CV_8UC1);
  for (int y = 0; y < v.height; ++y) {
    const uint8_t* src = bgr.ptr<uint8_t>(y);
    uint8_t* dst = out.planes[0].ptr<uint8_t>(y);
    for (int x = 0; x < v.width; ++x, src += 3) {
      const float rgb[3] = {static_cast<float>(src[2]), static_cast<float>(src[1]), static_cast<float>(src[0])};
      float yuv[3];
      k.yuv_of(rgb, yuv);
      dst[x] = to_byte(yuv[0]);
    }
  }
  // Chroma of the mean colour over each sample's pixels.
  for (int sy = 0; sy < ch; ++sy)
    for (int sx = 0; sx < cw; ++sx) {
      float rgb[3] = {0, 0, 0};
      int n = 0;
      for (int y = sy << out.y_shift; y < std::min(v.height, (sy + 1) << out.y_shift); ++y)
        for (int x = sx << out.x_shift; x < std::min(v.width, (sx + 1) << out.x_shift); ++x, ++n) {
          const uint8_t* src = bgr.ptr<uint8_t>(y) + 3 * x;
          rgb[0] += src[2], rgb[1] += src[1], rgb[2] += src[0];
        }
      for (float& c : rgb) c /= static_cast<float>(n);
      float yuv[3];
      k.yuv_of(rgb, yuv);
      out.planes[1].at<uint8_t>(sy, sx) = to_byte(yuv[1]);
      out.planes[2].at<uint8_t>(sy, sx) = to_byte(yuv[2]);
    }
}

void copy_into(const FormattedImage& image, ImageView& v) {
  if (!image.matches(v)) throw std::invalid_argument("the formatted image is not in the frame's format");
  if (!v.is_yuv()) {
    const PixelLayout& l = v.layout;
    for (int y = 0; y < v.height; ++y) {
      const uint8_t* src = image.planes[0].ptr<uint8_t>(y);
      uint8_t* px = v.data + y * v.stride;
      for (int x = 0; x < v.width; ++x, src += l.channels, px += l.channels)
        px[l.r] = src[l.r], px[l.g] = src[l.g], px[l.b] = src[l.b];
    }
    return;
  }
  const ComponentView* comps[3] = {&v.y, &v.cb, &v.cr};
  for (int c = 0; c < 3; ++c) {
    const cv::Mat& plane = image.planes[c];
    const ComponentView& comp = *comps[c];
    for (int sy = 0; sy < plane.rows; ++sy) {
      const uint8_t* src = plane.ptr<uint8_t>(sy);
      uint8_t* dst = comp.sample(0, sy);
      if (comp.pixel_stride == 1) {
        std::copy(src, src + plane.cols, dst);
        continue;
      }
      for (int sx = 0; sx < plane.cols; ++sx, dst += comp.pixel_stride) *dst = src[sx];
    }
  }
}

}  // namespace aam
