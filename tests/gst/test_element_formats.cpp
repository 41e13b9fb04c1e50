// aamfaceswap on every format it accepts, at odd sizes and with padded rows:
// the face is tracked and swapped, and no byte outside the face's region, no
// alpha or x byte and no padding byte is ever written.
#include <cmath>

#include "gst_test_support.h"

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
