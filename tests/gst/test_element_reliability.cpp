// The element under careless use: a value refused before the element has a
// bus still reaches the user, and stopping, flushing or going to NULL never
// waits for a model or scene that is still loading.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "gst_test_support.h"
#include "test_support.h"

using namespace gsttest;
using testing_support::TempDir;

namespace {

std::vector<std::string> warning_texts(GstBus* bus) {
  std::vector<std::string> texts;
  for (const Problem& p : pop_messages(bus).warnings) texts.push_back(p.text + " " + p.debug);
  return texts;
}

bool any_contains(const std::vector<std::string>& texts, const std::string& words) {
  for (const auto& t : texts)
    if (contains(t, words)) return true;
  return false;
}

}  // namespace

// On a gst-launch line the properties are set before the element is in a
// pipeline: a refusal then is printed at once (g_warning) and posted on the
// bus when the element starts.
TEST_F(ElementTest, ARefusalBeforeTheElementHasABusIsPostedWhenItStarts) {
  GstElement* e = gst_element_factory_make("aamfaceswap", nullptr);
  ASSERT_NE(e, nullptr);
  gst_object_ref_sink(e);
  const int before = glib_warnings();
  gst_util_set_object_arg(G_OBJECT(e), "landmark-weights", "<1.0, 1.0, 1.0>");
  EXPECT_EQ(glib_warnings(), before + 1) << "printed at once";
  GValue weights = G_VALUE_INIT;
  g_value_init(&weights, GST_TYPE_ARRAY);
  g_object_get_property(G_OBJECT(e), "landmark-weights", &weights);
  EXPECT_EQ(gst_value_array_get_size(&weights), 0u) << "the defaults stay";
  g_value_unset(&weights);
  GstBus* bus = gst_bus_new();
  gst_element_set_bus(e, bus);
  ASSERT_EQ(gst_element_set_state(e, GST_STATE_PAUSED), GST_STATE_CHANGE_SUCCESS);
  const auto texts = warning_texts(bus);
  EXPECT_TRUE(any_contains(texts, "landmark-weights")) << "posted once there is a bus";
  EXPECT_TRUE(any_contains(texts, "3 values"));
  // Posted once only.
  gst_element_set_state(e, GST_STATE_NULL);
  gst_element_set_state(e, GST_STATE_PAUSED);
  EXPECT_FALSE(any_contains(warning_texts(bus), "landmark-weights"));
  gst_element_set_state(e, GST_STATE_NULL);
  gst_element_set_bus(e, nullptr);
  gst_object_unref(bus);
  gst_object_unref(e);
}

// A scene that never finishes loading (a named pipe nobody writes to) is set
// while playing: frames go on with the old settings, and a flush and the
// change to NULL return at once instead of waiting for the load. (If they
// waited, this test would hang until its timeout.)
TEST_F(ElementTest, StoppingNeverWaitsForALoadInProgress) {
  TempDir dir;
  const std::string pipe = dir.file("scene.png");
  ASSERT_EQ(mkfifo(pipe.c_str(), 0600), 0);
  const TestFrame face = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  Harness h, unchanged;
  h.set_caps(face.info);
  unchanged.set_caps(face.info);
  EXPECT_EQ(h.process_bytes(face), unchanged.process_bytes(face));
  h.set("target-scene", pipe);
  // The load has begun once the pipe has a reader: opening it for writing
  // waits for that (if the scene were never opened, the test's timeout
  // would end it).
  const int writer = open(pipe.c_str(), O_WRONLY);
  ASSERT_GE(writer, 0) << "the scene cannot be opened for writing";
  EXPECT_EQ(h.process_bytes(face), unchanged.process_bytes(face)) << "frames go on with the old settings while it loads";
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_flush_start()));
  ASSERT_TRUE(gst_harness_push_event(h.h, gst_event_new_flush_stop(TRUE)));
  EXPECT_EQ(gst_element_set_state(h.element, GST_STATE_NULL), GST_STATE_CHANGE_SUCCESS);
  // Let the load finish (it fails: the pipe holds no image), long after the stop.
  ASSERT_EQ(write(writer, "not an image", 12), 12);
  close(writer);
}
