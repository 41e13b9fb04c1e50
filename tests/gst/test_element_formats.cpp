// aamfaceswap on every format it accepts, at odd sizes and with padded rows:
// the face is tracked and swapped, and no byte outside the face's region, no
// alpha or x byte and no padding byte is ever written.
#include <cmath>
#include <cstdio>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>

#include "gst_test_support.h"
#include "test_support.h"

using namespace gsttest;

namespace {

std::string format_name(GstVideoFormat f) { return gst_video_format_to_string(f); }

// Mean distance between the reported landmarks and the rendered ones.
double landmark_error(const FrameMessage& m, const aam::Shape& face) {
  if (m.landmarks.size() != static_cast<size_t>(face.size())) return INFINITY;
  double sum = 0;
  for (Eigen::Index i = 0; i < face.rows(); ++i)
    sum += std::hypot(m.landmarks[2 * i] - face(i, 0), m.landmarks[2 * i + 1] - face(i, 1));
  return sum / face.rows();
}

// Swaps a few frames with the face and checks every byte of each output.
void check_face_swap(const TestFrame& frame) {
  Harness h;
  h.set_caps(frame.info);
  const cv::Rect allowed = frame.face_box(0.12);
  for (int i = 0; i < 3; ++i) {
    GstBuffer* out = h.process(frame);
    ASSERT_NE(out, nullptr);
    const std::vector<FrameMessage> frames = h.collect();
    ASSERT_EQ(frames.size(), 1u);
    const FrameMessage& msg = frames[0];
    EXPECT_TRUE(msg.tracked) << "frame " << i;
    EXPECT_EQ(msg.detected, i == 0) << "frame " << i;
    EXPECT_LT(landmark_error(msg, frame.face), 8.0) << "frame " << i;
    EXPECT_EQ(msg.width, GST_VIDEO_INFO_WIDTH(&frame.info));
    EXPECT_EQ(msg.height, GST_VIDEO_INFO_HEIGHT(&frame.info));

    const ByteDiff d = compare_bytes(frame, buffer_bytes(out), allowed);
    EXPECT_EQ(d.colour_outside, 0) << "colour bytes changed outside the face region, frame " << i;
    EXPECT_EQ(d.other, 0) << "alpha/x bytes changed, frame " << i;
    EXPECT_EQ(d.padding, 0) << "padding bytes changed, frame " << i;
    EXPECT_GT(d.colour_inside, allowed.area() / 4) << "the face was not swapped, frame " << i;

    GstVideoRegionOfInterestMeta* roi = gst_buffer_get_video_region_of_interest_meta(out);
    ASSERT_NE(roi, nullptr) << "no face ROI meta, frame " << i;
    EXPECT_EQ(roi->roi_type, g_quark_from_string("face"));
    const cv::Rect box(roi->x, roi->y, roi->w, roi->h);
    EXPECT_GT((box & allowed).area(), 0.8 * box.area()) << "ROI far from the face, frame " << i;
    gst_buffer_unref(out);
  }
}

class EveryFormat : public ElementTest, public ::testing::WithParamInterface<GstVideoFormat> {};

}  // namespace

TEST_P(EveryFormat, SwapsTheFaceAndWritesNothingElse) {
  check_face_swap(make_frame(GetParam(), 640, 480, 90));
}

// The track mode draws the landmarks in green (40, 255, 40): the colour lands
// in the right bytes of every format only if the layout is right.
TEST_P(EveryFormat, TrackModeDrawsGreenInTheRightBytes) {
  const TestFrame frame = make_frame(GetParam(), 640, 480, 90);
  const aam::PixelLayout layout = layout_of(GetParam());
  Harness h(Properties{{"mode", "track"}});
  h.set_caps(frame.info);
  for (int i = 0; i < 2; ++i) {
    FrameMessage msg;
    const std::vector<guint8> out = h.process_bytes(frame, &msg);
    ASSERT_TRUE(msg.tracked);
    const ByteDiff d = compare_bytes(frame, out, frame.face_box(0.05));
    EXPECT_EQ(d.colour_outside + d.other + d.padding, 0);
    const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&frame.info, 0);
    int changed = 0, green = 0;
    for (int y = 0; y < 480; ++y)
      for (int x = 0; x < 640; ++x) {
        const size_t at = static_cast<size_t>(y) * stride + static_cast<size_t>(x) * layout.channels;
        if (std::memcmp(&out[at], &frame.bytes[at], layout.channels) == 0) continue;
        ++changed;
        green += out[at + layout.r] == 40 && out[at + layout.g] == 255 && out[at + layout.b] == 40;
      }
    EXPECT_GE(changed, 68) << "one dot per landmark at least";
    EXPECT_EQ(green, changed) << "every drawn pixel is green";
  }
}

// Without colour matching the face keeps the target's skin tones (red above
// blue): red and blue land in their own bytes only if the layout is right.
TEST_P(EveryFormat, SkinTonesLandInTheRightBytes) {
  const TestFrame frame = make_frame(GetParam(), 640, 480, 90, nullptr, {128, 128, 128});
  const aam::PixelLayout layout = layout_of(GetParam());
  Harness h(Properties{{"color-transfer", "false"}});
  h.set_caps(frame.info);
  std::vector<guint8> out;
  for (int i = 0; i < 2; ++i) out = h.process_bytes(frame);
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&frame.info, 0);
  double red = 0, blue = 0;
  int changed = 0;
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      const size_t at = static_cast<size_t>(y) * stride + static_cast<size_t>(x) * layout.channels;
      if (std::memcmp(&out[at], &frame.bytes[at], layout.channels) == 0) continue;
      ++changed;
      red += out[at + layout.r];
      blue += out[at + layout.b];
    }
  ASSERT_GT(changed, 10000);
  EXPECT_GT((red - blue) / changed, 20.0) << "mean red " << red / changed << ", blue " << blue / changed;
}

INSTANTIATE_TEST_SUITE_P(Formats, EveryFormat, ::testing::ValuesIn(element_formats()),
                         [](const auto& info) { return format_name(info.param); });

namespace {

struct Padded {
  GstVideoFormat format;
  int width, height;
  guint padding_top, padding_left, padding_right, stride_align;
  double face_scale;
};

class PaddedRows : public ElementTest, public ::testing::WithParamInterface<Padded> {};

}  // namespace

TEST_P(PaddedRows, HonoursTheStrideAndLeavesPaddingAlone) {
  const Padded& p = GetParam();
  GstVideoAlignment align;
  gst_video_alignment_reset(&align);
  align.padding_top = p.padding_top;
  align.padding_left = p.padding_left;
  align.padding_right = p.padding_right;
  align.stride_align[0] = p.stride_align;
  const TestFrame frame = make_frame(p.format, p.width, p.height, p.face_scale, &align);
  const int channels = layout_of(p.format).channels;
  ASSERT_GT(GST_VIDEO_INFO_PLANE_STRIDE(&frame.info, 0), p.width * channels) << "rows are padded";
  check_face_swap(frame);
}

INSTANTIATE_TEST_SUITE_P(
    OddSizes, PaddedRows,
    ::testing::Values(Padded{GST_VIDEO_FORMAT_RGB, 641, 479, 0, 0, 7, 15, 90},
                      Padded{GST_VIDEO_FORMAT_BGR, 639, 481, 3, 5, 2, 31, 90},
                      Padded{GST_VIDEO_FORMAT_RGBA, 641, 479, 0, 0, 5, 0, 90},
                      Padded{GST_VIDEO_FORMAT_xBGR, 641, 479, 2, 3, 9, 63, 80},
                      Padded{GST_VIDEO_FORMAT_ARGB, 333, 251, 1, 1, 1, 15, 60}),
    [](const auto& info) {
      return format_name(info.param.format) + "_" + std::to_string(info.param.width) + "x" +
             std::to_string(info.param.height);
    });

// Frames far too small for a face, and frames without one, pass through
// untouched, with a message saying nothing was tracked.
TEST_F(ElementTest, FramesWithoutAFacePassThroughUnchanged) {
  const std::vector<std::pair<int, int>> sizes = {{1, 1}, {2, 3}, {17, 9}, {64, 48}, {640, 480}};
  for (GstVideoFormat format : {GST_VIDEO_FORMAT_RGB, GST_VIDEO_FORMAT_BGRA}) {
    for (const auto& [w, hgt] : sizes) {
      const TestFrame frame = make_frame(format, w, hgt, 0);
      Harness h;
      h.set_caps(frame.info);
      for (int i = 0; i < 2; ++i) {
        GstBuffer* out = h.process(frame);
        ASSERT_NE(out, nullptr);
        EXPECT_EQ(buffer_bytes(out), frame.bytes) << format_name(format) << " " << w << "x" << hgt;
        EXPECT_EQ(gst_buffer_get_video_region_of_interest_meta(out), nullptr);
        gst_buffer_unref(out);
        const std::vector<FrameMessage> frames = h.collect();
        ASSERT_EQ(frames.size(), 1u);
        EXPECT_FALSE(frames[0].tracked);
        EXPECT_TRUE(frames[0].landmarks.empty());
      }
    }
  }
}

// Y'CbCr formats: the element reads and writes them in place, its luma and
// chroma samples only, whatever the plane layout, subsampling and stride.
namespace {

class EveryYuvFormat : public ElementTest, public ::testing::WithParamInterface<GstVideoFormat> {};

GstVideoInfo bgrx_info(const GstVideoInfo& like) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, GST_VIDEO_FORMAT_BGRx, GST_VIDEO_INFO_WIDTH(&like), GST_VIDEO_INFO_HEIGHT(&like));
  return info;
}

// The output of a few frames of `frame` through the element, the last one's bytes.
std::vector<guint8> swapped(const TestFrame& frame, const Properties& properties = {}) {
  Harness h(properties);
  h.set_caps(frame.info);
  std::vector<guint8> out;
  for (int i = 0; i < 3; ++i) {
    FrameMessage msg;
    out = h.process_bytes(frame, &msg);
    EXPECT_TRUE(msg.tracked) << "frame " << i;
  }
  return out;
}

}  // namespace

TEST_P(EveryYuvFormat, SwapsTheFaceAndWritesNothingElse) { check_face_swap(make_frame(GetParam(), 640, 480, 90)); }

// Without colour matching the face keeps the target's skin tones (red above
// blue): Cb and Cr land in their own samples only if the components are right.
TEST_P(EveryYuvFormat, SkinTonesLandInTheRightSamples) {
  const TestFrame frame = make_frame(GetParam(), 640, 480, 90, nullptr, {128, 128, 128});
  const std::vector<guint8> out = swapped(frame, Properties{{"color-transfer", "false"}});
  const GstVideoInfo rgb = bgrx_info(frame.info);
  const std::vector<guint8> before = convert_bytes(frame.info, frame.bytes, rgb);
  const std::vector<guint8> after = convert_bytes(frame.info, out, rgb);
  double red = 0, blue = 0;
  int changed = 0;
  for (size_t at = 0; at + 4 <= after.size(); at += 4) {
    if (std::abs(after[at] - before[at]) + std::abs(after[at + 1] - before[at + 1]) +
            std::abs(after[at + 2] - before[at + 2]) < 6)
      continue;
    ++changed;
    red += after[at + 2];
    blue += after[at];
  }
  ASSERT_GT(changed, 10000);
  EXPECT_GT((red - blue) / changed, 20.0) << "mean red " << red / changed << ", blue " << blue / changed;
}

// A face swapped in Y'CbCr is the face swapped in RGB, within rounding and
// the chroma resolution: the frame converted to BGRx goes through the
// element, and so does the frame itself; the latter's output, converted to
// BGRx, matches the former's over the face.
TEST_P(EveryYuvFormat, MatchesTheRgbPath) {
  const TestFrame frame = make_frame(GetParam(), 640, 480, 90);
  const GstVideoInfo rgb_info = bgrx_info(frame.info);
  TestFrame rgb;
  rgb.info = rgb_info;
  rgb.bytes = convert_bytes(frame.info, frame.bytes, rgb_info);
  rgb.face = frame.face;
  const std::vector<guint8> through_rgb = swapped(rgb);
  const std::vector<guint8> through_yuv = convert_bytes(frame.info, swapped(frame), rgb_info);
  const cv::Rect box = frame.face_box(0.12);
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&rgb_info, 0);
  double sum = 0;
  long n = 0, far = 0, swapped_pixels = 0;
  for (int y = box.y; y < box.br().y; ++y)
    for (int x = box.x; x < box.br().x; ++x) {
      const size_t at = static_cast<size_t>(y) * stride + 4 * static_cast<size_t>(x);
      int worst = 0;
      for (int c = 0; c < 3; ++c) {
        const int d = std::abs(through_rgb[at + c] - through_yuv[at + c]);
        sum += d;
        worst = std::max(worst, d);
      }
      far += worst > 12;
      swapped_pixels += std::abs(through_rgb[at + 1] - rgb.bytes[at + 1]) > 8;
      ++n;
    }
  ASSERT_GT(swapped_pixels, n / 8) << "the RGB path swapped no face";
  std::printf("%s: mean difference %.2f per channel, %.2f %% of pixels more than 12 apart\n",
              format_name(GetParam()).c_str(), sum / (3.0 * n), 100.0 * far / n);
  // Measured: 0.3-0.35 and none.
  EXPECT_LT(sum / (3.0 * n), 1.0) << "mean difference per channel over the face";
  EXPECT_LT(static_cast<double>(far) / n, 0.005) << "pixels more than 12 levels apart";
}

INSTANTIATE_TEST_SUITE_P(Formats, EveryYuvFormat, ::testing::ValuesIn(yuv_formats()),
                         [](const auto& info) { return format_name(info.param); });

namespace {

class PaddedYuv : public ElementTest, public ::testing::WithParamInterface<std::tuple<GstVideoFormat, Padded>> {};

}  // namespace

// Odd sizes with padded rows (and padding above and to the left) in every
// plane: only samples of the face region change; padding never does.
TEST_P(PaddedYuv, HonoursTheStridesAndLeavesPaddingAlone) {
  const GstVideoFormat format = std::get<0>(GetParam());
  const Padded& p = std::get<1>(GetParam());
  GstVideoAlignment align;
  gst_video_alignment_reset(&align);
  align.padding_top = p.padding_top;
  align.padding_left = p.padding_left;
  align.padding_right = p.padding_right;
  for (int plane = 0; plane < GST_VIDEO_MAX_PLANES; ++plane) align.stride_align[plane] = p.stride_align;
  const TestFrame frame = make_frame(format, p.width, p.height, p.face_scale, &align);
  ASSERT_GT(GST_VIDEO_INFO_PLANE_STRIDE(&frame.info, 0),
            GST_VIDEO_INFO_COMP_WIDTH(&frame.info, 0) * GST_VIDEO_INFO_COMP_PSTRIDE(&frame.info, 0))
      << "rows are padded";
  check_face_swap(frame);
}

INSTANTIATE_TEST_SUITE_P(OddSizes, PaddedYuv,
                         ::testing::Combine(::testing::ValuesIn(yuv_formats()),
                                            ::testing::Values(Padded{GST_VIDEO_FORMAT_UNKNOWN, 641, 479, 0, 0, 7, 15, 90},
                                                              Padded{GST_VIDEO_FORMAT_UNKNOWN, 333, 251, 2, 2, 9, 31, 60})),
                         [](const auto& info) {
                           const Padded& p = std::get<1>(info.param);
                           return format_name(std::get<0>(info.param)) + "_" + std::to_string(p.width) + "x" +
                                  std::to_string(p.height);
                         });

// Conceal, the track mode and expression transfer write Y'CbCr too.
TEST_P(EveryYuvFormat, ConcealsTheFaceBeyondMaxFacesAndNothingElse) {
  TestFrame rgb = make_frame(GST_VIDEO_FORMAT_BGRx, 1280, 480, 90, nullptr, {150, 120, 90}, nullptr, 320, 240);
  add_face(rgb, 90, 960, 240);
  const TestFrame frame = converted(rgb, GetParam());
  Harness h({{"max-faces", "1"}, {"conceal", "pixelate"}});
  h.set_caps(frame.info);
  FrameMessage m;
  const std::vector<guint8> out = h.process_bytes(frame, &m);
  ASSERT_EQ(m.faces.size(), 2u);
  EXPECT_EQ(std::count_if(m.faces.begin(), m.faces.end(), [](const FaceMessage& f) { return f.swapped; }), 1);
  EXPECT_EQ(std::count_if(m.faces.begin(), m.faces.end(), [](const FaceMessage& f) { return f.concealed; }), 1);
  TestFrame left = frame, right = frame;
  left.face = frame.faces[0];
  right.face = frame.faces[1];
  EXPECT_GT(compare_bytes(frame, out, left.face_box(0.1)).colour_inside, 500);
  EXPECT_GT(compare_bytes(frame, out, right.face_box(0.1)).colour_inside, 500);
  const ByteDiff d = compare_bytes(frame, out, left.face_box(0.8) | right.face_box(0.8));
  EXPECT_EQ(d.colour_outside, 0);
  EXPECT_EQ(d.padding, 0);
}

TEST_P(EveryYuvFormat, TrackModeDrawsGreenDots) {
  const TestFrame frame = make_frame(GetParam(), 640, 480, 90);
  const std::vector<guint8> out = swapped(frame, Properties{{"mode", "track"}});
  const ByteDiff d = compare_bytes(frame, out, frame.face_box(0.05));
  EXPECT_EQ(d.colour_outside + d.padding, 0);
  EXPECT_GT(d.colour_inside, 68) << "one dot per landmark at least";
  // The changed pixels, seen in RGB, are green.
  const GstVideoInfo rgb = bgrx_info(frame.info);
  const std::vector<guint8> before = convert_bytes(frame.info, frame.bytes, rgb);
  const std::vector<guint8> after = convert_bytes(frame.info, out, rgb);
  long green = 0, changed = 0;
  for (size_t at = 0; at + 4 <= after.size(); at += 4) {
    if (std::abs(after[at + 1] - before[at + 1]) < 40) continue;
    ++changed;
    green += after[at + 1] > after[at] + 60 && after[at + 1] > after[at + 2] + 60;
  }
  EXPECT_GT(changed, 68);
  // A dot is two or three pixels across: its chroma is shared with the pixels
  // around it (as subsampling an RGB dot would), so its edge is paler.
  EXPECT_GT(green, 0.75 * changed);
}

TEST_P(EveryYuvFormat, ExpressionTransferShowsTheScene) {
  testing_support::TempDir dir;
  const cv::Vec3b scene_colour{60, 90, 200};
  const std::string scene_path = dir.file("scene.png");
  ASSERT_TRUE(cv::imwrite(scene_path, bgr_frame(640, 480, 90, scene_colour, *franck_model())));
  const TestFrame scene = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90, nullptr, scene_colour, franck_model().get());
  const TestFrame face = make_frame(GetParam(), 640, 480, 80, nullptr, {150, 120, 90}, nullptr, 260, 220);
  const std::vector<guint8> out =
      swapped(face, Properties{{"mode", "expression-transfer"}, {"target-scene", scene_path}});
  const std::vector<guint8> seen = convert_bytes(face.info, out, scene.info);
  // Outside its face the frame is the scene, as the scene itself looks after
  // GstVideoConverter's round trip through the format (which is not exact).
  const std::vector<guint8> expected = convert_bytes(face.info, convert_bytes(scene.info, scene.bytes, face.info),
                                                     scene.info);
  const cv::Rect box = scene.face_box(0.15);
  double sum = 0;
  long n = 0;
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      if (box.contains(cv::Point(x, y))) continue;
      const size_t at = static_cast<size_t>(y) * GST_VIDEO_INFO_PLANE_STRIDE(&scene.info, 0) + 4 * x;
      for (int c = 0; c < 3; ++c) sum += std::abs(seen[at + c] - expected[at + c]);
      ++n;
    }
  EXPECT_LT(sum / (3.0 * n), 1.0);
  EXPECT_GT(compare_bytes(face, out, box).colour_inside, 10000) << "the frame shows the scene";
}
