// Live property changes while buffers flow: a thread makes several thousand
// changes of every kind (per-frame settings, both models, the tracking
// settings, where detection runs) while frames are pushed. Every frame must
// come out, no warning may be posted (every value is valid), and the values
// read back at the end are the last ones set. Run under ThreadSanitizer by
// scripts/tsan.sh (docs/reliability.md): no report may involve the
// element's own state.
#include <atomic>
#include <thread>

#include "gst_test_support.h"

using namespace gsttest;

namespace {

std::string weights_text(double first) {
  std::string w = "<";
  for (int i = 0; i < 68; ++i) w += (i ? ", " : "") + std::to_string(i % 3 == 0 ? first : 1.0);
  return w + ">";
}

}  // namespace

TEST_F(ElementTest, ThousandsOfLivePropertyChangesWhileBuffersFlow) {
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_BGRx, 640, 480, 90);
  Harness h;
  h.set_caps(frame.info);
  const std::string franck = model_path("franck-ibug68.aam"), cap12 = model_path("cap12-ibug68.aam"),
                    generic = model_path("generic-ibug68.aam");
  const int changes = 3000;
  std::atomic<bool> done{false};
  std::atomic<int> made{0};
  std::thread setter([&] {
    for (int i = 0; i < changes; ++i) {
      GObject* e = G_OBJECT(h.element);
      switch (i % 12) {
        case 0: g_object_set(e, "alpha", (i % 11) / 10.0, nullptr); break;
        case 1: gst_util_set_object_arg(e, "landmark-weights", weights_text(1 + i % 4).c_str()); break;
        case 2: g_object_set(e, "feather", (i % 5) / 10.0, "smoothing", (i % 9) / 10.0, nullptr); break;
        case 3: g_object_set(e, "color-transfer", (gboolean) (i % 2), nullptr); break;
        case 4: gst_util_set_object_arg(e, "mode", i % 24 < 12 ? "track" : "face-swap"); break;
        case 5: gst_util_set_object_arg(e, "conceal", i % 3 == 0 ? "blur" : (i % 3 == 1 ? "pixelate" : "none")); break;
        case 6: g_object_set(e, "max-faces", 1 + i % 8, "linger-frames", i % 20, nullptr); break;
        case 7: g_object_set(e, "detection-interval", 1 + i % 5, nullptr); break;
        case 8: gst_util_set_object_arg(e, "detection", i % 24 < 12 ? "background" : "synchronous"); break;
        case 9: g_object_set(e, "post-messages", (gboolean) (i % 2), nullptr); break;
        case 10:
          // The model files and the build settings every 10th time round:
          // each starts a load in the background.
          if (i % 120 == 10) g_object_set(e, "target-model", i % 240 < 120 ? cap12.c_str() : franck.c_str(), nullptr);
          if (i % 360 == 10) g_object_set(e, "source-model", i % 720 < 360 ? cap12.c_str() : generic.c_str(), nullptr);
          if (i % 240 == 130) g_object_set(e, "identity-frames", 50 + i % 100, "quality-threshold", -1.0, nullptr);
          break;
        default:
          if (i % 240 == 11) gst_util_set_object_arg(e, "target-models", ("<" + franck + ", " + cap12 + ">").c_str());
          if (i % 240 == 131) gst_util_set_object_arg(e, "target-models", "<>");
          break;
      }
      ++made;
    }
    done = true;
  });
  int frames = 0;
  // Frames flow until the changes are all made (and at least a few frames).
  while (!done || frames < 10) {
    GstBuffer* out = h.process(frame);
    ASSERT_NE(out, nullptr);
    gst_buffer_unref(out);
    h.collect();
    ++frames;
  }
  setter.join();
  EXPECT_EQ(made, changes);
  EXPECT_TRUE(h.take_warnings().empty());
  EXPECT_TRUE(h.errors.empty());
  // The last values set are the ones in use.
  gdouble alpha = -1;
  gint max_faces = 0;
  g_object_get(h.element, "alpha", &alpha, "max-faces", &max_faces, nullptr);
  EXPECT_DOUBLE_EQ(alpha, ((changes - 12) % 11) / 10.0);
  EXPECT_EQ(max_faces, 1 + (changes - 6) % 8);
  std::printf("%d changes made while %d frames flowed\n", changes, frames);
}
