// The texture frame and the piecewise-affine warps.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <chrono>
#include <iostream>
#include <random>

#include "aam/texture_frame.h"
#include "aam/warp.h"
#include "test_support.h"

using namespace aam;

namespace {

struct TextureFrameFixture {
  Shape reference;
  TextureFrame texture_frame;

  explicit TextureFrameFixture(double width = 90)
      : reference(testing_support::synthetic_ibug68_shape() / 50.0),
        texture_frame(reference, delaunay_triangulation(reference), width) {}
};

// A smooth colour image: bilinear interpolation of it is nearly exact.
cv::Mat smooth_image(int w, int h) {
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(128 + 100 * std::sin(x / 23.0)),
                                          cv::saturate_cast<uchar>(128 + 100 * std::cos(y / 31.0)),
                                          cv::saturate_cast<uchar>((x + 2 * y) % 256 * 0.5 + 60));
  return img;
}

Shape transformed(const Shape& s, double scale, double angle, double tx, double ty) {
  Shape out(s.rows(), 2);
  for (int i = 0; i < s.rows(); ++i) {
    out(i, 0) = scale * (std::cos(angle) * s(i, 0) - std::sin(angle) * s(i, 1)) + tx;
    out(i, 1) = scale * (std::sin(angle) * s(i, 0) + std::cos(angle) * s(i, 1)) + ty;
  }
  return out;
}

}  // namespace

TEST(Triangulation, CoversTheShapeWithoutDegenerateTriangles) {
  const Shape s = testing_support::synthetic_ibug68_shape();
  const auto tris = delaunay_triangulation(s);
  ASSERT_GT(tris.size(), 80u);
  std::vector<int> used(68, 0);
  for (const auto& t : tris) {
    for (int k : t) ++used[k];
    const Eigen::Vector2d a = s.row(t[0]), b = s.row(t[1]), c = s.row(t[2]);
    const double cross = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    EXPECT_GT(cross, 0) << "counter-clockwise in image coordinates";
  }
  for (int i = 0; i < 68; ++i) EXPECT_GT(used[i], 0) << "point " << i << " in no triangle";
  EXPECT_THROW(delaunay_triangulation(Shape::Zero(3, 2)), std::invalid_argument);
}

TEST(TextureFrame, PixelsHaveValidBarycentricWeights) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  EXPECT_NEAR(tf.vertices().col(0).maxCoeff() - tf.vertices().col(0).minCoeff(), 90, 1e-9);
  EXPECT_GT(tf.pixel_count(), 4000);
  for (const auto& p : tf.pixels()) {
    EXPECT_NEAR(p.w0 + p.w1 + p.w2, 1.0f, 1e-5f);
    ASSERT_GE(std::min({p.w0, p.w1, p.w2}), -1e-6f);
    // The weights reproduce the pixel position.
    const Triangle& t = tf.triangles()[p.triangle];
    const Eigen::Vector2d q = p.w0 * tf.vertices().row(t[0]) + p.w1 * tf.vertices().row(t[1]) +
                              p.w2 * tf.vertices().row(t[2]);
    ASSERT_NEAR(q.x(), p.x, 1e-4);
    ASSERT_NEAR(q.y(), p.y, 1e-4);
    EXPECT_EQ(tf.pixels()[tf.index_at(p.x, p.y)].x, p.x);
  }
  // Row-major order.
  for (size_t k = 1; k < tf.pixels().size(); ++k) {
    const auto& a = tf.pixels()[k - 1];
    const auto& b = tf.pixels()[k];
    ASSERT_TRUE(a.y < b.y || (a.y == b.y && a.x < b.x));
  }
}

// Each row's sampled span runs from its first to its last pixel that is the
// texture's or the border's, and rows with neither have none.
TEST(TextureFrame, SampledRowsSpanTheTextureAndItsBorder) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  std::vector<int> lo(static_cast<size_t>(tf.height()), INT32_MAX), hi(static_cast<size_t>(tf.height()), -1);
  const auto take = [&](int x, int y) {
    lo[static_cast<size_t>(y)] = std::min(lo[static_cast<size_t>(y)], x);
    hi[static_cast<size_t>(y)] = std::max(hi[static_cast<size_t>(y)], x);
  };
  for (const auto& p : tf.pixels()) take(p.x, p.y);
  ASSERT_FALSE(tf.border_fill().empty());
  for (const auto& b : tf.border_fill()) take(b.x, b.y);
  size_t next = 0;
  for (int y = 0; y < tf.height(); ++y) {
    if (hi[static_cast<size_t>(y)] < 0) continue;
    ASSERT_LT(next, tf.sampled_rows().size());
    const RowSpan& r = tf.sampled_rows()[next++];
    EXPECT_EQ(r.y, y);
    EXPECT_EQ(r.x0, lo[static_cast<size_t>(y)]) << "row " << y;
    EXPECT_EQ(r.x1, hi[static_cast<size_t>(y)]) << "row " << y;
  }
  EXPECT_EQ(next, tf.sampled_rows().size()) << "a span for a row with nothing to sample";
}

// A crafted reference shape, far taller than wide, once made the frame's
// integer height overflow and the constructor allocate without bound.
TEST(TextureFrame, AStretchedShapeIsRefusedBeforeTheFrameIsAllocated) {
  const Shape face = testing_support::synthetic_ibug68_shape() / 50.0;
  const std::vector<Triangle> triangles = delaunay_triangulation(face);
  auto refused = [&](const Shape& shape, double width, const std::string& words) {
    testing_support::reset_peak_memory();
    const long before = testing_support::peak_memory_kb();
    try {
      TextureFrame tf(shape, triangles, width);
      ADD_FAILURE() << "built a " << tf.width() << "x" << tf.height() << " frame";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
    EXPECT_LT(testing_support::peak_memory_kb() - before, 16 * 1024) << "kB allocated for a refused frame";
  };
  for (double stretch : {1e3, 1e9, 1e300}) {
    Shape tall = face;
    tall.col(1) *= stretch;
    refused(tall, 90, "frame would exceed 4500000 pixels");
  }
  Shape thin = face;
  thin.col(0) *= 1e-300;
  refused(thin, 90, "frame would exceed");
  // A plausible shape at the widest texture width is still too large once
  // it is three times as tall as wide.
  Shape tall = face;
  tall.col(1) *= 3;
  refused(tall, 2048, "frame would exceed");
  Shape nan = face;
  nan(3, 1) = std::nan("");
  refused(nan, 90, "NaN");
  Shape huge = face;
  huge(3, 0) = 1e308;
  huge(4, 0) = -1e308;
  refused(huge, 90, "out of range");
  // The largest frame allowed is built.
  const auto t0 = std::chrono::steady_clock::now();
  const TextureFrame largest(face, triangles, 2048);
  std::cout << "[ figure ] the largest texture frame, " << largest.width() << "x" << largest.height() << ", takes "
            << std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() << " ms\n";
}

TEST(Warp, SamplingAtTheFramesOwnShapeIsTheIdentity) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  const cv::Mat img = smooth_image(tf.width(), tf.height());
  std::vector<float> tex(3 * tf.pixel_count());
  sample_rgb(tf, tf.vertices(), img, PixelLayout::bgr(), tex.data());
  for (int k = 0; k < tf.pixel_count(); ++k) {
    const auto& p = tf.pixels()[k];
    const cv::Vec3b v = img.at<cv::Vec3b>(p.y, p.x);
    ASSERT_NEAR(tex[3 * k + 0] * 255, v[2], 0.01);  // red from the BGR image
    ASSERT_NEAR(tex[3 * k + 1] * 255, v[1], 0.01);
    ASSERT_NEAR(tex[3 * k + 2] * 255, v[0], 0.01);
  }
  // And drawing that texture back at the same shape reproduces the image.
  cv::Mat out(img.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  render_texture(tf, tex.data(), tf.vertices(), out, PixelLayout::bgr());
  for (const auto& p : tf.pixels())
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(out.at<cv::Vec3b>(p.y, p.x)[c], img.at<cv::Vec3b>(p.y, p.x)[c], 1);
}

TEST(Warp, AWarpAndItsInverseAgree) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  // A texture: the smooth image sampled at the frame's own shape.
  const cv::Mat source = smooth_image(tf.width(), tf.height());
  std::vector<float> tex(3 * tf.pixel_count()), back(tex.size());
  sample_rgb(tf, tf.vertices(), source, PixelLayout::bgr(), tex.data());
  // Draw it into a bigger image at a rotated, scaled, sheared shape...
  Shape placed = transformed(tf.vertices(), 2.2, 0.3, 150, 40);
  placed.col(0) += 0.15 * placed.col(1);
  cv::Mat canvas(400, 400, CV_8UC4, cv::Scalar(0, 0, 0, 255));
  const PixelLayout bgrx{4, 2, 1, 0};
  render_texture(tf, tex.data(), placed, canvas, bgrx);
  // ...and sample it back: the texture comes back, up to interpolation.
  sample_rgb(tf, placed, canvas, bgrx, back.data());
  const cv::Mat region = tf.region_mask();
  cv::Mat interior;
  cv::erode(region, interior, cv::Mat(), cv::Point(-1, -1), 2);
  double sum = 0;
  int n = 0;
  for (int k = 0; k < tf.pixel_count(); ++k) {
    const auto& p = tf.pixels()[k];
    if (!interior.at<uint8_t>(p.y, p.x)) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = std::abs(back[3 * k + c] - tex[3 * k + c]) * 255;
      EXPECT_LT(d, 6.0);
      sum += d, ++n;
    }
  }
  EXPECT_LT(sum / n, 1.5);
  // The padding byte of the 4-channel image is never written.
  for (int y = 0; y < canvas.rows; ++y)
    for (int x = 0; x < canvas.cols; ++x) ASSERT_EQ(canvas.at<cv::Vec4b>(y, x)[3], 255);
}

// White at alpha 0.5 over the whole frame: over black, a pixel blended once
// is 127.5, twice 191.
cv::Mat half_white_frame_image(const TextureFrame& tf) {
  std::vector<float> white(3 * tf.pixel_count(), 1.0f);
  cv::Mat alpha(tf.height(), tf.width(), CV_32FC1, cv::Scalar(0.5));
  cv::Mat frame_image;
  texture_to_frame_image(tf, white.data(), alpha, frame_image);
  return frame_image;
}

TEST(Warp, RenderingTouchesOnlyTheFaceAndBlendsEachPixelOnce) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  const cv::Mat frame_image = half_white_frame_image(tf);
  const Shape placed = transformed(tf.vertices(), 1.7, -0.2, 60, 70);
  cv::Mat canvas(320, 330, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Rect touched = render_frame_image(tf, frame_image, placed, canvas, PixelLayout::bgr());
  ASSERT_GT(touched.area(), 0);
  int changed = 0;
  for (int y = 0; y < canvas.rows; ++y)
    for (int x = 0; x < canvas.cols; ++x) {
      const cv::Vec3b v = canvas.at<cv::Vec3b>(y, x);
      if (v == cv::Vec3b(0, 0, 0)) continue;
      ++changed;
      ASSERT_TRUE(touched.contains(cv::Point(x, y)));
      // Half-transparent white over black, once: 127.5 (twice would be 191).
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(v[c], 127.5, 0.5) << "at " << x << "," << y;
    }
  EXPECT_GT(changed, 1000);
  // Clipping: nothing outside the clip rectangle changes.
  cv::Mat clipped(320, 330, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Rect clip(0, 0, 130, 320);
  render_frame_image(tf, frame_image, placed, clipped, PixelLayout::bgr(), clip);
  EXPECT_EQ(cv::countNonZero(clipped(cv::Rect(130, 0, 200, 320)).reshape(1)), 0);
  EXPECT_GT(cv::countNonZero(clipped(clip).reshape(1)), 0);
}

TEST(Warp, AFoldedMeshBlendsEachPixelOnce) {
  // A landmark dragged across its neighbours folds the mesh: some pixels
  // lie inside two triangles. They are drawn once, as the rest.
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  const cv::Mat frame_image = half_white_frame_image(tf);
  Shape placed = transformed(tf.vertices(), 1.7, -0.2, 60, 70);
  placed.row(30) += 0.8 * (placed.row(8) - placed.row(30));  // the nose tip pulled past the mouth
  const auto inside = [](const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                         const Eigen::Vector2d& c) {
    const auto side = [&](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
      return (v - u).x() * (p - u).y() - (v - u).y() * (p - u).x();
    };
    const double s0 = side(a, b), s1 = side(b, c), s2 = side(c, a);
    return (s0 > 1e-6 && s1 > 1e-6 && s2 > 1e-6) || (s0 < -1e-6 && s1 < -1e-6 && s2 < -1e-6);
  };
  cv::Mat canvas(320, 330, CV_8UC3, cv::Scalar(0, 0, 0));
  render_frame_image(tf, frame_image, placed, canvas, PixelLayout::bgr());
  int covered_twice = 0;
  for (int y = 0; y < canvas.rows; ++y)
    for (int x = 0; x < canvas.cols; ++x) {
      int covering = 0;
      for (const Triangle& t : tf.triangles())
        covering += inside(Eigen::Vector2d(x, y), placed.row(t[0]), placed.row(t[1]), placed.row(t[2]));
      if (covering < 2) continue;
      ++covered_twice;
      const cv::Vec3b v = canvas.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(v[c], 127.5, 0.5) << "at " << x << "," << y;
    }
  EXPECT_GT(covered_twice, 50);  // the fold is there to test
}

TEST(Warp, ShapesPartlyOutsideTheImageAreClampedNotCrashing) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  const Shape placed = transformed(tf.vertices(), 3, 0, -120, -80);
  cv::Mat img = smooth_image(64, 48);
  std::vector<float> tex(3 * tf.pixel_count());
  sample_rgb(tf, placed, img, PixelLayout::bgr(), tex.data());
  for (float v : tex) ASSERT_TRUE(v >= 0 && v <= 1);
  render_texture(tf, tex.data(), placed, img, PixelLayout::bgr());
  Shape nan_shape = placed;
  nan_shape(3, 0) = std::nan("");
  EXPECT_NO_THROW(render_texture(tf, tex.data(), nan_shape, img, PixelLayout::bgr()));
}

TEST(Warp, ColourTransformIsAppliedToRenderedPixels) {
  TextureFrameFixture f;
  const TextureFrame& tf = f.texture_frame;
  std::vector<float> tex(3 * tf.pixel_count());
  for (size_t k = 0; k < tex.size(); k += 3) tex[k] = 0.2f, tex[k + 1] = 0.4f, tex[k + 2] = 0.6f;
  cv::Mat frame_image;
  texture_to_frame_image(tf, tex.data(), cv::Mat(), frame_image);
  ColourTransform c;
  c.scale = 0.5;
  c.translation << 0.1, 0.1, 0.1;
  cv::Mat canvas(tf.height(), tf.width(), CV_8UC3, cv::Scalar(0, 0, 0));
  map_colours(frame_image, c);
  render_frame_image(tf, frame_image, tf.vertices(), canvas, PixelLayout::rgb());
  const auto& p = tf.pixels()[tf.pixel_count() / 2];
  const cv::Vec3b v = canvas.at<cv::Vec3b>(p.y, p.x);
  EXPECT_NEAR(v[0], 255 * 0.2, 1);  // rgb layout: byte 0 is red
  EXPECT_NEAR(v[1], 255 * 0.3, 1);
  EXPECT_NEAR(v[2], 255 * 0.4, 1);
}
