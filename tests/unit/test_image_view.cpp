// Frames of every format as the core sees them (ImageView): the Y'CbCr
// matrix, the luma read as grey, chroma at the mask's edge, bytes outside
// what is written, and a face composited in I420 against the same face
// composited in RGB.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "aam/compositor.h"
#include "aam/fitter.h"
#include "aam/conceal.h"
#include "aam/image_view.h"
#include "aam/transfer.h"
#include "aam/warp.h"
#include "aam/working_image.h"
#include "test_support.h"

using namespace aam;

namespace {

// An I420 frame in one buffer with padded rows: the luma rows `stride`
// bytes apart, the chroma rows stride / 2, every byte first set to `fill`.
struct I420Frame {
  int width, height, stride, chroma_stride, chroma_width, chroma_height;
  std::vector<uint8_t> bytes;
  I420Frame(int w, int h, int padding, uint8_t fill)
      : width(w), height(h), stride(w + padding), chroma_stride((w + padding + 1) / 2 + 3),
        chroma_width((w + 1) / 2), chroma_height((h + 1) / 2) {
    bytes.assign(static_cast<size_t>(stride) * h + 2 * static_cast<size_t>(chroma_stride) * chroma_height, fill);
  }
  uint8_t* y(int x, int r) { return bytes.data() + static_cast<size_t>(r) * stride + x; }
  uint8_t* cb(int x, int r) { return bytes.data() + static_cast<size_t>(stride) * height + r * chroma_stride + x; }
  uint8_t* cr(int x, int r) { return cb(x, r) + static_cast<size_t>(chroma_stride) * chroma_height; }
  void fill(uint8_t luma, uint8_t blue, uint8_t red) {
    for (int r = 0; r < height; ++r)
      for (int x = 0; x < width; ++x) *y(x, r) = luma;
    for (int r = 0; r < chroma_height; ++r)
      for (int x = 0; x < chroma_width; ++x) *cb(x, r) = blue, *cr(x, r) = red;
  }
  ImageView view(const YuvMatrix& m = YuvMatrix::bt601()) {
    const ComponentView luma{y(0, 0), 1, stride, 0, 0};
    const ComponentView b{cb(0, 0), 1, chroma_stride, 1, 1}, r{cr(0, 0), 1, chroma_stride, 1, 1};
    return ImageView::ycbcr(width, height, luma, b, r, YuvCoefficients(m));
  }
};

}  // namespace

TEST(YuvMatrix, StudioAndFullRangeBt601AndBt709) {
  const YuvCoefficients studio(YuvMatrix::bt601());
  float yuv[3];
  const float white[3] = {255, 255, 255}, black[3] = {0, 0, 0}, red[3] = {255, 0, 0};
  studio.yuv_of(white, yuv);
  EXPECT_NEAR(yuv[0], 235, 1e-3);
  EXPECT_NEAR(yuv[1], 128, 1e-3);
  EXPECT_NEAR(yuv[2], 128, 1e-3);
  studio.yuv_of(black, yuv);
  EXPECT_NEAR(yuv[0], 16, 1e-3);
  studio.yuv_of(red, yuv);
  EXPECT_NEAR(yuv[0], 16 + 219 * 0.299, 1e-3);
  EXPECT_NEAR(yuv[2], 240, 1e-3);  // red is Cr's top
  for (const YuvMatrix& m : {YuvMatrix::bt601(), YuvMatrix::bt601(true), YuvMatrix::bt709(), YuvMatrix::bt709(true)}) {
    const YuvCoefficients k(m);
    const float rgb[3] = {200, 120, 40};
    float back[3];
    k.yuv_of(rgb, yuv);
    k.rgb_of(yuv[0], yuv[1], yuv[2], back);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(back[c], rgb[c], 1e-3);
  }
  const YuvCoefficients full(YuvMatrix::bt709(true));
  full.yuv_of(white, yuv);
  EXPECT_NEAR(yuv[0], 255, 1e-3);
}

// On Y'CbCr the fitter's grey is the luma plane as it is: no conversion.
TEST(ImageView, GreyIsTheLumaPlane) {
  I420Frame f(33, 17, 5, 0);
  for (int r = 0; r < f.height; ++r)
    for (int x = 0; x < f.width; ++x) *f.y(x, r) = static_cast<uint8_t>(7 * x + 3 * r);
  const ImageView v = f.view();
  cv::Mat grey;
  PixelLayout layout;
  v.grey_source(grey, layout);
  cv::Mat shrunk;
  shrink_to_grey(grey, layout, cv::Rect(0, 0, f.width, f.height), 1, shrunk);
  for (int r = 0; r < f.height; ++r)
    for (int x = 0; x < f.width; ++x) ASSERT_EQ(shrunk.at<uint8_t>(r, x), *f.y(x, r));
  // YUY2: luma every other byte.
  std::vector<uint8_t> yuy2(2 * 8 * 4);
  for (size_t i = 0; i < yuy2.size(); ++i) yuy2[i] = static_cast<uint8_t>(i);
  const ImageView packed = ImageView::ycbcr(8, 4, ComponentView{yuy2.data(), 2, 16, 0, 0},
                                            ComponentView{yuy2.data() + 1, 4, 16, 1, 0},
                                            ComponentView{yuy2.data() + 3, 4, 16, 1, 0}, YuvCoefficients());
  packed.grey_source(grey, layout);
  shrink_to_grey(grey, layout, cv::Rect(0, 0, 8, 4), 1, shrunk);
  for (int r = 0; r < 4; ++r)
    for (int x = 0; x < 8; ++x) ASSERT_EQ(shrunk.at<uint8_t>(r, x), yuy2[16 * r + 2 * x]);
}

// The tracker's grey image of packed RGB pixels is each block's mean of
// grey_level, whatever the byte order: the element's packed layouts (each
// compiled on its own), one no format has (the general loop) and grey bytes
// (luma; halved by a loop of its own), over a region at odd offsets, at the
// shrink factors tracking uses.
TEST(ShrinkToGrey, IsTheBlockMeanOfTheGreyLevelInEveryByteOrder) {
  const PixelLayout layouts[] = {{3, 2, 1, 0}, {3, 0, 1, 2}, {4, 2, 1, 0}, {4, 0, 1, 2},
                                 {4, 1, 2, 3}, {4, 3, 2, 1}, {4, 2, 0, 3}, PixelLayout::grey()};
  cv::RNG rng(7);
  for (const PixelLayout& layout : layouts) {
    cv::Mat image(37, 53, CV_8UC(layout.channels));
    rng.fill(image, cv::RNG::UNIFORM, 0, 256);
    const cv::Rect roi(3, 5, 47, 29);
    for (int factor : {1, 2, 3, 4, 5}) {
      cv::Mat grey;
      shrink_to_grey(image, layout, roi, factor, grey);
      ASSERT_EQ(grey.size(), cv::Size(roi.width / factor, roi.height / factor));
      for (int y = 0; y < grey.rows; ++y)
        for (int x = 0; x < grey.cols; ++x) {
          int sum = 0;
          for (int dy = 0; dy < factor; ++dy)
            for (int dx = 0; dx < factor; ++dx) {
              const uint8_t* px = image.ptr<uint8_t>(roi.y + y * factor + dy) + (roi.x + x * factor + dx) * layout.channels;
              sum += grey_level(px[layout.r], px[layout.g], px[layout.b]);
            }
          const int area = factor * factor;
          ASSERT_EQ(grey.at<uint8_t>(y, x), (sum + area / 2) / area)
              << "layout " << layout.channels << "/" << layout.r << layout.g << layout.b << ", factor " << factor
              << ", at (" << x << ", " << y << ")";
        }
    }
  }
}

// A chroma sample is blended with the patch averaged over the four pixels it
// covers; luma per pixel; nothing else is written, padding included.
TEST(BlendPatch, ChromaAtTheEdgeIsTheMeanOverItsPixels) {
  I420Frame f(9, 7, 3, 0xa5);
  f.fill(100, 128, 128);
  const std::vector<uint8_t> before = f.bytes;
  ImageView v = f.view();
  // One opaque red pixel at (3, 3): its chroma sample (1, 1) covers (2-3, 2-3).
  cv::Mat patch(3, 3, CV_32FC4, cv::Scalar::all(0));
  patch.at<cv::Vec4f>(1, 1) = cv::Vec4f(255, 0, 0, 1);
  const cv::Rect written = blend_patch(v, cv::Point(2, 2), patch);
  EXPECT_EQ(written, cv::Rect(3, 3, 1, 1));
  float red_yuv[3];
  const float red[3] = {255, 0, 0};
  v.coefficients.yuv_of(red, red_yuv);
  EXPECT_EQ(*f.y(3, 3), static_cast<int>(std::lround(red_yuv[0])));
  EXPECT_EQ(*f.cb(1, 1), static_cast<int>(std::lround(128 + (red_yuv[1] - 128) / 4)));
  EXPECT_EQ(*f.cr(1, 1), static_cast<int>(std::lround(128 + (red_yuv[2] - 128) / 4)));
  int changed = 0;
  for (size_t i = 0; i < before.size(); ++i) changed += before[i] != f.bytes[i];
  EXPECT_EQ(changed, 3) << "one luma and two chroma samples";

  // At an odd size the last chroma sample covers fewer pixels: (8, 6) alone.
  cv::Mat corner(1, 1, CV_32FC4, cv::Scalar(255, 0, 0, 1));
  blend_patch(v, cv::Point(8, 6), corner);
  EXPECT_EQ(*f.cr(4, 3), static_cast<int>(std::lround(red_yuv[2])));
}

// A face's rows blended as they are drawn, four pixels at a time and the
// chroma samples four at a time at the end, give the same bytes as every
// pixel put on its own and every chroma column finished on its own (the
// one-at-a-time paths), on spans of every length and alphas of every kind.
TEST(YuvFaceBlend, FourAtATimeBlendsAsOneAtATime) {
  // Large enough that a sum taken in another order would show in some
  // rounded byte (a last-bit difference moves a byte once in some 10^5).
  const int w = 1283, h = 723;
  I420Frame whole(w, h, 3, 0), single(w, h, 3, 0);
  cv::RNG rng(11);
  for (uint8_t& b : whole.bytes) b = static_cast<uint8_t>(rng.uniform(0, 256));
  single.bytes = whole.bytes;
  const std::vector<uint8_t> before = whole.bytes;
  const cv::Rect box(1, 0, w - 2, h);
  std::vector<RowSpan> spans;
  for (int y = 0; y < box.height; ++y) spans.push_back({y, 1 + y % 5, box.br().x - 1 - y % 7});
  cv::Mat rgba(box.height, box.width, CV_32FC4);
  for (int y = 0; y < rgba.rows; ++y)
    for (int x = 0; x < rgba.cols; ++x)
      rgba.at<cv::Vec4f>(y, x) = cv::Vec4f(rng.uniform(0.0f, 1.0f), rng.uniform(0.0f, 1.0f), rng.uniform(0.0f, 1.0f),
                                           x % 7 == 3 ? 0.0f : rng.uniform(0.0f, 1.0f));
  {
    ImageView v = whole.view();
    YuvFaceBlend blend(v, box);
    for (const RowSpan& r : spans) blend.put_row(r.y, r.x0, r.x1, rgba.ptr<float>(r.y));
    blend.finish(box);
  }
  {
    ImageView v = single.view();
    YuvFaceBlend blend(v, box);
    for (const RowSpan& r : spans)
      for (int x = r.x0; x <= r.x1; ++x) blend.put_row(r.y, x, x, rgba.ptr<float>(r.y) + 4 * (x - r.x0));
    for (int x = box.x; x < box.br().x; x += 2) blend.finish(cv::Rect(x, box.y, 1, box.height));
  }
  size_t changed = 0, differing = 0;
  for (size_t i = 0; i < before.size(); ++i) {
    differing += whole.bytes[i] != single.bytes[i];
    changed += whole.bytes[i] != before[i];
  }
  EXPECT_EQ(differing, 0u);
  EXPECT_GT(changed, before.size() / 2) << "the face was blended";
}

// The synthesised face composited into an I420 frame matches the face
// composited into the same frame in RGB, within rounding: luma per pixel,
// chroma against the RGB result averaged over each sample's pixels.
TEST(Compositor, I420MatchesRgbWithinRounding) {
  const auto source = testing_support::shipped_model("generic-ibug68.aam");
  const auto target = testing_support::shipped_model("franck-ibug68.aam");
  const int w = 321, h = 241;
  // A head: the source's mean face, rendered over a warm background.
  FitState pose;
  pose.pose.scale = 55;
  pose.pose.translation << 160, 120;
  pose.params = Eigen::VectorXd::Zero(source->shape.modes());
  const Shape head = shape_in_image(*source, pose);
  cv::Mat bgr(h, w, CV_8UC3, cv::Scalar(90, 120, 150));
  render_texture(*source->texture_frame, source->texture.mean.data(), head, bgr, PixelLayout::bgr());

  I420Frame yuv(w, h, 7, 0xa5);
  ImageView view = yuv.view();
  FormattedImage formatted;
  format_like(bgr, view, formatted);
  copy_into(formatted, view);
  const std::vector<uint8_t> before = yuv.bytes;
  // The RGB frame is the I420 one, seen in RGB.
  cv::Mat rgb_frame(h, w, CV_8UC3);
  read_rgb(view, view.bounds(), rgb_frame);

  const Eigen::VectorXd weights = checked_weights(*target->scheme, target->scheme->default_weights);
  // The target's mean face, as the transfer synthesises it for a neutral source.
  Shape synth_shape;
  Eigen::VectorXf synth_texture;
  TransferMatrix(source, target, 0.6).synthesise(Eigen::VectorXd::Zero(source->appearance_modes()), synth_shape,
                                                 synth_texture);
  Compositor in_yuv(target), in_rgb(target);
  CompositeState state;
  const cv::Rect a = in_yuv.draw(synth_shape, synth_texture, head, weights, view, state);
  const cv::Rect b = in_rgb.draw(synth_shape, synth_texture, head, weights, rgb_frame, PixelLayout::rgb());
  ASSERT_GT(a.area(), 1000);
  EXPECT_EQ(a, b);

  const YuvCoefficients& k = view.coefficients;
  int worst_luma = 0, worst_chroma = 0, changed_luma = 0;
  for (int r = 0; r < h; ++r)
    for (int x = 0; x < w; ++x) {
      const uint8_t* p = rgb_frame.ptr<uint8_t>(r) + 3 * x;
      const float rgb[3] = {static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2])};
      float expected[3];
      k.yuv_of(rgb, expected);
      worst_luma = std::max(worst_luma, static_cast<int>(std::abs(*yuv.y(x, r) - expected[0]) + 0.5f));
      changed_luma += *yuv.y(x, r) != before[static_cast<size_t>(r) * yuv.stride + x];
      if (!a.contains(cv::Point(x, r))) {
        ASSERT_EQ(*yuv.y(x, r), before[static_cast<size_t>(r) * yuv.stride + x]);
      }
    }
  for (int r = 0; r < yuv.chroma_height; ++r)
    for (int x = 0; x < yuv.chroma_width; ++x) {
      float mean[3] = {0, 0, 0};
      int n = 0;
      for (int yy = 2 * r; yy < std::min(h, 2 * r + 2); ++yy)
        for (int xx = 2 * x; xx < std::min(w, 2 * x + 2); ++xx, ++n)
          for (int c = 0; c < 3; ++c) mean[c] += rgb_frame.ptr<uint8_t>(yy)[3 * xx + c];
      for (float& m : mean) m /= static_cast<float>(n);
      float expected[3];
      k.yuv_of(mean, expected);
      worst_chroma = std::max({worst_chroma, static_cast<int>(std::abs(*yuv.cb(x, r) - expected[1]) + 0.5f),
                               static_cast<int>(std::abs(*yuv.cr(x, r) - expected[2]) + 0.5f)});
    }
  EXPECT_GT(changed_luma, a.area() / 3);
  // RGB rounds each channel to a byte before it is seen as Y'CbCr here: a level or two.
  EXPECT_LE(worst_luma, 2);
  EXPECT_LE(worst_chroma, 2);
  // Padding bytes (after each row of every plane) are never written.
  for (int r = 0; r < h; ++r)
    for (int x = w; x < yuv.stride; ++x) ASSERT_EQ(*yuv.y(x, r), 0xa5);
}

// The detector's shrunk BGR copy of a Y'CbCr frame (planar, and with Cb and
// Cr interleaved either way) is the frame seen in RGB, shrunk.
TEST(ShrinkToBgr, MatchesTheFrameSeenInRgb) {
  I420Frame f(641, 479, 9, 0);
  for (int r = 0; r < f.height; ++r)
    for (int x = 0; x < f.width; ++x) *f.y(x, r) = static_cast<uint8_t>(40 + (x * 150) / f.width + (r % 40));
  for (int r = 0; r < f.chroma_height; ++r)
    for (int x = 0; x < f.chroma_width; ++x)
      *f.cb(x, r) = static_cast<uint8_t>(100 + (x * 60) / f.chroma_width), *f.cr(x, r) = static_cast<uint8_t>(150 - r / 8);
  const ImageView planar = f.view();
  // The same chroma interleaved, Cb first (NV12) and Cr first (NV21).
  std::vector<uint8_t> pairs(static_cast<size_t>(2 * f.chroma_width) * f.chroma_height);
  for (int r = 0; r < f.chroma_height; ++r)
    for (int x = 0; x < f.chroma_width; ++x) {
      pairs[2 * (r * f.chroma_width + x)] = *f.cb(x, r);
      pairs[2 * (r * f.chroma_width + x) + 1] = *f.cr(x, r);
    }
  const ComponentView luma{f.y(0, 0), 1, f.stride, 0, 0};
  const ImageView nv12 = ImageView::ycbcr(f.width, f.height, luma, ComponentView{pairs.data(), 2, 2 * f.chroma_width, 1, 1},
                                          ComponentView{pairs.data() + 1, 2, 2 * f.chroma_width, 1, 1},
                                          planar.coefficients);
  const ImageView nv21_swapped = ImageView::ycbcr(f.width, f.height, luma,
                                                  ComponentView{pairs.data() + 1, 2, 2 * f.chroma_width, 1, 1},
                                                  ComponentView{pairs.data(), 2, 2 * f.chroma_width, 1, 1},
                                                  planar.coefficients);
  cv::Mat rgb, expected;
  read_rgb(planar, planar.bounds(), rgb);
  cv::cvtColor(rgb, rgb, cv::COLOR_RGB2BGR);
  const cv::Rect roi(13, 7, 600, 450);
  cv::resize(rgb(roi), expected, cv::Size(300, 225), 0, 0, cv::INTER_AREA);
  for (const ImageView* v : {&planar, &nv12}) {
    cv::Mat out;
    shrink_to_bgr(*v, roi, 2, out);
    ASSERT_EQ(out.size(), expected.size());
    cv::Mat diff;
    cv::absdiff(out, expected, diff);
    EXPECT_LT(cv::mean(diff)[0] + cv::mean(diff)[1] + cv::mean(diff)[2], 6.0);
  }
  // Cb and Cr swapped: the picture's colours are not the same.
  cv::Mat out, diff;
  shrink_to_bgr(nv21_swapped, roi, 2, out);
  cv::absdiff(out, expected, diff);
  EXPECT_GT(cv::mean(diff)[0] + cv::mean(diff)[2], 20.0);
}

// Hiding a swapped face's surroundings on I420 of an odd size with padded
// rows: the face inside its outline, everything outside the oval's box and
// every padding byte keep their bytes; the forehead loses its detail.
TEST(ConcealAround, OnI420KeepsTheFaceAndAllOutsideByteForByte) {
  I420Frame f(161, 121, 7, 0);
  cv::RNG rng(3);
  for (auto& b : f.bytes) b = static_cast<uint8_t>(rng.uniform(40, 216));
  const std::vector<uint8_t> before = f.bytes;
  const cv::Rect face(60, 50, 40, 50);
  std::vector<cv::Point2f> landmarks;
  for (int i = 0; i < 20; ++i) {
    const double t = 2 * M_PI * i / 20;
    landmarks.emplace_back(static_cast<float>(80 + 20 * std::cos(t)), static_cast<float>(75 + 25 * std::sin(t)));
  }
  ImageView view = f.view();
  const cv::Rect area = Concealer().conceal_around(view, face, landmarks, ConcealMode::Blur);
  ASSERT_FALSE(area.empty());
  ASSERT_EQ(area & view.bounds(), area);
  // Every byte that changed is a luma pixel in the area or a chroma sample
  // covering one; the middle of the face is not among them.
  const uint8_t* base = f.bytes.data();
  int changed_luma = 0;
  for (size_t i = 0; i < f.bytes.size(); ++i) {
    if (f.bytes[i] == before[i]) continue;
    const uint8_t* p = base + i;
    if (p < f.cb(0, 0)) {
      const int r = static_cast<int>(i) / f.stride, x = static_cast<int>(i) % f.stride;
      ASSERT_LT(x, f.width) << "a padding byte of row " << r;
      ASSERT_TRUE(area.contains(cv::Point(x, r))) << x << "," << r;
      ASSERT_GE(std::hypot((x - 80) / 20.0, (r - 75) / 25.0), 0.6) << "the middle of the face " << x << "," << r;
      ++changed_luma;
    } else {
      const size_t chroma = static_cast<size_t>(p - f.cb(0, 0)) % (static_cast<size_t>(f.chroma_stride) * f.chroma_height);
      const int r = static_cast<int>(chroma) / f.chroma_stride, x = static_cast<int>(chroma) % f.chroma_stride;
      ASSERT_LT(x, f.chroma_width) << "a padding byte of chroma row " << r;
      ASSERT_TRUE((cv::Rect(2 * x, 2 * r, 2, 2) & area).area() > 0) << "chroma " << x << "," << r;
    }
  }
  EXPECT_GT(changed_luma, area.area() / 4);
  // The forehead above the brows: its luma no longer varies much.
  double spread_before = 0, spread_after = 0;
  for (int r = 36; r < 46; ++r)
    for (int x = 72; x < 88; ++x) {
      spread_before += std::abs(before[static_cast<size_t>(r) * f.stride + x] - before[static_cast<size_t>(r) * f.stride + x + 1]);
      spread_after += std::abs(*f.y(x, r) - *f.y(x + 1, r));
    }
  EXPECT_LT(spread_after, 0.3 * spread_before);
}

// Concealing a face that is not swapped, on I420 of an odd size with padded
// rows: the bytes that change are the area's (luma, and chroma samples over
// it), padding never; the face's detail is gone and its tone stays.
TEST(Conceal, OnI420HidesTheAreaKeepsItsToneAndWritesNothingElse) {
  I420Frame f(161, 121, 7, 0);
  cv::RNG rng(11);
  // A mid-grey, slightly warm picture with fine luma detail.
  for (int r = 0; r < f.height; ++r)
    for (int x = 0; x < f.width; ++x) *f.y(x, r) = static_cast<uint8_t>(rng.uniform(60, 200));
  for (int r = 0; r < f.chroma_height; ++r)
    for (int x = 0; x < f.chroma_width; ++x) *f.cb(x, r) = 110, *f.cr(x, r) = 150;
  const std::vector<uint8_t> before = f.bytes;
  const cv::Rect face(50, 40, 48, 56);
  for (ConcealMode mode : {ConcealMode::Blur, ConcealMode::Pixelate}) {
    SCOPED_TRACE(conceal_name(mode));
    f.bytes = before;
    ImageView view = f.view();
    const cv::Rect area = Concealer().conceal(view, face, mode);
    ASSERT_EQ(area, conceal_area(face, view.size()));
    const uint8_t* base = f.bytes.data();
    double sum_before = 0, sum_after = 0, spread_before = 0, spread_after = 0;
    for (size_t i = 0; i < f.bytes.size(); ++i) {
      const uint8_t* p = base + i;
      if (p < f.cb(0, 0)) {
        const int r = static_cast<int>(i) / f.stride, x = static_cast<int>(i) % f.stride;
        if (f.bytes[i] != before[i]) {
          ASSERT_LT(x, f.width) << "a padding byte of row " << r;
          ASSERT_TRUE(area.contains(cv::Point(x, r))) << x << "," << r;
        }
        if (x < f.width && face.contains(cv::Point(x, r))) {
          sum_before += before[i], sum_after += f.bytes[i];
          if (face.contains(cv::Point(x + 1, r))) {
            spread_before += std::abs(before[i] - before[i + 1]);
            spread_after += std::abs(f.bytes[i] - f.bytes[i + 1]);
          }
        }
      } else if (f.bytes[i] != before[i]) {
        const size_t chroma = static_cast<size_t>(p - f.cb(0, 0)) % (static_cast<size_t>(f.chroma_stride) * f.chroma_height);
        const int r = static_cast<int>(chroma) / f.chroma_stride, x = static_cast<int>(chroma) % f.chroma_stride;
        ASSERT_LT(x, f.chroma_width) << "a padding byte of chroma row " << r;
        ASSERT_TRUE((cv::Rect(2 * x, 2 * r, 2, 2) & area).area() > 0) << "chroma " << x << "," << r;
      }
    }
    EXPECT_LT(spread_after, 0.15 * spread_before) << "the face keeps no fine detail";
    EXPECT_NEAR(sum_after / face.area(), sum_before / face.area(), 4.0) << "its brightness stays";
    EXPECT_NEAR(*f.cb(face.x / 2 + 12, face.y / 2 + 14), 110, 3) << "and its tint";
    EXPECT_NEAR(*f.cr(face.x / 2 + 12, face.y / 2 + 14), 150, 3);
  }
}

// The colour under a face's sample box, as colour matching pairs it: on
// I420 of an odd size with padded rows it is the mean of the colours the
// grid's pixels have (rgb_at), a box reaching past the frame takes only its
// part inside, on the same grid, and one wholly outside says so.
TEST(MeanRgbOnGrid, IsTheMeanOfTheGridsColoursInsideTheFrame) {
  I420Frame f(41, 31, 7, 0);
  for (int r = 0; r < f.height; ++r)
    for (int x = 0; x < f.width; ++x) *f.y(x, r) = static_cast<uint8_t>(30 + 5 * x + r);
  for (int r = 0; r < f.chroma_height; ++r)
    for (int x = 0; x < f.chroma_width; ++x)
      *f.cb(x, r) = static_cast<uint8_t>(90 + 3 * x), *f.cr(x, r) = static_cast<uint8_t>(170 - 2 * r);
  const ImageView v = f.view();
  const auto expected = [&](int x0, int y0, int x1, int y1, int step) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (int y = y0; y < y1; y += step)
      for (int x = x0; x < x1; x += step, ++n) {
        if (x < 0 || y < 0 || x >= f.width || y >= f.height) continue;
        float rgb[3];
        rgb_at(v, x, y, rgb);
        sum += Eigen::Vector3d(rgb[0], rgb[1], rgb[2]);
      }
    return sum;
  };
  float rgb[3];
  ASSERT_TRUE(mean_rgb_on_grid(v, cv::Rect(10, 5, 9, 9), 2, rgb));
  const Eigen::Vector3d inside = expected(10, 5, 19, 14, 2) / 25.0;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(rgb[k], inside[k], 1e-3) << k;
  // Past the top left corner: the grid's points at x, y = 1, 3, 5, 7.
  ASSERT_TRUE(mean_rgb_on_grid(v, cv::Rect(-3, -5, 11, 13), 2, rgb));
  const Eigen::Vector3d corner = expected(1, 1, 8, 8, 2) / 16.0;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(rgb[k], corner[k], 1e-3) << k;
  // The same frame packed as RGB gives the same colours.
  cv::Mat packed;
  read_rgb(v, v.bounds(), packed);
  const ImageView as_rgb = ImageView::packed(packed.data, packed.cols, packed.rows, packed.step[0], PixelLayout{3, 0, 1, 2});
  float from_rgb[3];
  ASSERT_TRUE(mean_rgb_on_grid(as_rgb, cv::Rect(10, 5, 9, 9), 2, from_rgb));
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(from_rgb[k], inside[k], 0.5) << k;
  rgb[0] = -1;
  EXPECT_FALSE(mean_rgb_on_grid(v, cv::Rect(41, 0, 5, 5), 1, rgb));
  EXPECT_FALSE(mean_rgb_on_grid(v, cv::Rect(-10, -10, 5, 5), 2, rgb));
  EXPECT_EQ(rgb[0], -1) << "untouched where nothing is inside";
}
