// aamfaceswap in a running stream: the per-frame message and ROI meta, with
// and without a face; tracking restarting after dropped frames, flushes,
// segments and new caps; expression transfer onto a scene; models and scene
// changed while playing; and repeated state changes.
#include <opencv2/imgcodecs.hpp>

#include "gst_test_support.h"
#include "test_support.h"

using namespace gsttest;
using testing_support::TempDir;

namespace {

GstClockTime frame_time(int n) { return static_cast<GstClockTime>(n) * 40 * GST_MSECOND; }

// Pushes `frame` with the next pts without pulling (for frames that may be dropped).
void push(Harness& h, const TestFrame& frame) {
  const GstClockTime pts = frame_time(h.frame_number++);
  EXPECT_EQ(gst_harness_push(h.h, frame.buffer(pts)), GST_FLOW_OK);
}

std::vector<bool> detected_flags(Harness& h, const TestFrame& frame, int frames) {
  std::vector<bool> detected;
  for (int i = 0; i < frames; ++i) {
    FrameMessage m;
    h.process_bytes(frame, &m);
    EXPECT_TRUE(m.tracked);
    detected.push_back(m.detected);
  }
  return detected;
}

// Waits for the element to say that newly built models are ready, then
// pushes `frame`, which they make (its face is detected afresh: tracking
// restarts); returns that frame's output, empty when no models became ready
// within 10 s (`ready`: the message).
std::vector<guint8> after_new_models(Harness& h, const TestFrame& frame, ModelsReady* ready = nullptr) {
  if (!h.wait_for_models_ready(10 * GST_SECOND, ready)) return {};
  FrameMessage m;
  std::vector<guint8> out = h.process_bytes(frame, &m);
  EXPECT_TRUE(m.detected) << "the new models take over at the next frame: tracking restarts";
  return out;
}

std::string write_scene(const TempDir& dir, cv::Vec3b background) {
  const std::string path = dir.file("scene.png");
  EXPECT_TRUE(cv::imwrite(path, bgr_frame(640, 480, 90, background, *franck_model())));
  return path;
}

}  // namespace

TEST_F(ElementTest, MessageAndMetaForAFrameWithAFaceAndOneWithout) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90);
  const TestFrame empty = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 0);
  Harness h;
  h.set_caps(face.info);
  // A segment whose stream and running times differ from the timestamps.
  GstSegment segment;
  gst_segment_init(&segment, GST_FORMAT_TIME);
  segment.time = 5 * GST_SECOND;
  segment.base = 10 * GST_SECOND;
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_segment(&segment)));

  for (int i = 0; i < 4; ++i) {
    const bool with_face = i != 2;
    const TestFrame& in = with_face ? face : empty;
    GstBuffer* out = h.process(in);
    ASSERT_NE(out, nullptr);
    const std::vector<FrameMessage> frames = h.collect();
    ASSERT_EQ(frames.size(), 1u);
    const FrameMessage& m = frames[0];
    EXPECT_EQ(m.timestamp, frame_time(i));
    EXPECT_EQ(m.stream_time, frame_time(i) + 5 * GST_SECOND);
    EXPECT_EQ(m.running_time, frame_time(i) + 10 * GST_SECOND);
    EXPECT_EQ(m.duration, 40 * GST_MSECOND);
    EXPECT_EQ(m.width, 640);
    EXPECT_EQ(m.height, 480);
    EXPECT_DOUBLE_EQ(m.alpha, 0.6);
    GstVideoRegionOfInterestMeta* roi = gst_buffer_get_video_region_of_interest_meta(out);
    if (!with_face) {
      EXPECT_FALSE(m.tracked);
      EXPECT_FALSE(m.detected);
      EXPECT_TRUE(m.landmarks.empty());
      EXPECT_EQ(m.pose_scale, 0.0);
      EXPECT_EQ(roi, nullptr) << "no face, no meta";
      EXPECT_EQ(buffer_bytes(out), empty.bytes) << "a frame without a face is untouched";
      gst_buffer_unref(out);
      continue;
    }
    EXPECT_TRUE(m.tracked) << i;
    EXPECT_EQ(m.detected, i == 0 || i == 3) << "detected when the track (re)starts, frame " << i;
    EXPECT_GT(m.quality, 0.5);
    EXPECT_LE(m.quality, 1.0);
    // The mean face drawn at scale 90, centred, upright.
    EXPECT_NEAR(m.pose_scale, 90, 12);
    EXPECT_NEAR(m.pose_x, 320, 8);
    EXPECT_NEAR(m.pose_y, 240, 8);
    EXPECT_NEAR(m.pose_angle, 0, 0.1);
    ASSERT_EQ(m.landmarks.size(), 136u) << "68 points, x and y";
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (size_t k = 0; k < m.landmarks.size(); k += 2) {
      x0 = std::min(x0, m.landmarks[k]);
      x1 = std::max(x1, m.landmarks[k]);
      y0 = std::min(y0, m.landmarks[k + 1]);
      y1 = std::max(y1, m.landmarks[k + 1]);
    }
    ASSERT_NE(roi, nullptr);
    EXPECT_EQ(g_quark_to_string(roi->roi_type), std::string("face"));
    EXPECT_LE(roi->x, x0);
    EXPECT_LE(roi->y, y0);
    EXPECT_GE(roi->x + roi->w, x1);
    EXPECT_GE(roi->y + roi->h, y1);
    EXPECT_LE(roi->w, x1 - x0 + 3);
    EXPECT_LE(roi->h, y1 - y0 + 3);
    // The target's face is drawn there, and nowhere else.
    const ByteDiff d = compare_bytes(in, buffer_bytes(out), in.face_box(0.5));
    EXPECT_GT(d.colour_inside, 500) << "frame " << i << ": no face drawn";
    EXPECT_EQ(d.colour_outside, 0) << "frame " << i;
    EXPECT_EQ(d.padding, 0) << "frame " << i;
    gst_buffer_unref(out);
  }
}

// Without an interruption the face is detected once and then followed.
TEST_F(ElementTest, TrackingContinuesFromFrameToFrame) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  EXPECT_EQ(detected_flags(h, face, 5), (std::vector<bool>{true, false, false, false, false}));
}

TEST_F(ElementTest, TrackingRestartsAfterADroppedFrame) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  EXPECT_EQ(detected_flags(h, face, 3), (std::vector<bool>{true, false, false}));
  // QoS from downstream: the next frame is too late and dropped.
  ASSERT_TRUE(gst_harness_push_upstream_event(
      h.h, gst_event_new_qos(GST_QOS_TYPE_UNDERFLOW, 1.5, 0, frame_time(h.frame_number))));
  push(h, face);
  EXPECT_EQ(gst_harness_try_pull(h.h), nullptr) << "the late frame was dropped";
  EXPECT_TRUE(h.collect().empty()) << "no message for a dropped frame";
  EXPECT_EQ(detected_flags(h, face, 2), (std::vector<bool>{true, false}));
}

TEST_F(ElementTest, TrackingRestartsAfterAFlush) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  EXPECT_EQ(detected_flags(h, face, 3), (std::vector<bool>{true, false, false}));
  // As a flushing seek does: flush, then a new segment.
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_flush_start()));
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_flush_stop(TRUE)));
  GstSegment segment;
  gst_segment_init(&segment, GST_FORMAT_TIME);
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_segment(&segment)));
  h.frame_number = 0;
  EXPECT_EQ(detected_flags(h, face, 2), (std::vector<bool>{true, false}));
}

TEST_F(ElementTest, TrackingRestartsAfterASeek) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  EXPECT_EQ(detected_flags(h, face, 3), (std::vector<bool>{true, false, false}));
  GstSegment segment;
  gst_segment_init(&segment, GST_FORMAT_TIME);
  segment.start = segment.time = 20 * GST_SECOND;
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_segment(&segment)));
  h.frame_number = 500;  // 20 s
  EXPECT_EQ(detected_flags(h, face, 2), (std::vector<bool>{true, false}));
}

TEST_F(ElementTest, TrackingRestartsAfterADiscont) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  EXPECT_EQ(detected_flags(h, face, 3), (std::vector<bool>{true, false, false}));
  GstBuffer* in = face.buffer(frame_time(h.frame_number++));
  GST_BUFFER_FLAG_SET(in, GST_BUFFER_FLAG_DISCONT);
  ASSERT_EQ(gst_harness_push(h.h, in), GST_FLOW_OK);
  gst_buffer_unref(gst_harness_pull(h.h));
  const std::vector<FrameMessage> frames = h.collect();
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_TRUE(frames[0].detected);
}

TEST_F(ElementTest, TrackingRestartsWithNewCaps) {
  const TestFrame small = make_frame(GST_VIDEO_FORMAT_RGBx, 640, 480, 90);
  // The face stays where it was: only the new size restarts the track.
  const TestFrame big = make_frame(GST_VIDEO_FORMAT_RGBx, 800, 600, 90, nullptr, {150, 120, 90}, nullptr, 320, 240);
  const TestFrame other_format = make_frame(GST_VIDEO_FORMAT_xBGR, 800, 600, 90, nullptr, {150, 120, 90}, nullptr, 320, 240);
  Harness h;
  h.set_caps(small.info);
  EXPECT_EQ(detected_flags(h, small, 3), (std::vector<bool>{true, false, false}));
  // Caps alone (gst_harness_set_src_caps would send a new segment too).
  const auto push_caps = [&](const GstVideoInfo& info) {
    GstVideoInfo i = info;
    i.fps_n = 25;
    GstCaps* caps = gst_video_info_to_caps(&i);
    ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_caps(caps)));
    gst_caps_unref(caps);
  };
  push_caps(big.info);
  FrameMessage m;
  const std::vector<guint8> out = h.process_bytes(big, &m);
  EXPECT_TRUE(m.tracked);
  EXPECT_TRUE(m.detected) << "a new frame size restarts tracking";
  EXPECT_EQ(m.width, 800);
  EXPECT_EQ(m.height, 600);
  EXPECT_EQ(compare_bytes(big, out, big.face_box(0.12)).colour_outside, 0);
  // A new format at the same size: the layout changes, the track goes on.
  push_caps(other_format.info);
  const std::vector<guint8> swapped = h.process_bytes(other_format, &m);
  EXPECT_TRUE(m.tracked);
  EXPECT_FALSE(m.detected);
  const ByteDiff d = compare_bytes(other_format, swapped, other_format.face_box(0.12));
  EXPECT_EQ(d.colour_outside + d.other + d.padding, 0);
  EXPECT_GT(d.colour_inside, 10000);
}

// Every frame becomes the scene, with the tracked expression on the scene's face.
TEST_F(ElementTest, ExpressionTransferOntoAScene) {
  TempDir dir;
  const cv::Vec3b scene_colour{60, 90, 200};
  const std::string scene_path = write_scene(dir, scene_colour);
  const TestFrame scene = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90, nullptr, scene_colour, franck_model().get());
  // The person is elsewhere in the frame than the face in the scene.
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 80, nullptr, {150, 120, 90}, nullptr, 260, 220);
  Harness h(Properties{{"mode", "expression-transfer"}, {"target-scene", scene_path}});
  h.set_caps(face.info);
  for (int i = 0; i < 3; ++i) {
    FrameMessage m;
    const std::vector<guint8> out = h.process_bytes(face, &m);
    EXPECT_TRUE(m.tracked);
    const ByteDiff d = compare_bytes(scene, out, scene.face_box(0.12));
    EXPECT_EQ(d.colour_outside, 0) << "outside its face the frame is the scene";
    EXPECT_EQ(d.padding, 0);
  }
}

TEST_F(ElementTest, SceneAndModeChangedWhilePlaying) {
  TempDir dir;
  const std::string scene_path = write_scene(dir, {60, 90, 200});
  const TestFrame scene = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90, nullptr, {60, 90, 200}, franck_model().get());
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  h.process_bytes(face);
  h.set("target-scene", scene_path);
  ModelsReady ready;
  ASSERT_FALSE(after_new_models(h, face, &ready).empty()) << "the scene was not taken up";
  EXPECT_EQ(ready.target_scene, scene_path);
  EXPECT_TRUE(h.take_warnings().empty());
  h.set("mode", "expression-transfer");
  const std::vector<guint8> out = h.process_bytes(face);
  EXPECT_EQ(compare_bytes(scene, out, scene.face_box(0.12)).colour_outside, 0) << "the frame became the scene";
  h.set("mode", "face-swap");
  EXPECT_EQ(compare_bytes(face, h.process_bytes(face), face.face_box(0.12)).colour_outside, 0) << "back to swapping";
}

// New models (and the settings a FaceSwapper is built with) are loaded in
// the background and take over at a frame; from then on the output is what
// an element started with them makes.
TEST_F(ElementTest, ModelsChangedWhilePlayingTakeOver) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  for (const auto& [property, value] : Properties{{"target-model", model_path("cap12-ibug68.aam")},
                                                  {"source-model", model_path("cap12-ibug68.aam")},
                                                  {"identity-frames", "0"},
                                                  {"quality-threshold", "0.3"}}) {
    Harness changed, started_with_it(Properties{{property, value}}), unchanged;
    for (Harness* h : {&changed, &started_with_it, &unchanged}) h->set_caps(face.info);
    for (int i = 0; i < 2; ++i) changed.process_bytes(face), unchanged.process_bytes(face);
    changed.set(property, value);
    ModelsReady ready;
    std::vector<std::vector<guint8>> after{after_new_models(changed, face, &ready)};
    ASSERT_FALSE(after[0].empty()) << property << " = " << value << " did not take over";
    // The message says what they were built from.
    if (property == "target-model") {
      EXPECT_EQ(ready.target_models, std::vector<std::string>{value});
    } else if (property == "source-model") {
      EXPECT_EQ(ready.source_model, value);
    } else if (property == "identity-frames") {
      EXPECT_EQ(ready.identity_frames, std::stoi(value));
    } else {
      EXPECT_EQ(ready.quality_threshold, std::stod(value));
    }
    for (int i = 0; i < 2; ++i) after.push_back(changed.process_bytes(face));
    bool differs = false;
    for (size_t i = 0; i < after.size(); ++i) {
      EXPECT_EQ(after[i], started_with_it.process_bytes(face)) << property << ", frame " << i << " after the change";
      differs = differs || after[i] != unchanged.process_bytes(face);
    }
    if (property != "quality-threshold") {  // a lower threshold changes nothing on a face this clear
      EXPECT_TRUE(differs) << property << " = " << value << " changed nothing";
    }
    EXPECT_TRUE(changed.take_warnings().empty());
    if (contains(property, "model")) {
      gchar* got = nullptr;
      g_object_get(changed.element, property.c_str(), &got, nullptr);
      EXPECT_EQ(std::string(got), value);
      g_free(got);
    }
  }
}

// A model that cannot be loaded while playing: a warning naming it, and the
// frames go on exactly as before with the old models.
TEST_F(ElementTest, ModelThatFailsToLoadWhilePlayingKeepsTheOldOnes) {
  TempDir dir;
  const std::string garbage = dir.file("garbage.aam");
  {
    std::FILE* f = std::fopen(garbage.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    for (int i = 0; i < 4096; ++i) std::fputc((i * 7919) & 0xff, f);
    std::fclose(f);
  }
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  for (const auto& [property, path] : Properties{{"target-model", "/nonexistent.aam"}, {"source-model", garbage}}) {
    Harness changed, unchanged;
    changed.set_caps(face.info);
    unchanged.set_caps(face.info);
    for (int i = 0; i < 2; ++i) EXPECT_EQ(changed.process_bytes(face), unchanged.process_bytes(face));
    changed.set(property, path);
    GstMessage* warning = wait_message(changed.bus, GST_MESSAGE_WARNING, 10 * GST_SECOND);
    ASSERT_NE(warning, nullptr) << "no warning for " << path;
    const Problem p = problem_of(warning);
    gst_message_unref(warning);
    EXPECT_TRUE(contains(p.text, path)) << p.text;
    EXPECT_TRUE(contains(p.text, property)) << p.text;
    EXPECT_EQ(p.domain, GST_RESOURCE_ERROR);
    for (int i = 0; i < 3; ++i) {
      FrameMessage m;
      EXPECT_EQ(changed.process_bytes(face, &m), unchanged.process_bytes(face)) << "the old models are in use";
      EXPECT_TRUE(m.tracked);
      EXPECT_FALSE(m.detected);
    }
  }
}

TEST_F(ElementTest, RepeatedStateChanges) {
  GstElement* pipeline = gst_parse_launch(
      "videotestsrc num-buffers=5 ! video/x-raw,format=RGBx,width=320,height=240 ! aamfaceswap name=swap ! "
      "fakesink",
      nullptr);
  ASSERT_NE(pipeline, nullptr);
  GstBus* bus = gst_element_get_bus(pipeline);
  for (int run = 0; run < 4; ++run) {
    ASSERT_NE(gst_element_set_state(pipeline, GST_STATE_PLAYING), GST_STATE_CHANGE_FAILURE);
    const BusMessages m = run_to_end(bus, 30 * GST_SECOND);
    EXPECT_TRUE(m.eos) << "run " << run;
    EXPECT_EQ(m.frames.size(), 5u) << "run " << run;
    EXPECT_TRUE(m.errors.empty());
    ASSERT_EQ(gst_element_set_state(pipeline, GST_STATE_NULL), GST_STATE_CHANGE_SUCCESS);
  }
  // Up and down with no data, and with a model change still loading.
  GstElement* swap = gst_bin_get_by_name(GST_BIN(pipeline), "swap");
  for (int run = 0; run < 4; ++run) {
    ASSERT_NE(gst_element_set_state(pipeline, GST_STATE_PAUSED), GST_STATE_CHANGE_FAILURE);
    g_object_set(swap, "target-model", model_path(run % 2 ? "cap12-ibug68.aam" : "franck-ibug68.aam").c_str(),
                 nullptr);
    ASSERT_EQ(gst_element_set_state(pipeline, GST_STATE_NULL), GST_STATE_CHANGE_SUCCESS);
  }
  GstElement* alone = gst_element_factory_make("aamfaceswap", nullptr);
  gst_object_ref_sink(alone);
  for (int run = 0; run < 5; ++run) {
    EXPECT_EQ(gst_element_set_state(alone, GST_STATE_PLAYING), GST_STATE_CHANGE_SUCCESS);
    EXPECT_EQ(gst_element_set_state(alone, GST_STATE_NULL), GST_STATE_CHANGE_SUCCESS);
  }
  gst_object_unref(alone);
  gst_object_unref(swap);
  gst_object_unref(bus);
  gst_object_unref(pipeline);
}
