// aamfaceswap as a good GStreamer citizen (issue 11): a frame it does not
// write passes through without being made writable, so that a buffer shared
// with another branch (a tee) is not copied; a frame it writes is swapped
// in a copy, leaving the shared original as it was; and its debug log says
// what became of each face, why tracking restarted and when new models took
// over, with per-frame timings at level LOG.
#include <mutex>

#include "gst_test_support.h"

using namespace gsttest;

namespace {

const guint8* data_of(GstBuffer* buf) {
  GstMapInfo map;
  if (!gst_buffer_map(buf, &map, GST_MAP_READ)) return nullptr;
  const guint8* data = map.data;
  gst_buffer_unmap(buf, &map);
  return data;
}

// Pushes `in` while another ref on it is held, as a tee's other branch
// would; returns the output buffer (owned by the caller). `in` stays the
// caller's.
GstBuffer* push_shared(Harness& h, GstBuffer* in) {
  gst_buffer_ref(in);
  EXPECT_FALSE(gst_buffer_is_writable(in));
  EXPECT_EQ(gst_harness_push(h.h, in), GST_FLOW_OK);
  GstBuffer* out = gst_harness_pull(h.h);
  EXPECT_NE(out, nullptr);
  return out;
}

// The messages of the "aamfaceswap" debug category, captured while it lives
// (at level LOG, printed nowhere else).
class LogCapture {
 public:
  LogCapture() {
    gst_debug_set_active(TRUE);
    gst_debug_remove_log_function(gst_debug_log_default);
    gst_debug_set_threshold_for_name("aamfaceswap", GST_LEVEL_LOG);
    gst_debug_add_log_function(&LogCapture::collect, this, nullptr);
  }
  ~LogCapture() {
    gst_debug_remove_log_function_by_data(this);
    gst_debug_unset_threshold_for_name("aamfaceswap");
    gst_debug_add_log_function(gst_debug_log_default, nullptr, nullptr);
  }
  // "LEVEL message" lines logged so far, which are then forgotten.
  std::vector<std::string> take() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::string> lines;
    lines.swap(lines_);
    return lines;
  }

 private:
  static void collect(GstDebugCategory* category, GstDebugLevel level, const gchar*, const gchar*, gint, GObject*,
                      GstDebugMessage* message, gpointer data) {
    if (std::string(gst_debug_category_get_name(category)) != "aamfaceswap") return;
    auto* self = static_cast<LogCapture*>(data);
    std::lock_guard<std::mutex> lock(self->mutex_);
    self->lines_.push_back(std::string(gst_debug_level_get_name(level)) + " " + gst_debug_message_get(message));
  }
  std::mutex mutex_;
  std::vector<std::string> lines_;
};

// Whether a line of `lines` holds `level` and every one of `says`.
bool logged(const std::vector<std::string>& lines, const std::string& level, const std::vector<std::string>& says) {
  for (const std::string& line : lines) {
    if (line.rfind(level + " ", 0) != 0) continue;
    bool all = true;
    for (const std::string& s : says) all = all && contains(line, s);
    if (all) return true;
  }
  return false;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string all;
  for (const std::string& l : lines) all += "  " + l + "\n";
  return all;
}

}  // namespace

TEST_F(ElementTest, ASharedFrameWithoutAFaceIsNotCopied) {
  const TestFrame empty = make_frame(GST_VIDEO_FORMAT_BGRx, 320, 240, 0);
  Harness h;
  h.set_caps(empty.info);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    GstBuffer* in = empty.buffer(i * 40 * GST_MSECOND);
    GstMemory* memory = gst_buffer_peek_memory(in, 0);
    const guint8* data = data_of(in);
    GstBuffer* out = push_shared(h, in);
    EXPECT_EQ(out, in) << "the same GstBuffer goes on";
    ASSERT_EQ(gst_buffer_n_memory(out), 1u);
    EXPECT_EQ(gst_buffer_peek_memory(out, 0), memory) << "with the same memory";
    EXPECT_EQ(data_of(out), data) << "not copied";
    EXPECT_EQ(buffer_bytes(out), empty.bytes);
    gst_buffer_unref(out);
    gst_buffer_unref(in);
  }
  const std::vector<FrameMessage> messages = h.collect();
  ASSERT_EQ(messages.size(), 3u) << "every frame still gets its message";
  for (const FrameMessage& m : messages) {
    EXPECT_FALSE(m.tracked);
    EXPECT_TRUE(m.faces.empty());
  }
}

TEST_F(ElementTest, ASharedFrameWithAFaceIsSwappedInACopy) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    GstBuffer* in = face.buffer(i * 40 * GST_MSECOND);
    GstBuffer* out = push_shared(h, in);
    EXPECT_NE(out, in);
    EXPECT_NE(data_of(out), data_of(in));
    EXPECT_EQ(buffer_bytes(in), face.bytes) << "the shared original is untouched";
    const ByteDiff d = compare_bytes(face, buffer_bytes(out), face.face_box(0.5));
    EXPECT_GT(d.colour_inside, 500) << "the copy is swapped";
    EXPECT_EQ(d.colour_outside, 0);
    EXPECT_EQ(d.other + d.padding, 0);
    gst_buffer_unref(out);
    gst_buffer_unref(in);
  }
  const std::vector<FrameMessage> messages = h.collect();
  ASSERT_EQ(messages.size(), 3u);
  for (const FrameMessage& m : messages) {
    ASSERT_EQ(m.faces.size(), 1u);
    EXPECT_TRUE(m.faces[0].swapped);
  }
}

// A writable frame with a face is swapped where it is.
TEST_F(ElementTest, AWritableFrameIsSwappedInPlace) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  Harness h;
  h.set_caps(face.info);
  GstBuffer* in = face.buffer(0);
  const guint8* data = data_of(in);
  ASSERT_EQ(gst_harness_push(h.h, in), GST_FLOW_OK);
  GstBuffer* out = gst_harness_pull(h.h);
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(data_of(out), data);
  EXPECT_GT(compare_bytes(face, buffer_bytes(out), face.face_box(0.5)).colour_inside, 500);
  gst_buffer_unref(out);
}

TEST_F(ElementTest, TheDebugLogSaysWhatBecameOfEachFace) {
  LogCapture log;
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  const TestFrame empty = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 0);
  Harness h(Properties{{"linger-frames", "3"}});
  h.set_caps(face.info);
  for (int i = 0; i < 2; ++i) gst_buffer_unref(h.process(face));
  std::vector<std::string> lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"face 1 found at", "quality"})) << joined(lines);
  EXPECT_TRUE(logged(lines, "DEBUG", {"face 1 vouched for"})) << joined(lines);
  EXPECT_TRUE(logged(lines, "LOG", {"1 face(s), 1 swapped, frame written", "track", "total", "ms"}))
      << joined(lines);

  gst_buffer_unref(h.process(empty));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"face 1 lost at", "lingers there up to 3 frames"})) << joined(lines);
  EXPECT_TRUE(logged(lines, "DEBUG", {"face 1 now untouched (was swapped)"})) << joined(lines);

  gst_buffer_unref(h.process(face));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"face 1 re-detected at", "its track resumes"})) << joined(lines);

  for (int i = 0; i < 6; ++i) gst_buffer_unref(h.process(empty));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"face 1 lost"})) << joined(lines);
  EXPECT_TRUE(logged(lines, "INFO", {"face 1 gone: its track ended"})) << joined(lines);
  EXPECT_TRUE(logged(lines, "LOG", {"0 face(s)", "frame untouched"})) << joined(lines);
  EXPECT_TRUE(logged(lines, "LOG", {"nothing to write: the buffer goes on as it is"})) << joined(lines);

  // A face found again after its track ended is someone new.
  gst_buffer_unref(h.process(face));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"face 2 found at"})) << joined(lines);

  // Each cause of a track reset, named.
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_flush_start()));
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_flush_stop(TRUE)));
  GstSegment segment;
  gst_segment_init(&segment, GST_FORMAT_TIME);
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_segment(&segment)));
  gst_buffer_unref(h.process(face));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"tracking restarts: flush, new segment", "1 face(s) forgotten"}))
      << joined(lines);

  GstBuffer* discont = face.buffer(h.frame_number++ * 40 * GST_MSECOND);
  GST_BUFFER_FLAG_SET(discont, GST_BUFFER_FLAG_DISCONT);
  ASSERT_EQ(gst_harness_push(h.h, discont), GST_FLOW_OK);
  gst_buffer_unref(gst_harness_pull(h.h));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"tracking restarts: discont buffer"})) << joined(lines);

  const TestFrame smaller = make_frame(GST_VIDEO_FORMAT_BGRx, 320, 240, 45);
  h.set_caps(smaller.info);
  gst_buffer_unref(h.process(smaller));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"tracking restarts: ", "new caps with another frame size"})) << joined(lines);

  // New models, built in the background, take over at a frame.
  h.set("target-model", model_path("cap12-ibug68.aam"));
  ASSERT_TRUE(h.wait_for_models_ready(10 * GST_SECOND)) << "the new models were not built";
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"new models ready (1 target model(s))", "take over at the next frame"}))
      << joined(lines);
  gst_buffer_unref(h.process(smaller));
  lines = log.take();
  EXPECT_TRUE(logged(lines, "INFO", {"new models and settings take over"})) << joined(lines);
}

// mode=track with draw-landmarks=false writes nothing: a shared frame with a
// face goes on as a new GstBuffer (for its meta) over the same memory.
TEST_F(ElementTest, TrackingWithoutDrawingNeverCopiesTheFrame) {
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  Harness h(Properties{{"mode", "track"}, {"draw-landmarks", "false"}});
  h.set_caps(face.info);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    GstBuffer* in = face.buffer(i * 40 * GST_MSECOND);
    GstMemory* memory = gst_buffer_peek_memory(in, 0);
    const guint8* data = data_of(in);
    GstBuffer* out = push_shared(h, in);
    ASSERT_EQ(gst_buffer_n_memory(out), 1u);
    EXPECT_EQ(gst_buffer_peek_memory(out, 0), memory) << "the same memory";
    EXPECT_EQ(data_of(out), data) << "not copied";
    EXPECT_EQ(buffer_bytes(out), face.bytes);
    EXPECT_NE(gst_buffer_get_video_region_of_interest_meta_id(out, 1), nullptr) << "the face's meta";
    EXPECT_EQ(gst_buffer_get_video_region_of_interest_meta_id(in, 1), nullptr) << "not on the shared original";
    gst_buffer_unref(out);
    gst_buffer_unref(in);
  }
  const std::vector<FrameMessage> messages = h.collect();
  ASSERT_EQ(messages.size(), 3u);
  for (const FrameMessage& m : messages) {
    EXPECT_TRUE(m.tracked);
    ASSERT_EQ(m.faces.size(), 1u);
    EXPECT_FALSE(m.faces[0].swapped);
  }
  // Drawing on again draws at the next frame.
  h.set("draw-landmarks", "true");
  std::vector<guint8> drawn = h.process_bytes(face);
  EXPECT_GT(compare_bytes(face, drawn, face.face_box(0.2)).colour_inside, 68);
}
