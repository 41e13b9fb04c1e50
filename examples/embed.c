/* Embedding aamfaceswap in an application: builds a pipeline, changes alpha
 * while it plays, and prints the element's per-frame messages.
 *
 *   embed [IMAGE]
 *
 * IMAGE is a photo with a face, frozen into a two-second video; without it
 * a test pattern plays (no face: every message says tracked=no).
 *
 * Build: cc embed.c -o embed $(pkg-config --cflags --libs gstreamer-1.0)
 */
#include <gst/gst.h>

typedef struct
{
  GMainLoop *loop;
  GstElement *swap;
  guint frames;
  int status;
} App;

static void
print_frame (const GstStructure * s)
{
  GstClockTime timestamp = 0;
  gboolean tracked = FALSE;
  gdouble quality = 0, alpha = 0;
  /* x0, y0, x1, y1, ... in pixels; empty when no face is tracked. */
  const GValue *landmarks = gst_structure_get_value (s, "landmarks");
  guint points = gst_value_array_get_size (landmarks) / 2;

  gst_structure_get (s, "timestamp", G_TYPE_UINT64, &timestamp,
      "tracked", G_TYPE_BOOLEAN, &tracked, "quality", G_TYPE_DOUBLE, &quality,
      "alpha", G_TYPE_DOUBLE, &alpha, NULL);
  g_print ("frame %" GST_TIME_FORMAT ": tracked=%s quality=%.2f alpha=%.2f "
      "landmarks=%u", GST_TIME_ARGS (timestamp), tracked ? "yes" : "no",
      quality, alpha, points);
  if (points > 30)              /* iBUG 68 point 30: the tip of the nose */
    g_print (" nose=(%.1f, %.1f)",
        g_value_get_double (gst_value_array_get_value (landmarks, 60)),
        g_value_get_double (gst_value_array_get_value (landmarks, 61)));
  g_print ("\n");
}

static gboolean
on_message (GstBus * bus, GstMessage * message, gpointer user_data)
{
  App *app = user_data;
  (void) bus;

  switch (GST_MESSAGE_TYPE (message)) {
    case GST_MESSAGE_ELEMENT:{
      const GstStructure *s = gst_message_get_structure (message);
      if (!gst_structure_has_name (s, "aamfaceswap"))
        break;
      print_frame (s);
      if (++app->frames == 25) {
        /* Any thread may set properties while the pipeline plays: the
         * element makes the next frame with the new value. */
        g_object_set (app->swap, "alpha", 0.9, NULL);
        g_print ("alpha set to 0.90 while playing\n");
      }
      break;
    }
    case GST_MESSAGE_ERROR:{
      GError *error = NULL;
      gst_message_parse_error (message, &error, NULL);
      g_printerr ("error: %s\n", error->message);
      g_error_free (error);
      app->status = 1;
      g_main_loop_quit (app->loop);
      break;
    }
    case GST_MESSAGE_EOS:
      g_main_loop_quit (app->loop);
      break;
    default:
      break;
  }
  return TRUE;
}

int
main (int argc, char **argv)
{
  App app = { NULL, NULL, 0, 0 };
  GstElement *pipeline;
  GstBus *bus;
  GError *error = NULL;

  gst_init (&argc, &argv);
  /* fakesink sync=true plays in real time (25 frames a second). */
  if (argc > 1)
    pipeline = gst_parse_launch ("filesrc name=file ! decodebin ! videoconvert "
        "! imagefreeze num-buffers=50 ! aamfaceswap name=swap "
        "! fakesink sync=true", &error);
  else
    pipeline = gst_parse_launch ("videotestsrc num-buffers=50 ! videoconvert "
        "! aamfaceswap name=swap ! fakesink sync=true", &error);
  if (pipeline == NULL) {
    g_printerr ("cannot build the pipeline: %s\n", error->message);
    return 1;
  }
  if (argc > 1) {
    GstElement *file = gst_bin_get_by_name (GST_BIN (pipeline), "file");
    g_object_set (file, "location", argv[1], NULL);
    gst_object_unref (file);
  }
  app.swap = gst_bin_get_by_name (GST_BIN (pipeline), "swap");
  app.loop = g_main_loop_new (NULL, FALSE);
  bus = gst_element_get_bus (pipeline);
  gst_bus_add_watch (bus, on_message, &app);

  if (gst_element_set_state (pipeline, GST_STATE_PLAYING) ==
      GST_STATE_CHANGE_FAILURE) {
    /* The error message (a model that cannot be loaded, say) is on the bus. */
    app.status = 1;
    while (g_main_context_iteration (NULL, FALSE));
  } else {
    g_main_loop_run (app.loop);
  }

  gst_element_set_state (pipeline, GST_STATE_NULL);
  gst_bus_remove_watch (bus);
  gst_object_unref (bus);
  gst_object_unref (app.swap);
  gst_object_unref (pipeline);
  g_main_loop_unref (app.loop);
  return app.status;
}
