// aamfaceswap's properties: documented ranges and defaults, refusals of bad
// values (the old value stays), changes while playing that take effect on
// the next frame, alpha driven by a GstController, and properties set from
// another thread while buffers flow.
#include <gst/controller/controller.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "aam/face_swap.h"
#include "aam/scheme.h"
#include "gst_test_support.h"

using namespace gsttest;

namespace {

GstElement* new_element() {
  GstElement* e = gst_element_factory_make("aamfaceswap", nullptr);
  EXPECT_NE(e, nullptr);
  return GST_ELEMENT(gst_object_ref_sink(e));
}

GParamSpec* pspec_of(GstElement* e, const char* name) {
  GParamSpec* p = g_object_class_find_property(G_OBJECT_GET_CLASS(e), name);
  EXPECT_NE(p, nullptr) << name;
  return p;
}

void set_weights(GstElement* e, const std::vector<double>& w) {
  GValue array = G_VALUE_INIT;
  g_value_init(&array, GST_TYPE_ARRAY);
  for (double x : w) {
    GValue v = G_VALUE_INIT;
    g_value_init(&v, G_TYPE_DOUBLE);
    g_value_set_double(&v, x);
    gst_value_array_append_and_take_value(&array, &v);
  }
  g_object_set_property(G_OBJECT(e), "landmark-weights", &array);
  g_value_unset(&array);
}

std::vector<double> get_weights(GstElement* e) {
  GValue array = G_VALUE_INIT;
  g_value_init(&array, GST_TYPE_ARRAY);
  g_object_get_property(G_OBJECT(e), "landmark-weights", &array);
  std::vector<double> w;
  for (guint i = 0; i < gst_value_array_get_size(&array); ++i)
    w.push_back(g_value_get_double(gst_value_array_get_value(&array, i)));
  g_value_unset(&array);
  return w;
}

double get_double(GstElement* e, const char* name) {
  double v = 0;
  g_object_get(e, name, &v, nullptr);
  return v;
}

// Weights on the eyes' and nose's points only: a placement unlike the default.
std::vector<double> eyes_and_nose_weights() {
  std::vector<double> w(68, 0.0);
  for (int i = 27; i <= 47; ++i) w[i] = 1.0;
  return w;
}

std::vector<std::string> warning_texts(GstBus* bus) {
  std::vector<std::string> texts;
  for (const Problem& p : pop_messages(bus).warnings) texts.push_back(p.text);
  return texts;
}

bool any_contains(const std::vector<std::string>& texts, const std::string& needle) {
  for (const auto& t : texts)
    if (contains(t, needle)) return true;
  return false;
}

}  // namespace

TEST_F(ElementTest, PropertiesDocumentTheirRangesAndDefaults) {
  GstElement* e = new_element();
  struct DoubleSpec {
    const char* name;
    double min, max, def;
  };
  for (const DoubleSpec& d : {DoubleSpec{"alpha", 0, 1, 0.6}, DoubleSpec{"feather", 0, 0.5, aam::CompositorOptions().feather},
                              DoubleSpec{"smoothing", 0, 0.95, aam::CompositorOptions().placement_smoothing}, DoubleSpec{"quality-threshold", -1, 1, -1}}) {
    GParamSpec* p = pspec_of(e, d.name);
    ASSERT_TRUE(G_IS_PARAM_SPEC_DOUBLE(p)) << d.name;
    EXPECT_EQ(G_PARAM_SPEC_DOUBLE(p)->minimum, d.min) << d.name;
    EXPECT_EQ(G_PARAM_SPEC_DOUBLE(p)->maximum, d.max) << d.name;
    EXPECT_EQ(G_PARAM_SPEC_DOUBLE(p)->default_value, d.def) << d.name;
    EXPECT_EQ(get_double(e, d.name), d.def) << d.name;
  }
  EXPECT_TRUE(pspec_of(e, "alpha")->flags & GST_PARAM_CONTROLLABLE);

  GParamSpec* frames = pspec_of(e, "identity-frames");
  ASSERT_TRUE(G_IS_PARAM_SPEC_INT(frames));
  EXPECT_EQ(G_PARAM_SPEC_INT(frames)->default_value, aam::SwapOptions().identity_frames);
  EXPECT_EQ(G_PARAM_SPEC_INT(frames)->minimum, 0);
  for (const char* b : {"color-transfer", "post-messages"}) {
    GParamSpec* p = pspec_of(e, b);
    ASSERT_TRUE(G_IS_PARAM_SPEC_BOOLEAN(p));
    EXPECT_TRUE(G_PARAM_SPEC_BOOLEAN(p)->default_value) << b;
  }

  GParamSpec* mode = pspec_of(e, "mode");
  ASSERT_TRUE(G_IS_PARAM_SPEC_ENUM(mode));
  EXPECT_STREQ(g_type_name(G_PARAM_SPEC_VALUE_TYPE(mode)), "GstAamFaceSwapMode");
  GEnumClass* modes = G_PARAM_SPEC_ENUM(mode)->enum_class;
  EXPECT_STREQ(g_enum_get_value(modes, G_PARAM_SPEC_ENUM(mode)->default_value)->value_nick, "face-swap");
  for (const char* nick : {"face-swap", "expression-transfer", "track"})
    EXPECT_NE(g_enum_get_value_by_nick(modes, nick), nullptr) << nick;

  EXPECT_TRUE(GST_IS_PARAM_SPEC_ARRAY_LIST(pspec_of(e, "landmark-weights")));
  EXPECT_TRUE(get_weights(e).empty()) << "empty: the scheme's defaults";

  gchar *source = nullptr, *target = nullptr, *scene = nullptr;
  g_object_get(e, "source-model", &source, "target-model", &target, "target-scene", &scene, nullptr);
  EXPECT_EQ(std::string(source), model_path("generic-ibug68.aam"));
  EXPECT_EQ(std::string(target), model_path("franck-ibug68.aam"));
  EXPECT_EQ(scene, nullptr);
  g_free(source);
  g_free(target);

  // Every property can be changed while playing.
  guint n = 0;
  GParamSpec** all = g_object_class_list_properties(G_OBJECT_GET_CLASS(e), &n);
  for (guint i = 0; i < n; ++i) {
    if (all[i]->owner_type == G_OBJECT_TYPE(e)) {
      EXPECT_TRUE(all[i]->flags & GST_PARAM_MUTABLE_PLAYING) << all[i]->name;
    }
  }
  g_free(all);

  // Unsetting a model goes back to the shipped one.
  g_object_set(e, "source-model", "/elsewhere.aam", nullptr);
  g_object_set(e, "source-model", nullptr, nullptr);
  g_object_get(e, "source-model", &source, nullptr);
  EXPECT_EQ(std::string(source), model_path("generic-ibug68.aam"));
  g_free(source);
  gst_object_unref(e);
}

TEST_F(ElementTest, OutOfRangeValuesAreRefusedAndTheOldOnesKept) {
  GstElement* e = new_element();
  g_object_set(e, "alpha", 0.25, nullptr);
  EXPECT_EQ(get_double(e, "alpha"), 0.25);
  struct Bad {
    const char* name;
    double value, kept;
  };
  for (const Bad& b : {Bad{"alpha", 1.5, 0.25}, Bad{"alpha", -0.1, 0.25}, Bad{"feather", 0.6, aam::CompositorOptions().feather},
                       Bad{"smoothing", 0.99, aam::CompositorOptions().placement_smoothing}, Bad{"quality-threshold", 1.5, -1}}) {
    const int warnings = glib_warnings();
    g_object_set(e, b.name, b.value, nullptr);
    EXPECT_EQ(get_double(e, b.name), b.kept) << b.name << " = " << b.value;
    EXPECT_EQ(glib_warnings(), warnings + 1) << "GObject warns about " << b.name << " = " << b.value;
  }
  const int warnings = glib_warnings();
  g_object_set(e, "identity-frames", -1, nullptr);
  EXPECT_EQ(glib_warnings(), warnings + 1);
  gint frames = 0;
  g_object_get(e, "identity-frames", &frames, nullptr);
  EXPECT_EQ(frames, aam::SwapOptions().identity_frames);
  gst_object_unref(e);
}

// Before the models are loaded the weights are checked against the known
// schemes; refusals post a warning that names the problem.
TEST_F(ElementTest, BadLandmarkWeightsAreRefusedBeforeStart) {
  GstElement* e = new_element();
  GstBus* bus = gst_bus_new();
  gst_element_set_bus(e, bus);
  const std::vector<double> good = eyes_and_nose_weights();
  set_weights(e, good);
  EXPECT_EQ(get_weights(e), good);
  EXPECT_TRUE(warning_texts(bus).empty());

  struct Bad {
    std::vector<double> weights;
    const char* says;
  };
  std::vector<double> one(68, 0.0), zeros(68, 0.0);
  one[30] = 1;
  for (const Bad& b : {Bad{std::vector<double>(67, 1.0), "67 values"}, Bad{zeros, "all are zero"},
                       Bad{one, "at least two"}}) {
    set_weights(e, b.weights);
    EXPECT_EQ(get_weights(e), good) << b.says;
    const auto texts = warning_texts(bus);
    EXPECT_TRUE(any_contains(texts, b.says)) << "no warning saying '" << b.says << "'";
    EXPECT_TRUE(any_contains(texts, "landmark-weights"));
  }
  // Negative values and NaN are outside the array's element range: GObject
  // refuses them with a warning of its own.
  for (double bad : {-1.0, double(NAN)}) {
    std::vector<double> w = good;
    w[3] = bad;
    const int warnings = glib_warnings();
    set_weights(e, w);
    EXPECT_EQ(glib_warnings(), warnings + 1) << bad;
    EXPECT_EQ(get_weights(e), good) << bad;
  }

  set_weights(e, {});
  EXPECT_TRUE(get_weights(e).empty());
  gst_element_set_bus(e, nullptr);
  gst_object_unref(bus);
  gst_object_unref(e);
}

// While playing: good weights change the placement from the next frame on;
// bad ones are refused with a warning and the frames go on exactly as with
// the weights before. (Colour matching and placement smoothing are off: they
// would carry colours and placements of earlier frames over.)
TEST_F(ElementTest, LandmarkWeightsWhilePlaying) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  const Properties no_colour{{"color-transfer", "false"}, {"smoothing", "0"}};
  Harness changed(no_colour), reference(no_colour), defaults(no_colour);
  for (Harness* h : {&changed, &reference, &defaults}) h->set_caps(frame.info);
  for (int i = 0; i < 3; ++i) {
    const auto a = changed.process_bytes(frame), b = reference.process_bytes(frame), c = defaults.process_bytes(frame);
    EXPECT_EQ(a, c);
    EXPECT_EQ(b, c);
  }
  set_weights(changed.element, eyes_and_nose_weights());
  set_weights(reference.element, eyes_and_nose_weights());
  EXPECT_NE(changed.process_bytes(frame), defaults.process_bytes(frame)) << "the new weights moved the face";
  reference.process_bytes(frame);

  std::vector<double> zeros(68, 0.0);
  for (const std::vector<double>& bad : {std::vector<double>(70, 1.0), zeros}) {
    set_weights(changed.element, bad);
    EXPECT_EQ(get_weights(changed.element), eyes_and_nose_weights());
    const auto texts = changed.take_warnings();
    EXPECT_TRUE(any_contains(texts, "landmark-weights")) << "a warning names the property";
    FrameMessage m;
    const auto a = changed.process_bytes(frame, &m), b = reference.process_bytes(frame);
    EXPECT_TRUE(m.tracked);
    EXPECT_EQ(a, b) << "the previous weights are still in use";
    defaults.process_bytes(frame);
  }
  set_weights(changed.element, {});
  EXPECT_EQ(changed.process_bytes(frame), defaults.process_bytes(frame)) << "empty: back to the defaults";
}

// A new alpha is used from the next frame on and reported in its message.
// (Colour matching and placement smoothing are off: they carry colours and
// placements from frame to frame.)
TEST_F(ElementTest, AlphaChangesTakeEffectOnTheNextFrame) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90);
  Harness changed(Properties{{"color-transfer", "false"}, {"smoothing", "0"}});
  Harness low(Properties{{"color-transfer", "false"}, {"smoothing", "0"}});
  Harness high(Properties{{"color-transfer", "false"}, {"smoothing", "0"}, {"alpha", "1.0"}});
  for (Harness* h : {&changed, &low, &high}) h->set_caps(frame.info);
  for (int i = 0; i < 3; ++i) {
    FrameMessage m;
    EXPECT_EQ(changed.process_bytes(frame, &m), low.process_bytes(frame));
    EXPECT_DOUBLE_EQ(m.alpha, 0.6);
    high.process_bytes(frame);
  }
  g_object_set(changed.element, "alpha", 1.0, nullptr);
  for (int i = 0; i < 2; ++i) {
    FrameMessage m;
    const auto a = changed.process_bytes(frame, &m);
    EXPECT_DOUBLE_EQ(m.alpha, 1.0);
    EXPECT_EQ(a, high.process_bytes(frame));
    EXPECT_NE(a, low.process_bytes(frame));
  }
}

// Settings applied per frame: unchanged output until the change, different
// output from the next frame on.
TEST_F(ElementTest, CompositingSettingsTakeEffectOnTheNextFrame) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90);
  for (const auto& [name, value] : Properties{{"feather", "0.3"}, {"color-transfer", "false"},
                                              {"smoothing", "0.9"}, {"mode", "track"}}) {
    Harness changed, unchanged;
    changed.set_caps(frame.info);
    unchanged.set_caps(frame.info);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(changed.process_bytes(frame), unchanged.process_bytes(frame));
    if (name == "smoothing") {
      // Smoothing only shows once the face moves.
      const TestFrame moved = make_frame(GST_VIDEO_FORMAT_BGR, 640, 480, 90, nullptr, {150, 120, 90}, nullptr, 340, 250);
      changed.set(name, value);
      for (int i = 0; i < 3; ++i) changed.process_bytes(moved), unchanged.process_bytes(moved);
      EXPECT_NE(changed.process_bytes(moved), unchanged.process_bytes(moved)) << name;
      continue;
    }
    changed.set(name, value);
    EXPECT_NE(changed.process_bytes(frame), unchanged.process_bytes(frame)) << name << " = " << value;
  }
}

TEST_F(ElementTest, ExpressionTransferWithoutASceneIsRefusedWhilePlaying) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_RGBA, 640, 480, 90);
  Harness changed, unchanged;
  changed.set_caps(frame.info);
  unchanged.set_caps(frame.info);
  changed.process_bytes(frame);
  unchanged.process_bytes(frame);
  changed.set("mode", "expression-transfer");
  FrameMessage m;
  const auto a = changed.process_bytes(frame, &m);
  EXPECT_TRUE(m.tracked);
  EXPECT_EQ(a, unchanged.process_bytes(frame)) << "still swapping faces";
  EXPECT_TRUE(any_contains(changed.take_warnings(), "target-scene"));
}

TEST_F(ElementTest, PostMessagesOffStopsTheMessagesButNotTheMeta) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90);
  Harness h(Properties{{"post-messages", "false"}});
  h.set_caps(frame.info);
  for (int i = 0; i < 3; ++i) {
    GstBuffer* out = h.process(frame);
    ASSERT_NE(out, nullptr);
    EXPECT_NE(gst_buffer_get_video_region_of_interest_meta(out), nullptr);
    gst_buffer_unref(out);
  }
  EXPECT_TRUE(h.collect().empty());
  g_object_set(h.element, "post-messages", TRUE, nullptr);
  h.process_bytes(frame);  // expects the frame's message
}

// alpha follows a GstInterpolationControlSource: synced to each buffer's
// stream time before the frame is made.
TEST_F(ElementTest, ControllerDrivesAlpha) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_RGB, 640, 480, 90);
  Harness h;
  h.set_caps(frame.info);
  GstControlSource* cs = gst_interpolation_control_source_new();
  g_object_set(cs, "mode", GST_INTERPOLATION_MODE_LINEAR, nullptr);
  GstTimedValueControlSource* tv = GST_TIMED_VALUE_CONTROL_SOURCE(cs);
  gst_timed_value_control_source_set(tv, 0, 0.0);
  gst_timed_value_control_source_set(tv, GST_SECOND, 1.0);
  ASSERT_TRUE(gst_object_add_control_binding(GST_OBJECT(h.element),
                                             gst_direct_control_binding_new(GST_OBJECT(h.element), "alpha", cs)));
  for (int i = 0; i <= 25; ++i) {
    FrameMessage m;
    h.process_bytes(frame, &m);
    const double expected = i * 0.04;
    EXPECT_NEAR(m.alpha, expected, 1e-9) << "frame " << i;
    EXPECT_NEAR(get_double(h.element, "alpha"), expected, 1e-9);
    EXPECT_TRUE(m.tracked);
  }
  gst_object_unref(cs);
}

// Properties set from another thread while the streaming thread runs: every
// frame comes out, and the weights read back are always one whole array.
// The setter makes a fixed number of changes and the reader a fixed number
// of reads, and frames flow until both are done (and at least 80 frames):
// whatever the scheduling, none is made after the last frame.
TEST_F(ElementTest, SettingPropertiesFromAnotherThreadWhileBuffersFlow) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_BGRA, 640, 480, 90);
  Harness h;
  h.set_caps(frame.info);
  const std::vector<double> a(68, 1.0), b = eyes_and_nose_weights();
  const int changes = 2000;
  std::atomic<bool> set_done{false}, read_done{false};
  std::atomic<int> sets{0}, reads{0}, torn{0};
  std::thread setter([&] {
    for (int i = 0; i < changes; ++i) {
      g_object_set(h.element, "alpha", (i % 11) / 10.0, "feather", (i % 5) / 10.0, nullptr);
      set_weights(h.element, i % 2 ? a : b);
      ++sets;
    }
    set_done = true;
  });
  std::thread reader([&] {
    for (int i = 0; i < changes; ++i) {
      const std::vector<double> w = get_weights(h.element);
      if (w != a && w != b && !w.empty()) ++torn;
      ++reads;
    }
    read_done = true;
  });
  int frames = 0, tracked = 0;
  while (!set_done || !read_done || frames < 80) {
    FrameMessage m;
    const auto out = h.process_bytes(frame, &m);
    EXPECT_EQ(out.size(), frame.bytes.size());
    tracked += m.tracked;
    ++frames;
  }
  setter.join();
  reader.join();
  EXPECT_EQ(sets, changes);
  EXPECT_EQ(reads, changes);
  EXPECT_EQ(tracked, frames) << "every frame out, and tracked";
  EXPECT_EQ(torn, 0) << "of " << reads << " reads";
  EXPECT_TRUE(h.take_warnings().empty());
}
