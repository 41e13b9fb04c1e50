// Helpers for the aamfaceswap element tests: frames with a rendered face in
// any of the element's formats and strides, a harness around the element,
// its per-frame messages, and a count of GLib warnings and criticals.
#pragma once

#include <gst/check/gstharness.h>
#include <gst/gst.h>
#include <gst/video/video.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "aam/model.h"
#include "aam/pixel_layout.h"

namespace gsttest {

// The shipped model file `name` (AAMFACESWAP_MODEL_DIR, set by meson).
std::string model_path(const std::string& name);
// The shipped generic model, loaded once: renders the test faces.
std::shared_ptr<const aam::Model> generic_model();
std::shared_ptr<const aam::Model> franck_model();

// The element's byte layout for a packed RGB format.
aam::PixelLayout layout_of(GstVideoFormat format);
// The packed RGB formats the element accepts.
const std::vector<GstVideoFormat>& element_formats();
// The Y'CbCr formats it accepts.
const std::vector<GstVideoFormat>& yuv_formats();
bool is_yuv(GstVideoFormat format);

// A frame's bytes with everything known about them. Colour bytes hold the
// background and the face; the other byte of a 4-byte pixel holds `other`;
// row padding holds `padding`.
struct TestFrame {
  GstVideoInfo info;            // strides and offsets of the bytes
  std::vector<guint8> bytes;
  aam::Shape face;              // landmarks of the rendered face (empty: no face)
  std::vector<aam::Shape> faces;  // every face drawn (make_frame's first, then add_face's)
  guint8 other = 0, padding = 0;

  // A new buffer holding a copy of the bytes, with a GstVideoMeta giving the
  // strides, and `pts` / `duration`.
  GstBuffer* buffer(GstClockTime pts, GstClockTime duration = 40 * GST_MSECOND) const;
  cv::Rect face_box(double margin) const;  // the face's bounding box, grown by margin × its width
};

// A width × height frame of `format` (with `align` padding when given)
// filled with `background` (R, G, B) and, if face_scale > 0, the mean face of
// `model` drawn at that pose scale centred at (cx, cy) (the frame centre
// when negative). A Y'CbCr frame is drawn in BGRx and converted by
// GstVideoConverter (the caps' default matrix); its padding bytes hold
// `padding` all the same.
TestFrame make_frame(GstVideoFormat format, int width, int height, double face_scale,
                     const GstVideoAlignment* align = nullptr, cv::Vec3b background = {150, 120, 90},
                     const aam::Model* model = nullptr, double cx = -1, double cy = -1);
// A packed RGB frame (its faces drawn) converted into a Y'CbCr `format` by
// GstVideoConverter, with `align` padding holding `padding`.
TestFrame converted(const TestFrame& packed, GstVideoFormat format, const GstVideoAlignment* align = nullptr);
// Draws one more mean face of `model` (the generic one by default) into `f`.
void add_face(TestFrame& f, double scale, double cx, double cy, const aam::Model* model = nullptr);
// The same frame as a BGR cv::Mat (for writing image files).
cv::Mat bgr_frame(int width, int height, double face_scale, cv::Vec3b background, const aam::Model& model);

// Bytes of a frame of `from` converted by GstVideoConverter into `to` (the
// same size; its own strides and offsets).
std::vector<guint8> convert_bytes(const GstVideoInfo& from, const std::vector<guint8>& bytes, const GstVideoInfo& to);

// Bytes of an output buffer, mapped with its video meta.
std::vector<guint8> buffer_bytes(GstBuffer* buffer);

// What differs between input and output, by kind of byte.
// On Y'CbCr, colour bytes are the samples of every component, a chroma
// sample inside the box when any pixel it covers is.
struct ByteDiff {
  long colour_inside = 0;   // colour bytes inside the allowed box
  long colour_outside = 0;  // colour bytes outside it
  long other = 0;           // alpha / x bytes anywhere
  long padding = 0;         // row padding and any byte past the rows
};
ByteDiff compare_bytes(const TestFrame& in, const std::vector<guint8>& out, const cv::Rect& allowed);

// One face of a message's "faces" array.
struct FaceMessage {
  int id = -1, target = -2;
  bool tracked = false, started = false, vouched = false, swapped = false, concealed = false;
  double quality = -1;
  cv::Rect region;
  size_t landmarks = 0;  // values (2 per landmark)
};

// One "aamfaceswap" element message.
struct FrameMessage {
  std::vector<FaceMessage> faces;
  GstClockTime timestamp = GST_CLOCK_TIME_NONE, stream_time = GST_CLOCK_TIME_NONE,
               running_time = GST_CLOCK_TIME_NONE, duration = GST_CLOCK_TIME_NONE;
  bool tracked = false, detected = false;
  double quality = -1, alpha = -1;
  double pose_scale = 0, pose_angle = 0, pose_x = 0, pose_y = 0;
  int width = 0, height = 0;
  std::vector<double> landmarks;  // x0, y0, x1, y1, ...
};
// Parses a message; false if it is not an "aamfaceswap" element message.
bool parse_frame_message(GstMessage* message, FrameMessage& out);
// An "aamfaceswap-models-ready" element message: new models, built in the
// background, take over at the next frame.
struct ModelsReady {
  std::string source_model, target_scene;  // target_scene: "" for none
  std::vector<std::string> target_models;
  int identity_frames = -1;
  double quality_threshold = NAN;
};
// Parses a message; false if it is not an "aamfaceswap-models-ready" message.
bool parse_models_ready(GstMessage* message, ModelsReady& out);
// A warning or error message.
struct Problem {
  std::string text, debug;
  GQuark domain = 0;
  int code = 0;
};
// Every queued message of `bus`, popped: the frame messages in order, and
// the warnings and errors.
struct BusMessages {
  std::vector<FrameMessage> frames;
  std::vector<Problem> warnings, errors;
  std::vector<ModelsReady> models_ready;
  bool eos = false;
};
BusMessages pop_messages(GstBus* bus);
// Pops messages of a running pipeline's bus until EOS or an error (or
// `timeout` without any message).
BusMessages run_to_end(GstBus* bus, GstClockTime timeout);
Problem problem_of(GstMessage* message);
// Waits up to `timeout` for a message of `types` (caller unrefs; null on timeout).
GstMessage* wait_message(GstBus* bus, GstMessageType types, GstClockTime timeout);

bool contains(const std::string& haystack, const std::string& needle);

// aamfaceswap in a GstHarness, with the given properties (strings, as on a
// gst-launch line) set before it starts, and a bus for its messages.
// Detection is synchronous unless the properties set it.
using Properties = std::vector<std::pair<std::string, std::string>>;
class Harness {
 public:
  explicit Harness(const Properties& properties = {});
  ~Harness();
  Harness(const Harness&) = delete;
  Harness& operator=(const Harness&) = delete;

  void set_caps(const GstVideoInfo& info, int fps = 25);
  // Pushes a copy of `frame` (pts from its frame number) and pulls the
  // output; returns the output buffer (owned by the caller).
  GstBuffer* process(const TestFrame& frame);
  // The same, keeping only the output bytes and the frame's message.
  std::vector<guint8> process_bytes(const TestFrame& frame, FrameMessage* message = nullptr);
  // Pops the bus: returns the frame messages, keeps warnings and errors.
  std::vector<FrameMessage> collect();
  // Waits up to `timeout` for the element to say that new models (built in
  // the background after a property change) are ready: true, with the
  // message in `ready`. False on time-out, or when a warning comes first
  // (they could not be built; it is kept in `warnings`). Frame messages
  // popped meanwhile are kept for collect().
  bool wait_for_models_ready(GstClockTime timeout, ModelsReady* ready = nullptr);
  // The texts of the warnings collected so far, which are then forgotten.
  std::vector<std::string> take_warnings();
  void set(const std::string& property, const std::string& value);

  GstHarness* h = nullptr;
  GstElement* element = nullptr;
  GstBus* bus = nullptr;
  int frame_number = 0;
  std::vector<Problem> warnings, errors;

 private:
  std::vector<FrameMessage> held_frames_;  // popped by wait_for_models_ready
};

// One run of a pipeline to EOS, for the benchmarks: the element named "el"
// is timed by buffer probes on its pads (how long each buffer spends inside
// it), and its frame messages, read in the streaming thread before the
// buffer leaves, tell whether the frame had a tracked face.
struct TimedRun {
  int frames = 0, tracked = 0;
  double seconds = 0;                        // first buffer in to last buffer out
  double wall_ms = 0, cpu_ms = 0;            // per frame, the whole pipeline (wall, and the process's CPU time)
  std::vector<double> cost_ms, tracked_ms;   // per frame, and per tracked frame, inside the element
  bool ok = false;                           // reached EOS
};
// Prints why when the pipeline cannot be built or ends in an error.
TimedRun run_timed(const std::string& description);

// GLib warnings and criticals seen so far (counted by a log writer that
// main() installs; criticals fail the running test).
int glib_warnings();
int glib_criticals();
void install_log_counter();

// Base of the element tests: fails a test during which GLib logged a
// critical (a g_return_if_fail in GStreamer or the element).
class ElementTest : public ::testing::Test {
 protected:
  void SetUp() override { criticals_ = glib_criticals(); }
  void TearDown() override { EXPECT_EQ(glib_criticals(), criticals_) << "GLib criticals were logged"; }

 private:
  int criticals_ = 0;
};

}  // namespace gsttest
