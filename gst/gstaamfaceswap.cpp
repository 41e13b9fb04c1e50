/* aamfaceswap: face swap and expression transfer with Active Appearance Models.
 *
 * This library is free software; you can redistribute it and/or modify it
 * under the terms of the GNU Lesser General Public License as published by
 * the Free Software Foundation; either version 2.1 of the License, or (at
 * your option) any later version.
 */

/**
 * SECTION:element-aamfaceswap
 * @title: aamfaceswap
 *
 * Tracks every face in the video with an Active Appearance Model (the
 * source-model), transfers each one's expression onto another person's
 * model (the target-model, or the target-models given to faces in turn) and
 * composites the result into the frame, in place: the target's face replaces
 * each tracked one (mode face-swap), or every frame shows a still photo of
 * the target wearing the tracked expression (mode expression-transfer), or
 * only the tracked landmarks are drawn (mode track). Up to max-faces faces
 * are tracked at once, each with an id of its own that stays while it is
 * tracked; new faces are looked for by a face detector which, from a live
 * source such as a camera, runs in a thread of its own so that a frame never
 * waits for it, and from a file runs in the streaming thread so that no frame
 * misses a detection (#GstAamFaceSwap:detection). Only fits the element can
 * vouch for are drawn on. With
 * #GstAamFaceSwap:conceal, every face that is not swapped (not yet tracked,
 * not vouched for, beyond max-faces, or just lost) is blurred or pixelated
 * instead of being shown bare, and the head around every swapped face is
 * hidden too (#GstAamFaceSwap:conceal-surroundings), since a recogniser can
 * still know a person by what a pasted face leaves of them. Frames without a face pass through unchanged,
 * and without being made writable: a buffer shared with another branch (a
 * tee) is copied only when something is drawn into it.
 * It works in place on Y'CbCr (I420, YV12, NV12, NV21, YUY2, UYVY, Y42B,
 * Y444, with the caps' matrix and range) and on packed RGB, at any size and
 * stride, so it needs no videoconvert in front of a camera, a decoder or an
 * encoder. Only the faces' regions are written (luma and chroma samples, or
 * colour bytes): alpha and padding bytes never are.
 *
 * The models are loaded when the element starts (READY to PAUSED); a model or
 * scene that cannot be used makes that state change fail with an error that
 * names the file. Models, scene and tracking thresholds can be changed while
 * playing: the new ones are loaded in a thread of their own and take over at
 * the next frame once ready (a failure posts a warning and keeps the old
 * ones). alpha is controllable (#GstController) and, like the other
 * per-frame settings, takes effect on the next frame.
 *
 * For every frame the element posts an element message named "aamfaceswap"
 * (unless #GstAamFaceSwap:post-messages is %FALSE) with these fields:
 *
 * * `timestamp`, `stream-time`, `running-time`, `duration` (#GstClockTime):
 *   of the buffer
 * * `faces` (#GstValueArray of #GstStructure named "face"), one per face:
 *   `id` (#gint, 0 for a detected face without a track), `tracked`,
 *   `started` (its track started or resumed in this frame), `vouched`,
 *   `swapped`, `concealed` (#gboolean), `quality` (#gdouble), `x`, `y`,
 *   `width`, `height` (#gint, the face's region in pixels), `target` (#gint,
 *   index of its target model, -1 if none) and `landmarks` (#GstValueArray of
 *   #gdouble, x0, y0, x1, y1, ... in pixels, empty unless tracked)
 * * `tracked` (#gboolean): a face is tracked in this frame; `detected`
 *   (#gboolean): a track started in this frame; and for the oldest tracked
 *   face: `quality` (#gdouble), `landmarks` (as above), and `pose-scale`,
 *   `pose-angle`, `pose-x`, `pose-y` (#gdouble): the similarity placing the
 *   model's reference shape (unit RMS radius) on the face (scale in pixels,
 *   rotation in radians, centre in pixels); 0 when no face is tracked
 * * `alpha` (#gdouble): the alpha this frame was made with
 * * `width`, `height` (#gint): of the frame
 *
 * When new models, loaded in the background after a change of source-model,
 * target-model(s), target-scene, identity-frames or quality-threshold while
 * playing, are ready, the element posts an element message named
 * "aamfaceswap-models-ready" (whatever #GstAamFaceSwap:post-messages says):
 * they take over at the next frame. Its fields say what they were built
 * from: `source-model` (#gchararray), `target-models` (#GstValueArray of
 * #gchararray, the target models in the order faces get them),
 * `target-scene` (#gchararray, %NULL if none), `identity-frames` (#gint) and
 * `quality-threshold` (#gdouble). Models that cannot be built post a warning
 * instead. (The models loaded when the element starts are in use when the
 * state change returns: no message.)
 *
 * Each buffer carries a #GstVideoRegionOfInterestMeta of type "face" for
 * every face tracked or detected in it, and for every region concealed,
 * whose id is the face's id (0 for a detected face without a track), with a parameter structure
 * "aamfaceswap" holding `outcome` ("swapped", "concealed", "drawn" or
 * "untouched") and `quality`.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 v4l2src ! aamfaceswap alpha=0.8 conceal=blur ! videoconvert ! autovideosink
 * ]| Live face swap from a webcam onto the shipped target model, hiding any
 * face that cannot be swapped; the element works on the camera's YUY2.
 * |[
 * gst-launch-1.0 filesrc location=in.mp4 ! decodebin ! aamfaceswap ! x264enc ! \
 *     mp4mux ! filesink location=out.mp4
 * ]| Face swap from file to file, on the decoder's I420: no conversion.
 */

#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "gstaamfaceswap.h"

#include <atomic>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "aam/face_swap.h"
#include "aam/model_io.h"
#include "aam/swap_setup.h"
#include "aam/timing.h"

GST_DEBUG_CATEGORY_STATIC (gst_aam_face_swap_debug);
#define GST_CAT_DEFAULT gst_aam_face_swap_debug

/* The settings are guarded by the object lock, a GMutex: GLib is not built
 * for ThreadSanitizer, which cannot see its futexes, so under TSan
 * (scripts/tsan.sh) the lock is also announced to it as an acquire and a
 * release on the object. Without TSan these are the plain object lock. */
#if defined(__SANITIZE_THREAD__)
extern "C" void __tsan_acquire (void *addr);
extern "C" void __tsan_release (void *addr);
#define SETTINGS_LOCK(obj) \
  G_STMT_START { GST_OBJECT_LOCK (obj); __tsan_acquire (obj); } G_STMT_END
#define SETTINGS_UNLOCK(obj) \
  G_STMT_START { __tsan_release (obj); GST_OBJECT_UNLOCK (obj); } G_STMT_END
#else
#define SETTINGS_LOCK(obj) GST_OBJECT_LOCK (obj)
#define SETTINGS_UNLOCK(obj) GST_OBJECT_UNLOCK (obj)
#endif

#define DEFAULT_SOURCE_MODEL_FILE "generic-ibug68.aam"
#define DEFAULT_TARGET_MODEL_FILE "franck-ibug68.aam"
#define DEFAULT_PROP_MODE GST_AAM_FACE_SWAP_MODE_FACE_SWAP
#define DEFAULT_PROP_TARGET_SCENE NULL
/* The core's defaults, so that the element and aamtool agree. */
#define DEFAULT_PROP_ALPHA (aam::SwapOptions ().alpha)
#define DEFAULT_PROP_COLOR_TRANSFER (aam::CompositorOptions ().colour_transfer)
#define DEFAULT_PROP_FEATHER (aam::CompositorOptions ().feather)
#define DEFAULT_PROP_IDENTITY_FRAMES (aam::SwapOptions ().identity_frames)
#define DEFAULT_PROP_SMOOTHING (aam::CompositorOptions ().placement_smoothing)
#define DEFAULT_PROP_QUALITY_THRESHOLD (aam::TrackerOptions ().quality_threshold)
#define DEFAULT_PROP_MAX_FACES (aam::SwapOptions ().max_faces)
#define DEFAULT_PROP_CONCEAL GST_AAM_FACE_SWAP_CONCEAL_NONE
#define DEFAULT_PROP_CONCEAL_SURROUNDINGS (aam::SwapOptions ().conceal_surroundings)
#define DEFAULT_PROP_LINGER_FRAMES (aam::SwapOptions ().linger_frames)
#define DEFAULT_PROP_DETECTION_INTERVAL (aam::SwapOptions ().detect_interval)
#define DEFAULT_PROP_DETECTION GST_AAM_FACE_SWAP_DETECTION_AUTO
#define DEFAULT_PROP_POST_MESSAGES TRUE
#define DEFAULT_PROP_DRAW_LANDMARKS (aam::SwapOptions ().draw_landmarks)

enum
{
  PROP_0,
  PROP_ALPHA,
  PROP_SOURCE_MODEL,
  PROP_TARGET_MODEL,
  PROP_LANDMARK_WEIGHTS,
  PROP_MODE,
  PROP_TARGET_SCENE,
  PROP_COLOR_TRANSFER,
  PROP_FEATHER,
  PROP_SMOOTHING,
  PROP_IDENTITY_FRAMES,
  PROP_QUALITY_THRESHOLD,
  PROP_POST_MESSAGES,
  PROP_TARGET_MODELS,
  PROP_MAX_FACES,
  PROP_CONCEAL,
  PROP_LINGER_FRAMES,
  PROP_DETECTION_INTERVAL,
  PROP_DETECTION,
  PROP_DRAW_LANDMARKS,
  PROP_CONCEAL_SURROUNDINGS,
};

/* What cameras, decoders and encoders use (Y'CbCr planar, semi-planar and
 * packed, 4:2:0, 4:2:2 and 4:4:4) and packed RGB: no videoconvert is needed
 * around the element. */
#define VIDEO_CAPS \
    GST_VIDEO_CAPS_MAKE ("{ I420, YV12, NV12, NV21, YUY2, UYVY, Y42B, Y444, " \
        "RGB, BGR, RGBx, BGRx, xRGB, xBGR, RGBA, BGRA, ARGB, ABGR }")

static GstStaticPadTemplate gst_aam_face_swap_src_template =
GST_STATIC_PAD_TEMPLATE ("src",
    GST_PAD_SRC,
    GST_PAD_ALWAYS,
    GST_STATIC_CAPS (VIDEO_CAPS));

static GstStaticPadTemplate gst_aam_face_swap_sink_template =
GST_STATIC_PAD_TEMPLATE ("sink",
    GST_PAD_SINK,
    GST_PAD_ALWAYS,
    GST_STATIC_CAPS (VIDEO_CAPS));

/* Posts a message of the RESOURCE domain whose text is chosen at run time,
 * with the debug location of the call. */
#define POST_RESOURCE_PROBLEM(self, type, code, text, debug) \
  gst_element_message_full (GST_ELEMENT (self), type, GST_RESOURCE_ERROR, \
      code, g_strdup ((text).c_str ()), g_strdup (debug), __FILE__, \
      GST_FUNCTION, __LINE__)

namespace
{

/* The property values, under the object lock. `options` holds the
 * per-frame settings and those a FaceSwapper is built with; `files` what it
 * is built from. */
struct Settings
{
  std::string source_model, target_model;
  std::vector<std::string> target_models;       /* empty: target_model */
  std::string target_scene;
  aam::SwapOptions options;
  GstAamFaceSwapDetection detection = DEFAULT_PROP_DETECTION;
  bool post_messages = DEFAULT_PROP_POST_MESSAGES;

  aam::SwapFiles files () const
  {
    aam::SwapFiles f;
    f.source_model = source_model;
    f.target_models = target_models.empty ()?
        std::vector<std::string> {target_model} : target_models;
    f.target_scene = target_scene;
    return f;
  }
};

/* What a FaceSwapper is built from: changing it while playing builds a new
 * one off the streaming thread. */
struct BuildKey
{
  aam::SwapFiles files;
  int identity_frames = DEFAULT_PROP_IDENTITY_FRAMES;
  double quality_threshold = DEFAULT_PROP_QUALITY_THRESHOLD;

  explicit BuildKey (const Settings & s = Settings ())
  : files (s.files ()), identity_frames (s.options.identity_frames),
      quality_threshold (s.options.tracker.quality_threshold)
  {
  }
  bool operator== (const BuildKey & o) const
  {
    return files == o.files && identity_frames == o.identity_frames
        && quality_threshold == o.quality_threshold;
  }
  bool operator!= (const BuildKey & o) const
  {
    return !(*this == o);
  }
};

GstResourceError
resource_error_of (const aam::SwapSetupError & e)
{
  switch (e.kind ()) {
    case aam::SwapSetupError::Kind::NotFound:
      return GST_RESOURCE_ERROR_NOT_FOUND;
    case aam::SwapSetupError::Kind::Unreadable:
      return GST_RESOURCE_ERROR_OPEN_READ;
    default:
      return GST_RESOURCE_ERROR_SETTINGS;
  }
}

/* Why tracking restarts (bits, several may add up before a frame). */
enum ResetCause : unsigned
{
  RESET_FLUSH = 1 << 0,
  RESET_SEGMENT = 1 << 1,
  RESET_DISCONT = 1 << 2,
  RESET_QOS_DROP = 1 << 3,
  RESET_CAPS = 1 << 4,
};

/* The causes in `causes`, for the debug log. */
std::string
reset_causes_text (unsigned causes)
{
  static const struct
  {
    unsigned bit;
    const char *text;
  } names[] = {
    {RESET_FLUSH, "flush"},
    {RESET_SEGMENT, "new segment (a seek, or the stream's start)"},
    {RESET_DISCONT, "discont buffer"},
    {RESET_QOS_DROP, "a frame was dropped (QoS)"},
    {RESET_CAPS, "new caps with another frame size"},
  };
  std::string text;
  for (const auto & n : names)
    if (causes & n.bit)
      text += (text.empty ()? "" : ", ") + std::string (n.text);
  return text;
}

/* What the debug log remembers of a face from one frame to the next. */
struct SeenFace
{
  int id;
  bool tracked, vouched;
  aam::FaceOutcome outcome;
};

/* A refused property value, and where it was refused. */
struct Refusal
{
  std::string text;
  const gchar *file, *function;
  gint line;
};

}  /* namespace */

struct AamFaceSwapState;

/* Wraps a mapped frame as the core's view of it: chosen per caps in
 * set_info, as videobalance picks its process function. */
typedef aam::ImageView (*FrameViewFunc) (GstVideoFrame * frame,
    const AamFaceSwapState & state);

/* The C++ side of the element, created in _init and deleted in finalize. */
struct AamFaceSwapState
{
  /* Property values, under the object lock. */
  Settings settings;

  /* Under `mutex`: the build worker and what it hands over. */
  std::mutex mutex;
  bool started = false;
  bool worker_running = false;
  std::condition_variable worker_done;
  uint64_t run = 0;             /* counts starts and stops: a build is for one run */
  BuildKey requested;           /* the last settings a build was attempted for */
  std::unique_ptr<aam::FaceSwapper> pending;    /* built, waiting for the next frame */
  aam::ModelCache models;       /* of the newest build, reused by the next */
  const aam::LandmarkScheme *scheme = nullptr;  /* of the loaded models */

  /* Streaming thread only. */
  std::unique_ptr<aam::FaceSwapper> swapper;
  Settings wanted;              /* the properties' values for this frame */
  FrameViewFunc frame_view = nullptr;  /* per caps */
  aam::PixelLayout layout;      /* packed RGB: offsets of r, g, b in a pixel */
  aam::YuvCoefficients yuv;     /* Y'CbCr: the caps' matrix and range */
  int width = 0, height = 0;
  bool awaiting_frame = false;
  int live = -1;                /* whether upstream is live; -1: not asked yet */

  /* Between prepare_output_buffer, which tracks a frame read-only, and
   * transform_ip, which writes into it only if `frame_writes`. */
  bool frame_tracked = false;
  bool frame_writes = false;
  const std::vector<aam::FaceReport> *faces = nullptr;
  /* The faces of the last frame, for the debug log of what became of each
   * (kept from frame to frame: no allocation). */
  std::vector<SeenFace> seen, seen_now;

  /* Set by events and caps, honoured at the next frame; the causes
   * (ResetCause bits) are for the debug log. */
  std::atomic<bool> reset_pending {false};
  std::atomic<unsigned> reset_causes {0};

  /* Under the object lock: refusals of property values made while the
   * element had no bus (on a gst-launch line), posted once it has one. */
  std::vector<Refusal> unposted_refusals;
};

struct _GstAamFaceSwap
{
  GstVideoFilter videofilter;

  AamFaceSwapState *state;
};

#define gst_aam_face_swap_parent_class parent_class
G_DEFINE_TYPE (GstAamFaceSwap, gst_aam_face_swap, GST_TYPE_VIDEO_FILTER);
GST_ELEMENT_REGISTER_DEFINE (aamfaceswap, "aamfaceswap", GST_RANK_NONE,
    GST_TYPE_AAM_FACE_SWAP);

GType
gst_aam_face_swap_mode_get_type (void)
{
  static gsize type = 0;
  static const GEnumValue values[] = {
    {GST_AAM_FACE_SWAP_MODE_FACE_SWAP,
        "The target's face replaces each tracked face", "face-swap"},
    {GST_AAM_FACE_SWAP_MODE_EXPRESSION_TRANSFER,
        "Every frame is the target-scene with the tracked expression",
        "expression-transfer"},
    {GST_AAM_FACE_SWAP_MODE_TRACK, "Only draw the tracked landmarks", "track"},
    {0, NULL, NULL},
  };

  if (g_once_init_enter (&type)) {
    GType t = g_enum_register_static ("GstAamFaceSwapMode", values);
    g_once_init_leave (&type, t);
  }
  return (GType) type;
}

GType
gst_aam_face_swap_conceal_get_type (void)
{
  static gsize type = 0;
  static const GEnumValue values[] = {
    {GST_AAM_FACE_SWAP_CONCEAL_NONE, "Faces that are not swapped are shown",
        "none"},
    {GST_AAM_FACE_SWAP_CONCEAL_BLUR,
        "Faces that are not swapped are blurred", "blur"},
    {GST_AAM_FACE_SWAP_CONCEAL_PIXELATE,
        "Faces that are not swapped are pixelated", "pixelate"},
    {0, NULL, NULL},
  };

  if (g_once_init_enter (&type)) {
    GType t = g_enum_register_static ("GstAamFaceSwapConceal", values);
    g_once_init_leave (&type, t);
  }
  return (GType) type;
}

GType
gst_aam_face_swap_detection_get_type (void)
{
  static gsize type = 0;
  static const GEnumValue values[] = {
    {GST_AAM_FACE_SWAP_DETECTION_AUTO,
          "In the background for a live source (a camera), in the streaming "
          "thread otherwise (a file: no frame misses a detection)", "auto"},
    {GST_AAM_FACE_SWAP_DETECTION_BACKGROUND,
          "In a thread of its own: frames never wait for it, new faces appear "
          "a few frames after they enter", "background"},
    {GST_AAM_FACE_SWAP_DETECTION_SYNCHRONOUS,
          "In the streaming thread: every frame gets the detections it needs "
          "and every run gives the same output, but frames wait for it",
        "synchronous"},
    {0, NULL, NULL},
  };

  if (g_once_init_enter (&type)) {
    GType t = g_enum_register_static ("GstAamFaceSwapDetection", values);
    g_once_init_leave (&type, t);
  }
  return (GType) type;
}

static aam::SwapMode
swap_mode_of (gint mode)
{
  switch (mode) {
    case GST_AAM_FACE_SWAP_MODE_EXPRESSION_TRANSFER:
      return aam::SwapMode::ExpressionTransfer;
    case GST_AAM_FACE_SWAP_MODE_TRACK:
      return aam::SwapMode::Track;
    default:
      return aam::SwapMode::FaceSwap;
  }
}

static GstAamFaceSwapMode
mode_of_swap (aam::SwapMode mode)
{
  switch (mode) {
    case aam::SwapMode::ExpressionTransfer:
      return GST_AAM_FACE_SWAP_MODE_EXPRESSION_TRANSFER;
    case aam::SwapMode::Track:
      return GST_AAM_FACE_SWAP_MODE_TRACK;
    default:
      return GST_AAM_FACE_SWAP_MODE_FACE_SWAP;
  }
}

static aam::ConcealMode
conceal_mode_of (gint conceal)
{
  switch (conceal) {
    case GST_AAM_FACE_SWAP_CONCEAL_BLUR:
      return aam::ConcealMode::Blur;
    case GST_AAM_FACE_SWAP_CONCEAL_PIXELATE:
      return aam::ConcealMode::Pixelate;
    default:
      return aam::ConcealMode::None;
  }
}

static GstAamFaceSwapConceal
conceal_of_mode (aam::ConcealMode mode)
{
  switch (mode) {
    case aam::ConcealMode::Blur:
      return GST_AAM_FACE_SWAP_CONCEAL_BLUR;
    case aam::ConcealMode::Pixelate:
      return GST_AAM_FACE_SWAP_CONCEAL_PIXELATE;
    default:
      return GST_AAM_FACE_SWAP_CONCEAL_NONE;
  }
}

/* Where the shipped models were found relative to the loaded plugin file
 * (set by plugin_init, before the element's class is made); empty when the
 * plugin is not a file (static) or that folder does not exist. */
static std::string models_beside_plugin;

/* The shipped models: from AAMFACESWAP_MODEL_DIR when set (an uninstalled
 * build), else beside the loaded plugin (an installed tree, even moved
 * elsewhere), else from where meson installs them. */
static std::string
shipped_model_path (const char *file)
{
  const std::string from_environment = aam::model_dir_from_environment ();
  const gchar *dir = from_environment.c_str ();
  if (*dir == '\0')
    dir = models_beside_plugin.empty ()? AAMFACESWAP_MODELS_DIR :
        models_beside_plugin.c_str ();
  gchar *path = g_build_filename (dir, file, NULL);
  std::string result (path);
  g_free (path);
  return result;
}

/* The installed models folder relative to `plugin`'s file, if it exists. */
static std::string
find_models_beside (GstPlugin * plugin)
{
  const gchar *plugin_file = gst_plugin_get_filename (plugin);
  const gchar *relative = AAMFACESWAP_MODELS_FROM_PLUGIN_DIR;
  if (plugin_file == NULL || *relative == '\0')
    return "";
  gchar *plugin_dir = g_path_get_dirname (plugin_file);
  gchar *joined = g_build_filename (plugin_dir, relative, NULL);
  /* Resolved, so that the defaults read as plain paths. */
  gchar *canonical = g_canonicalize_filename (joined, NULL);
  std::string dir;
  if (g_file_test (canonical, G_FILE_TEST_IS_DIR))
    dir = canonical;
  g_free (canonical);
  g_free (joined);
  g_free (plugin_dir);
  return dir;
}

static std::string default_source_model, default_target_model;

/* Why a build failed, or what it warns of. The caller posts it, so that the
 * message's debug location is where the failure was met (start, the build
 * worker), not this file's shared helper. */
struct BuildProblem
{
  GstResourceError code = GST_RESOURCE_ERROR_FAILED;
  std::string text;
};

/* Posts every warning of a build, with the caller's debug location. */
#define POST_BUILD_WARNINGS(self, warnings) \
  G_STMT_START { \
    for (const BuildProblem & w_ : (warnings)) \
      POST_RESOURCE_PROBLEM (self, GST_MESSAGE_WARNING, w_.code, w_.text, \
          NULL); \
  } G_STMT_END

/* Builds a FaceSwapper with the settings `s`, reusing the loaded `models`.
 * Null on failure, with why in `failure`; what can be used but is wrong
 * (the scene) goes to `warnings`. */
static std::unique_ptr<aam::FaceSwapper>
try_build (GstAamFaceSwap * self, const Settings & s, aam::ModelCache & models,
    BuildProblem & failure, std::vector<BuildProblem> & warnings)
{
  const aam::SwapFiles files = s.files ();
  GST_INFO_OBJECT (self, "loading source-model %s, %zu target model(s) "
      "(first %s)", files.source_model.c_str (), files.target_models.size (),
      files.target_models.front ().c_str ());
  std::vector<aam::SwapSetupError> setup_warnings;
  std::unique_ptr<aam::FaceSwapper> swapper;
  try {
    swapper = aam::build_face_swapper (files, s.options, models,
        &setup_warnings);
  } catch (const aam::SwapSetupError & e) {
    failure = {resource_error_of (e), e.what ()};
  } catch (const std::exception & e) {
    failure = {GST_RESOURCE_ERROR_FAILED, e.what ()};
  }
  if (!swapper)
    return nullptr;
  models.keep_only (files);
  for (const aam::SwapSetupError & w : setup_warnings)
    warnings.push_back ({resource_error_of (w), w.what ()});
  return swapper;
}

/* Tells the application that new models, built in the background after a
 * change of a build setting, are ready and take over at the next frame: an
 * element message "aamfaceswap-models-ready" naming the files they were
 * built from. Posted whatever post-messages says. */
static void
post_models_ready (GstAamFaceSwap * self, const Settings & s)
{
  const aam::SwapFiles files = s.files ();
  GValue targets = G_VALUE_INIT;
  gst_value_array_init (&targets, files.target_models.size ());
  for (const std::string & path:files.target_models) {
    GValue item = G_VALUE_INIT;
    g_value_init (&item, G_TYPE_STRING);
    g_value_set_string (&item, path.c_str ());
    gst_value_array_append_and_take_value (&targets, &item);
  }
  GstStructure *m = gst_structure_new ("aamfaceswap-models-ready",
      "source-model", G_TYPE_STRING, files.source_model.c_str (), NULL);
  gst_structure_take_value (m, "target-models", &targets);
  gst_structure_set (m, "target-scene", G_TYPE_STRING,
      files.target_scene.empty ()? NULL : files.target_scene.c_str (),
      "identity-frames", G_TYPE_INT, s.options.identity_frames,
      "quality-threshold", G_TYPE_DOUBLE, s.options.tracker.quality_threshold,
      NULL);
  GST_INFO_OBJECT (self, "new models ready (%zu target model(s)): they take "
      "over at the next frame", files.target_models.size ());
  gst_element_post_message (GST_ELEMENT (self),
      gst_message_new_element (GST_OBJECT (self), m));
}

/* Build workers still running, in every element: a process that exits
 * while one is loading a model waits for it (up to 5 s), so that the
 * libraries it uses are not torn down under it. */
static std::mutex running_workers_mutex;
static std::condition_variable running_workers_done;
static int running_workers = 0;

static void
wait_for_running_workers (void)
{
  std::unique_lock<std::mutex> lock (running_workers_mutex);
  running_workers_done.wait_for (lock, std::chrono::seconds (5),
      [] { return running_workers == 0; });
}

/* The build worker: builds FaceSwappers for the build settings until they
 * stop changing, handing each over through `pending`. It runs detached and
 * holds a ref on the element, so that stopping never waits for a load in
 * progress (a slow disk, a big model): a build begun before a stop is
 * abandoned, and its result dropped, when the element is stopped or
 * restarted meanwhile. */
static void
build_worker (GstAamFaceSwap * self)
{
  AamFaceSwapState *st = self->state;
  uint64_t run = 0;
  for (;;) {
    Settings settings;
    BuildKey key;
    aam::ModelCache models;
    {
      /* Deciding to stop under the mutex that request_build() takes means a
       * change made meanwhile is either seen here or starts a new worker. */
      std::lock_guard<std::mutex> lock (st->mutex);
      SETTINGS_LOCK (self);
      settings = st->settings;
      SETTINGS_UNLOCK (self);
      key = BuildKey (settings);
      if (!st->started || key == st->requested) {
        st->worker_running = false;
        st->worker_done.notify_all ();
        break;
      }
      st->requested = key;
      models = st->models;
      run = st->run;
    }
    BuildProblem failure;
    std::vector<BuildProblem> warnings;
    std::unique_ptr<aam::FaceSwapper> swapper = try_build (self, settings,
        models, failure, warnings);
    POST_BUILD_WARNINGS (self, warnings);
    if (!swapper)
      POST_RESOURCE_PROBLEM (self, GST_MESSAGE_WARNING, failure.code,
          failure.text, "keeping the models and settings in use");
    std::unique_ptr<aam::FaceSwapper> replaced;        /* freed outside the mutex */
    bool ready = false;
    if (swapper) {
      std::lock_guard<std::mutex> lock (st->mutex);
      if (st->started && st->run == run) {
        st->models = models;
        st->scheme = swapper->transfer ().target ().scheme;
        replaced = std::move (st->pending);
        st->pending = std::move (swapper);
        ready = true;
      } else {
        GST_DEBUG_OBJECT (self, "dropping a build the element no longer wants");
        replaced = std::move (swapper);
      }
    }
    /* Outside the mutex: a bus sync handler may set a property. */
    if (ready)
      post_models_ready (self, settings);
  }
  gst_object_unref (self);
  std::lock_guard<std::mutex> lock (running_workers_mutex);
  --running_workers;
  running_workers_done.notify_all ();
}

/* Starts the build worker; under st->mutex. Returns why it could not be
 * started, or "": the caller warns after letting go of the mutex (a bus
 * handler may set a property, which takes it). */
static std::string
start_worker_locked (GstAamFaceSwap * self)
{
  AamFaceSwapState *st = self->state;
  /* Registered once a build has run in start(): the libraries' own state
   * that a build creates on first use is then older than this handler, so
   * it is torn down only after the handler has waited. */
  static std::once_flag wait_at_exit;
  std::call_once (wait_at_exit, [] {
    /* OpenCV sets up its image codecs at their first use and tears them
     * down at exit before the handlers registered earlier run: a worker
     * still reading a target-scene then would find them gone (a crash at
     * exit, seen on a loaded machine). Set them up before the handler. */
    cv::haveImageReader ("scene.png");
    atexit (wait_for_running_workers);
  });
  gst_object_ref (self);
  {
    std::lock_guard<std::mutex> lock (running_workers_mutex);
    ++running_workers;
  }
  try {
    std::thread (build_worker, self).detach ();
    st->worker_running = true;
  } catch (const std::exception & e) {
    gst_object_unref (self);
    std::lock_guard<std::mutex> lock (running_workers_mutex);
    --running_workers;
    return e.what ();
  }
  return "";
}

/* Warns that the build worker could not be started, with the caller's
 * debug location. */
#define WARN_WORKER_PROBLEM(self, problem) \
  G_STMT_START { \
    if (!(problem).empty ()) \
      GST_ELEMENT_WARNING (self, RESOURCE, FAILED, \
          ("Cannot start loading the new models: %s", (problem).c_str ()), \
          (NULL)); \
  } G_STMT_END

/* After a change of a build setting: builds a new FaceSwapper in the
 * background if the element is running (start() builds the first one). A
 * worker still running takes the change up before it finishes. */
static void
request_build (GstAamFaceSwap * self)
{
  AamFaceSwapState *st = self->state;
  std::string problem;
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    if (!st->started || st->worker_running)
      return;
    problem = start_worker_locked (self);
  }
  WARN_WORKER_PROBLEM (self, problem);
}

/* Marks the element stopped: a build in progress is abandoned. Waits for it
 * a little (it is usually about to finish), never longer than 100 ms. */
static void
stop_worker (AamFaceSwapState * st)
{
  std::unique_lock<std::mutex> lock (st->mutex);
  st->started = false;
  ++st->run;
  st->worker_done.wait_for (lock, std::chrono::milliseconds (90),
      [st] { return !st->worker_running; });
}

static void gst_aam_face_swap_set_property (GObject * object, guint prop_id,
    const GValue * value, GParamSpec * pspec);
static void gst_aam_face_swap_get_property (GObject * object, guint prop_id,
    GValue * value, GParamSpec * pspec);
static void gst_aam_face_swap_finalize (GObject * object);
static gboolean gst_aam_face_swap_start (GstBaseTransform * trans);
static gboolean gst_aam_face_swap_stop (GstBaseTransform * trans);
static gboolean gst_aam_face_swap_sink_event (GstBaseTransform * trans,
    GstEvent * event);
static void gst_aam_face_swap_before_transform (GstBaseTransform * trans,
    GstBuffer * buf);
static gboolean gst_aam_face_swap_set_info (GstVideoFilter * filter,
    GstCaps * incaps, GstVideoInfo * in_info, GstCaps * outcaps,
    GstVideoInfo * out_info);
static GstFlowReturn gst_aam_face_swap_prepare_output_buffer (GstBaseTransform
    * trans, GstBuffer * inbuf, GstBuffer ** outbuf);
static GstFlowReturn gst_aam_face_swap_transform_ip (GstBaseTransform * trans,
    GstBuffer * buf);
static GstFlowReturn gst_aam_face_swap_transform_frame_ip (GstVideoFilter *
    filter, GstVideoFrame * frame);

static void
gst_aam_face_swap_class_init (GstAamFaceSwapClass * klass)
{
  GObjectClass *gobject_class = G_OBJECT_CLASS (klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS (klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS (klass);
  GstVideoFilterClass *vfilter_class = GST_VIDEO_FILTER_CLASS (klass);
  const GParamFlags flags = (GParamFlags) (G_PARAM_READWRITE |
      GST_PARAM_MUTABLE_PLAYING | G_PARAM_STATIC_STRINGS);

  GST_DEBUG_CATEGORY_INIT (gst_aam_face_swap_debug, "aamfaceswap", 0,
      "AAM face swap and expression transfer");

  default_source_model = shipped_model_path (DEFAULT_SOURCE_MODEL_FILE);
  default_target_model = shipped_model_path (DEFAULT_TARGET_MODEL_FILE);

  gobject_class->set_property = gst_aam_face_swap_set_property;
  gobject_class->get_property = gst_aam_face_swap_get_property;
  gobject_class->finalize = gst_aam_face_swap_finalize;

  g_object_class_install_property (gobject_class, PROP_ALPHA,
      g_param_spec_double ("alpha", "Alpha",
          "How the tracked expression is carried onto the target: 0 renders "
          "it through the target model's own appearance space (projection), "
          "1 adds it directly, values between mix the two",
          0.0, 1.0, DEFAULT_PROP_ALPHA,
          (GParamFlags) (flags | GST_PARAM_CONTROLLABLE)));
  g_object_class_install_property (gobject_class, PROP_SOURCE_MODEL,
      g_param_spec_string ("source-model", "Source model",
          "Model file that tracks the people in the video (must have fitting "
          "data); unset: the shipped " DEFAULT_SOURCE_MODEL_FILE,
          default_source_model.c_str (), flags));
  g_object_class_install_property (gobject_class, PROP_TARGET_MODEL,
      g_param_spec_string ("target-model", "Target model",
          "Model file of the person whose face is rendered on every face "
          "(same landmark scheme and reference frame as source-model); unset: "
          "the shipped " DEFAULT_TARGET_MODEL_FILE, default_target_model.c_str (),
          flags));
  g_object_class_install_property (gobject_class, PROP_TARGET_MODELS,
      gst_param_spec_array ("target-models", "Target models",
          "Model files given to the tracked faces in turn (the first face "
          "gets the first, the next the second, ...), so that people in one "
          "frame do not all become the same person; a face keeps its target "
          "while it is tracked. Empty: every face gets target-model",
          g_param_spec_string ("target", "Target", "A target model file", NULL,
              (GParamFlags) G_PARAM_STATIC_STRINGS), flags));
  g_object_class_install_property (gobject_class, PROP_LANDMARK_WEIGHTS,
      gst_param_spec_array ("landmark-weights", "Landmark weights",
          "Weight of each landmark of the models' scheme (68 for ibug68) when "
          "the synthesised face is placed on the head: >= 0, at least two "
          "above 0; empty: the scheme's defaults (which favour points that "
          "move with the skull)",
          g_param_spec_double ("weight", "Weight",
              "Placement weight of one landmark", 0.0, G_MAXDOUBLE, 1.0,
              (GParamFlags) G_PARAM_STATIC_STRINGS), flags));
  g_object_class_install_property (gobject_class, PROP_MODE,
      g_param_spec_enum ("mode", "Mode", "What is drawn into the frames",
          GST_TYPE_AAM_FACE_SWAP_MODE, DEFAULT_PROP_MODE, flags));
  g_object_class_install_property (gobject_class, PROP_TARGET_SCENE,
      g_param_spec_string ("target-scene", "Target scene",
          "Still image of the target-model's person, for mode "
          "expression-transfer (scaled to cover the frame)",
          DEFAULT_PROP_TARGET_SCENE, flags));
  g_object_class_install_property (gobject_class, PROP_COLOR_TRANSFER,
      g_param_spec_boolean ("color-transfer", "Color transfer",
          "Match the rendered face's colours to the skin underneath",
          DEFAULT_PROP_COLOR_TRANSFER, flags));
  g_object_class_install_property (gobject_class, PROP_FEATHER,
      g_param_spec_double ("feather", "Feather",
          "Softness of the face's edge: standard deviation of the blending "
          "mask's fall-off as a fraction of the face width",
          0.0, 0.5, DEFAULT_PROP_FEATHER, flags));
  g_object_class_install_property (gobject_class, PROP_SMOOTHING,
      g_param_spec_double ("smoothing", "Smoothing",
          "Temporal smoothing of each face's placement: 0 follows every "
          "frame, values towards 1 follow more slowly", 0.0, 0.95,
          DEFAULT_PROP_SMOOTHING, flags));
  g_object_class_install_property (gobject_class, PROP_IDENTITY_FRAMES,
      g_param_spec_int ("identity-frames", "Identity frames",
          "Learn each source person's own neutral appearance (the median) "
          "over this many tracked frames and transfer only the expression; 0 transfers "
          "everything (for a person-specific source-model)",
          0, G_MAXINT, DEFAULT_PROP_IDENTITY_FRAMES, flags));
  g_object_class_install_property (gobject_class, PROP_QUALITY_THRESHOLD,
      g_param_spec_double ("quality-threshold", "Quality threshold",
          "Fit quality below which a face counts as lost; negative: the "
          "threshold learnt with the source-model", -1.0, 1.0,
          DEFAULT_PROP_QUALITY_THRESHOLD, flags));
  g_object_class_install_property (gobject_class, PROP_MAX_FACES,
      g_param_spec_int ("max-faces", "Maximum faces",
          "Faces tracked and swapped at once (1 tracks only the first face "
          "found); further faces are concealed when conceal is set",
          1, 64, DEFAULT_PROP_MAX_FACES, flags));
  g_object_class_install_property (gobject_class, PROP_CONCEAL,
      g_param_spec_enum ("conceal", "Conceal",
          "What hides every face that is not swapped: one not yet tracked, a "
          "fit that cannot be vouched for, a face beyond max-faces, and a "
          "lost face's last region for linger-frames",
          GST_TYPE_AAM_FACE_SWAP_CONCEAL, DEFAULT_PROP_CONCEAL, flags));
  g_object_class_install_property (gobject_class, PROP_CONCEAL_SURROUNDINGS,
      g_param_spec_boolean ("conceal-surroundings", "Conceal surroundings",
          "With conceal set, also hide the head around a swapped face "
          "(hairline, ears, jaw), by which a face recogniser can still know "
          "a swapped person; off, only faces that are not swapped are hidden",
          DEFAULT_PROP_CONCEAL_SURROUNDINGS, flags));
  g_object_class_install_property (gobject_class, PROP_LINGER_FRAMES,
      g_param_spec_int ("linger-frames", "Linger frames",
          "Frames a lost face lingers: concealed where it was (with conceal "
          "set), and taking up its id, target and identity again if it is "
          "found there", 0, 10000, DEFAULT_PROP_LINGER_FRAMES, flags));
  g_object_class_install_property (gobject_class, PROP_DETECTION_INTERVAL,
      g_param_spec_int ("detection-interval", "Detection interval",
          "While faces are tracked, look for new ones every this many frames "
          "(every frame while none is, or while a face is in doubt)",
          1, 10000, DEFAULT_PROP_DETECTION_INTERVAL, flags));
  g_object_class_install_property (gobject_class, PROP_DETECTION,
      g_param_spec_enum ("detection", "Detection",
          "Where the face detector runs", GST_TYPE_AAM_FACE_SWAP_DETECTION,
          DEFAULT_PROP_DETECTION, flags));
  g_object_class_install_property (gobject_class, PROP_DRAW_LANDMARKS,
      g_param_spec_boolean ("draw-landmarks", "Draw landmarks",
          "In mode track, draw the tracked landmarks; off, no frame is "
          "written (nor copied) and the faces are only reported, in the "
          "messages and region-of-interest metas",
          DEFAULT_PROP_DRAW_LANDMARKS, flags));
  g_object_class_install_property (gobject_class, PROP_POST_MESSAGES,
      g_param_spec_boolean ("post-messages", "Post messages",
          "Post an element message \"aamfaceswap\" for every frame",
          DEFAULT_PROP_POST_MESSAGES, flags));

  gst_element_class_set_static_metadata (element_class,
      "AAM face swap", "Filter/Effect/Video",
      "Tracks faces with an Active Appearance Model and transfers their "
      "expression onto other people's face models",
      "aamfaceswap developers");
  gst_element_class_add_static_pad_template (element_class,
      &gst_aam_face_swap_sink_template);
  gst_element_class_add_static_pad_template (element_class,
      &gst_aam_face_swap_src_template);

  trans_class->start = GST_DEBUG_FUNCPTR (gst_aam_face_swap_start);
  trans_class->stop = GST_DEBUG_FUNCPTR (gst_aam_face_swap_stop);
  trans_class->sink_event = GST_DEBUG_FUNCPTR (gst_aam_face_swap_sink_event);
  trans_class->before_transform =
      GST_DEBUG_FUNCPTR (gst_aam_face_swap_before_transform);
  trans_class->prepare_output_buffer =
      GST_DEBUG_FUNCPTR (gst_aam_face_swap_prepare_output_buffer);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR (gst_aam_face_swap_transform_ip);
  vfilter_class->set_info = GST_DEBUG_FUNCPTR (gst_aam_face_swap_set_info);
  vfilter_class->transform_frame_ip =
      GST_DEBUG_FUNCPTR (gst_aam_face_swap_transform_frame_ip);

  gst_type_mark_as_plugin_api (GST_TYPE_AAM_FACE_SWAP_MODE, (GstPluginAPIFlags) 0);
  gst_type_mark_as_plugin_api (GST_TYPE_AAM_FACE_SWAP_CONCEAL,
      (GstPluginAPIFlags) 0);
  gst_type_mark_as_plugin_api (GST_TYPE_AAM_FACE_SWAP_DETECTION,
      (GstPluginAPIFlags) 0);
}

static void
gst_aam_face_swap_init (GstAamFaceSwap * self)
{
  self->state = new AamFaceSwapState ();
  Settings & s = self->state->settings;
  s.source_model = default_source_model;
  s.target_model = default_target_model;
  /* Until a stream says whether it is live (auto), detection runs on the
   * streaming thread. */
  s.options.background_detection = false;
  /* Dropped frames restart tracking (see before_transform). */
  gst_base_transform_set_qos_enabled (GST_BASE_TRANSFORM (self), TRUE);
}

static void
gst_aam_face_swap_finalize (GObject * object)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (object);
  AamFaceSwapState *st = self->state;
  stop_worker (st);
  delete st;
  self->state = nullptr;

  G_OBJECT_CLASS (parent_class)->finalize (object);
}

static std::string
path_or_default (const GValue * value, const std::string & fallback)
{
  const gchar *s = g_value_get_string (value);
  return s != NULL && *s != '\0' ? std::string (s) : fallback;
}

/* Tells the user that a property value was refused: at once on stderr and
 * in the debug log, and as a warning message on the bus, now or, when the
 * element has no bus yet (properties set on a gst-launch line), when it
 * starts; either way with the debug location of the REFUSE. */
#define REFUSE(self, text) \
  refuse_at (self, text, __FILE__, GST_FUNCTION, __LINE__)

static void
refuse_at (GstAamFaceSwap * self, const std::string & text, const gchar * file,
    const gchar * function, gint line)
{
  g_warning ("%s: %s", GST_OBJECT_NAME (self), text.c_str ());
  GST_WARNING_OBJECT (self, "%s", text.c_str ());
  SETTINGS_LOCK (self);
  const bool has_bus = GST_ELEMENT_BUS (self) != NULL;
  if (!has_bus)
    self->state->unposted_refusals.push_back ({text, file, function, line});
  SETTINGS_UNLOCK (self);
  if (has_bus)
    gst_element_message_full (GST_ELEMENT (self), GST_MESSAGE_WARNING,
        GST_RESOURCE_ERROR, GST_RESOURCE_ERROR_SETTINGS,
        g_strdup (text.c_str ()), NULL, file, function, line);
}

/* Posts the refusals made before the element had a bus. */
static void
post_unposted_refusals (GstAamFaceSwap * self)
{
  std::vector<Refusal> refusals;
  SETTINGS_LOCK (self);
  refusals.swap (self->state->unposted_refusals);
  SETTINGS_UNLOCK (self);
  for (const Refusal & r:refusals)
    gst_element_message_full (GST_ELEMENT (self), GST_MESSAGE_WARNING,
        GST_RESOURCE_ERROR, GST_RESOURCE_ERROR_SETTINGS,
        g_strdup (r.text.c_str ()), g_strdup ("refused when the property "
            "was set, before the element had a bus"), r.file, r.function,
        r.line);
}

/* Sets landmark-weights, or refuses them with a warning naming the problem
 * (the previous weights stay). They are checked against the scheme of the
 * loaded models, or, before any is loaded, against every scheme with that
 * many landmarks (start() checks them against the models). */
static void
set_landmark_weights (GstAamFaceSwap * self, const GValue * value)
{
  std::vector<double> weights;
  const guint n = gst_value_array_get_size (value);
  for (guint i = 0; i < n; i++)
    weights.push_back (g_value_get_double (gst_value_array_get_value (value,
                i)));
  const aam::LandmarkScheme *scheme;
  {
    std::lock_guard<std::mutex> lock (self->state->mutex);
    scheme = self->state->scheme;
  }
  const std::string problem = scheme ? aam::weights_problem (*scheme, weights)
      : aam::weights_problem (weights);
  if (!problem.empty ()) {
    REFUSE (self, "Refusing landmark-weights: " + problem + " (keeping the "
        "previous weights)");
    return;
  }
  SETTINGS_LOCK (self);
  self->state->settings.options.weights = std::move (weights);
  SETTINGS_UNLOCK (self);
}

static void
gst_aam_face_swap_set_property (GObject * object, guint prop_id,
    const GValue * value, GParamSpec * pspec)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (object);
  AamFaceSwapState *st = self->state;
  bool rebuild = false;

  /* Checked before the object lock is taken: it takes st->mutex, which is
   * always taken before the object lock. */
  if (prop_id == PROP_LANDMARK_WEIGHTS) {
    set_landmark_weights (self, value);
    return;
  }

  SETTINGS_LOCK (self);
  Settings & s = st->settings;
  aam::SwapOptions & o = s.options;
  switch (prop_id) {
    case PROP_ALPHA:
      o.alpha = g_value_get_double (value);
      break;
    case PROP_SOURCE_MODEL:
      s.source_model = path_or_default (value, default_source_model);
      rebuild = true;
      break;
    case PROP_TARGET_MODEL:
      s.target_model = path_or_default (value, default_target_model);
      rebuild = true;
      break;
    case PROP_TARGET_MODELS:
      s.target_models.clear ();
      for (guint i = 0; i < gst_value_array_get_size (value); i++) {
        const gchar *path =
            g_value_get_string (gst_value_array_get_value (value, i));
        if (path != NULL && *path != '\0')
          s.target_models.push_back (path);
      }
      rebuild = true;
      break;
    case PROP_MODE:
      o.mode = swap_mode_of (g_value_get_enum (value));
      break;
    case PROP_TARGET_SCENE:
      s.target_scene = path_or_default (value, "");
      rebuild = true;
      break;
    case PROP_COLOR_TRANSFER:
      o.compositor.colour_transfer = g_value_get_boolean (value);
      break;
    case PROP_FEATHER:
      o.compositor.feather = g_value_get_double (value);
      break;
    case PROP_SMOOTHING:
      o.compositor.placement_smoothing = g_value_get_double (value);
      break;
    case PROP_IDENTITY_FRAMES:
      o.identity_frames = g_value_get_int (value);
      rebuild = true;
      break;
    case PROP_QUALITY_THRESHOLD:
      o.tracker.quality_threshold = g_value_get_double (value);
      rebuild = true;
      break;
    case PROP_MAX_FACES:
      o.max_faces = g_value_get_int (value);
      break;
    case PROP_CONCEAL:
      o.conceal = conceal_mode_of (g_value_get_enum (value));
      break;
    case PROP_CONCEAL_SURROUNDINGS:
      o.conceal_surroundings = g_value_get_boolean (value);
      break;
    case PROP_LINGER_FRAMES:
      o.linger_frames = g_value_get_int (value);
      break;
    case PROP_DETECTION_INTERVAL:
      o.detect_interval = g_value_get_int (value);
      break;
    case PROP_DETECTION:
      s.detection = (GstAamFaceSwapDetection) g_value_get_enum (value);
      break;
    case PROP_POST_MESSAGES:
      s.post_messages = g_value_get_boolean (value);
      break;
    case PROP_DRAW_LANDMARKS:
      o.draw_landmarks = g_value_get_boolean (value);
      break;
    default:
      G_OBJECT_WARN_INVALID_PROPERTY_ID (object, prop_id, pspec);
      break;
  }
  SETTINGS_UNLOCK (self);

  if (rebuild)
    request_build (self);
}

static void
append_double (GValue * array, double v)
{
  GValue item = G_VALUE_INIT;
  g_value_init (&item, G_TYPE_DOUBLE);
  g_value_set_double (&item, v);
  gst_value_array_append_and_take_value (array, &item);
}

static void
gst_aam_face_swap_get_property (GObject * object, guint prop_id,
    GValue * value, GParamSpec * pspec)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (object);
  AamFaceSwapState *st = self->state;

  SETTINGS_LOCK (self);
  const Settings & s = st->settings;
  const aam::SwapOptions & o = s.options;
  switch (prop_id) {
    case PROP_ALPHA:
      g_value_set_double (value, o.alpha);
      break;
    case PROP_SOURCE_MODEL:
      g_value_set_string (value, s.source_model.c_str ());
      break;
    case PROP_TARGET_MODEL:
      g_value_set_string (value, s.target_model.c_str ());
      break;
    case PROP_TARGET_MODELS:
      for (const std::string & path:s.target_models) {
        GValue item = G_VALUE_INIT;
        g_value_init (&item, G_TYPE_STRING);
        g_value_set_string (&item, path.c_str ());
        gst_value_array_append_and_take_value (value, &item);
      }
      break;
    case PROP_LANDMARK_WEIGHTS:
      for (double w:o.weights)
        append_double (value, w);
      break;
    case PROP_MODE:
      g_value_set_enum (value, mode_of_swap (o.mode));
      break;
    case PROP_TARGET_SCENE:
      g_value_set_string (value, s.target_scene.empty ()? NULL :
          s.target_scene.c_str ());
      break;
    case PROP_COLOR_TRANSFER:
      g_value_set_boolean (value, o.compositor.colour_transfer);
      break;
    case PROP_FEATHER:
      g_value_set_double (value, o.compositor.feather);
      break;
    case PROP_SMOOTHING:
      g_value_set_double (value, o.compositor.placement_smoothing);
      break;
    case PROP_IDENTITY_FRAMES:
      g_value_set_int (value, o.identity_frames);
      break;
    case PROP_QUALITY_THRESHOLD:
      g_value_set_double (value, o.tracker.quality_threshold);
      break;
    case PROP_MAX_FACES:
      g_value_set_int (value, o.max_faces);
      break;
    case PROP_CONCEAL:
      g_value_set_enum (value, conceal_of_mode (o.conceal));
      break;
    case PROP_CONCEAL_SURROUNDINGS:
      g_value_set_boolean (value, o.conceal_surroundings);
      break;
    case PROP_LINGER_FRAMES:
      g_value_set_int (value, o.linger_frames);
      break;
    case PROP_DETECTION_INTERVAL:
      g_value_set_int (value, o.detect_interval);
      break;
    case PROP_DETECTION:
      g_value_set_enum (value, s.detection);
      break;
    case PROP_POST_MESSAGES:
      g_value_set_boolean (value, s.post_messages);
      break;
    case PROP_DRAW_LANDMARKS:
      g_value_set_boolean (value, o.draw_landmarks);
      break;
    default:
      G_OBJECT_WARN_INVALID_PROPERTY_ID (object, prop_id, pspec);
      break;
  }
  SETTINGS_UNLOCK (self);
}

/* Loads the models (and scene) like gstonnxinference: a file that cannot be
 * used fails the state change with an error naming it. */
static gboolean
gst_aam_face_swap_start (GstBaseTransform * trans)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;

  post_unposted_refusals (self);
  SETTINGS_LOCK (self);
  const Settings settings = st->settings;
  SETTINGS_UNLOCK (self);

  aam::ModelCache models;
  BuildProblem failure;
  std::vector<BuildProblem> warnings;
  std::unique_ptr<aam::FaceSwapper> swapper = try_build (self, settings,
      models, failure, warnings);
  POST_BUILD_WARNINGS (self, warnings);
  if (!swapper) {
    POST_RESOURCE_PROBLEM (self, GST_MESSAGE_ERROR, failure.code,
        failure.text, NULL);
    return FALSE;
  }

  std::string problem;
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    st->models = models;
    st->scheme = swapper->transfer ().target ().scheme;
    st->requested = BuildKey (settings);
    st->pending.reset ();
    st->swapper = std::move (swapper);
    st->started = true;
    ++st->run;
    st->awaiting_frame = false;
    st->reset_pending = false;
    st->reset_causes = 0;
    st->live = -1;
    /* A build setting changed while this build ran: build again. */
    SETTINGS_LOCK (self);
    const bool changed = BuildKey (st->settings) != st->requested;
    SETTINGS_UNLOCK (self);
    if (changed && !st->worker_running)
      problem = start_worker_locked (self);
  }
  WARN_WORKER_PROBLEM (self, problem);
  return TRUE;
}

static gboolean
gst_aam_face_swap_stop (GstBaseTransform * trans)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;
  stop_worker (st);

  std::unique_ptr<aam::FaceSwapper> pending, swapper;   /* freed outside the mutex */
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    pending = std::move (st->pending);
    swapper = std::move (st->swapper);
    st->models = aam::ModelCache ();
    st->scheme = nullptr;
    st->requested = BuildKey ();
    st->width = st->height = 0;
  }
  return TRUE;
}

/* Restarts tracking at the next frame, for `cause` (a ResetCause). */
static void
request_reset (AamFaceSwapState * st, ResetCause cause)
{
  st->reset_causes |= cause;
  st->reset_pending = true;
}


static aam::ImageView
packed_rgb_view (GstVideoFrame * frame, const AamFaceSwapState & st)
{
  /* The plane as it is, padded rows included: the core writes only the
   * colour bytes of the faces' regions. */
  return aam::ImageView::packed ((uint8_t *) GST_VIDEO_FRAME_PLANE_DATA (frame,
          0), GST_VIDEO_FRAME_WIDTH (frame), GST_VIDEO_FRAME_HEIGHT (frame),
      GST_VIDEO_FRAME_PLANE_STRIDE (frame, 0), st.layout);
}

static aam::ComponentView
component_view (GstVideoFrame * frame, int c)
{
  aam::ComponentView v;
  v.data = (uint8_t *) GST_VIDEO_FRAME_COMP_DATA (frame, c);
  v.pixel_stride = GST_VIDEO_FRAME_COMP_PSTRIDE (frame, c);
  v.row_stride = GST_VIDEO_FRAME_COMP_STRIDE (frame, c);
  v.x_shift = GST_VIDEO_FORMAT_INFO_W_SUB (frame->info.finfo, c);
  v.y_shift = GST_VIDEO_FORMAT_INFO_H_SUB (frame->info.finfo, c);
  return v;
}

/* Planar (I420, YV12, Y42B, Y444), semi-planar (NV12, NV21) and packed
 * (YUY2, UYVY) alike: where each component is comes from the frame. */
static aam::ImageView
ycbcr_view (GstVideoFrame * frame, const AamFaceSwapState & st)
{
  return aam::ImageView::ycbcr (GST_VIDEO_FRAME_WIDTH (frame),
      GST_VIDEO_FRAME_HEIGHT (frame), component_view (frame, GST_VIDEO_COMP_Y),
      component_view (frame, GST_VIDEO_COMP_U), component_view (frame,
          GST_VIDEO_COMP_V), st.yuv);
}

/* The caps' Y'CbCr matrix and range; BT.601 when the caps say none. */
static aam::YuvMatrix
yuv_matrix_of (const GstVideoInfo * info)
{
  aam::YuvMatrix m;
  gdouble kr, kb;
  if (gst_video_color_matrix_get_Kr_Kb (info->colorimetry.matrix, &kr, &kb)) {
    m.kr = kr;
    m.kb = kb;
  }
  m.full_range = info->colorimetry.range == GST_VIDEO_COLOR_RANGE_0_255;
  return m;
}

static void
prepare_streaming_thread (GstAamFaceSwap * self, GstVideoInfo * info);

/* Picks how frames are read per caps, never per frame: the component
 * offsets, strides and subsampling come from the video info. */
static gboolean
gst_aam_face_swap_set_info (GstVideoFilter * filter, GstCaps *,
    GstVideoInfo * in_info, GstCaps *, GstVideoInfo *)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (filter);
  AamFaceSwapState *st = self->state;
  const GstVideoFormatInfo *finfo = in_info->finfo;

  if (GST_VIDEO_FORMAT_INFO_IS_RGB (finfo) && GST_VIDEO_INFO_N_PLANES (in_info)
      == 1 && GST_VIDEO_FORMAT_INFO_BITS (finfo) == 8) {
    st->layout.channels = GST_VIDEO_FORMAT_INFO_PSTRIDE (finfo, 0);
    st->layout.r = GST_VIDEO_FORMAT_INFO_POFFSET (finfo, GST_VIDEO_COMP_R);
    st->layout.g = GST_VIDEO_FORMAT_INFO_POFFSET (finfo, GST_VIDEO_COMP_G);
    st->layout.b = GST_VIDEO_FORMAT_INFO_POFFSET (finfo, GST_VIDEO_COMP_B);
    st->frame_view = packed_rgb_view;
  } else if (GST_VIDEO_FORMAT_INFO_IS_YUV (finfo)
      && GST_VIDEO_FORMAT_INFO_BITS (finfo) == 8
      && GST_VIDEO_FORMAT_INFO_N_COMPONENTS (finfo) == 3) {
    st->yuv = aam::YuvCoefficients (yuv_matrix_of (in_info));
    st->frame_view = ycbcr_view;
  } else {
    GST_ERROR_OBJECT (self, "unsupported format %s",
        gst_video_format_to_string (GST_VIDEO_INFO_FORMAT (in_info)));
    return FALSE;
  }
  /* A face tracked at another size says nothing about this one. */
  if (GST_VIDEO_INFO_WIDTH (in_info) != st->width ||
      GST_VIDEO_INFO_HEIGHT (in_info) != st->height) {
    st->width = GST_VIDEO_INFO_WIDTH (in_info);
    st->height = GST_VIDEO_INFO_HEIGHT (in_info);
    request_reset (st, RESET_CAPS);
  }
  if (st->frame_view == ycbcr_view)
    GST_DEBUG_OBJECT (self, "%s %dx%d, Y'CbCr Kr %.4f Kb %.4f, %s range",
        gst_video_format_to_string (GST_VIDEO_INFO_FORMAT (in_info)),
        st->width, st->height, st->yuv.matrix.kr, st->yuv.matrix.kb,
        st->yuv.matrix.full_range ? "full" : "studio");
  else
    GST_DEBUG_OBJECT (self, "%s %dx%d, r g b at bytes %d %d %d of %d",
        gst_video_format_to_string (GST_VIDEO_INFO_FORMAT (in_info)),
        st->width, st->height, st->layout.r, st->layout.g, st->layout.b,
        st->layout.channels);
  prepare_streaming_thread (self, in_info);
  return TRUE;
}

/* Caps are set on the streaming thread. The first frame's work that OpenCV
 * sets up per thread (the copy handed to the detector: 2 to 4 ms the first
 * time, 0.1 ms after) is done here on a blank frame of the caps, so that no
 * frame waits for it. */
static void
prepare_streaming_thread (GstAamFaceSwap * self, GstVideoInfo * info)
{
  AamFaceSwapState *st = self->state;
  if (!st->swapper)
    return;
  const gsize size = GST_VIDEO_INFO_SIZE (info);
  GstBuffer *blank = gst_buffer_new_allocate (NULL, size, NULL);
  if (!blank)
    return;
  gst_buffer_memset (blank, 0, 0, size);
  GstVideoFrame frame;
  if (gst_video_frame_map (&frame, info, blank, GST_MAP_READ)) {
    const auto t0 = std::chrono::steady_clock::now ();
    try {
      st->swapper->prepare_thread (st->frame_view (&frame, *st));
      GST_DEBUG_OBJECT (self, "streaming thread prepared for %dx%d in %.2f ms",
          GST_VIDEO_INFO_WIDTH (info), GST_VIDEO_INFO_HEIGHT (info),
          aam::ms_since (t0));
    } catch (const std::exception & e) {
      /* Nothing lost: the first frame does it instead. */
      GST_DEBUG_OBJECT (self, "could not prepare the streaming thread: %s",
          e.what ());
    }
    gst_video_frame_unmap (&frame);
  }
  gst_buffer_unref (blank);
}

static gboolean
gst_aam_face_swap_sink_event (GstBaseTransform * trans, GstEvent * event)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);

  /* After a flush or a seek the next frame is unrelated to the last one. */
  switch (GST_EVENT_TYPE (event)) {
    case GST_EVENT_FLUSH_STOP:
      request_reset (self->state, RESET_FLUSH);
      break;
    case GST_EVENT_SEGMENT:
      request_reset (self->state, RESET_SEGMENT);
      break;
    default:
      break;
  }
  return GST_BASE_TRANSFORM_CLASS (parent_class)->sink_event (trans, event);
}

static GstClockTime
stream_time_of (GstBaseTransform * trans, GstClockTime timestamp)
{
  if (trans->segment.format != GST_FORMAT_TIME)
    return GST_CLOCK_TIME_NONE;
  return gst_segment_to_stream_time (&trans->segment, GST_FORMAT_TIME,
      timestamp);
}

static GstClockTime
running_time_of (GstBaseTransform * trans, GstClockTime timestamp)
{
  if (trans->segment.format != GST_FORMAT_TIME)
    return GST_CLOCK_TIME_NONE;
  return gst_segment_to_running_time (&trans->segment, GST_FORMAT_TIME,
      timestamp);
}

static void
gst_aam_face_swap_before_transform (GstBaseTransform * trans, GstBuffer * buf)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;

  const GstClockTime stream_time = stream_time_of (trans, GST_BUFFER_PTS (buf));
  if (GST_CLOCK_TIME_IS_VALID (stream_time))
    gst_object_sync_values (GST_OBJECT (self), stream_time);

  /* Every buffer passes here, but a buffer dropped by QoS never reaches
   * transform_frame_ip: a frame missed since the last one, or a discont
   * from upstream, restarts tracking. */
  if (st->awaiting_frame)
    request_reset (st, RESET_QOS_DROP);
  else if (GST_BUFFER_IS_DISCONT (buf))
    request_reset (st, RESET_DISCONT);
  st->awaiting_frame = true;
}

/* Whether the source upstream is live (a camera), by a latency query. */
static int
upstream_is_live (GstAamFaceSwap * self)
{
  GstQuery *query = gst_query_new_latency ();
  gboolean live = FALSE;
  if (gst_pad_peer_query (GST_BASE_TRANSFORM_SINK_PAD (self), query))
    gst_query_parse_latency (query, &live, NULL, NULL);
  gst_query_unref (query);
  GST_INFO_OBJECT (self, "upstream is %slive: detection runs %s", live ? "" :
      "not ", live ? "in the background" : "in the streaming thread");
  return live ? 1 : 0;
}

/* The region of a face's meta, empty if it gets none. */
static cv::Rect
meta_region (const aam::FaceReport & f, int width, int height)
{
  /* A lost face's last region is no face in this frame, unless it was
   * concealed there. */
  const bool lingering = f.id > 0 && !f.tracked;
  if (lingering && f.outcome != aam::FaceOutcome::Concealed)
    return cv::Rect ();
  return f.region & cv::Rect (0, 0, width, height);
}

/* Whether a meta would be added for any face (which needs a writable
 * buffer), before the frame is written: a lingering face that will be
 * concealed gets one, but then the frame is written anyway. */
static bool
wants_face_metas (const std::vector<aam::FaceReport> & faces, int width,
    int height)
{
  for (const aam::FaceReport & f:faces)
    if (!meta_region (f, width, height).empty ())
      return true;
  return false;
}

static void
add_face_metas (GstBuffer * buf, const std::vector<aam::FaceReport> & faces,
    int width, int height)
{
  for (const aam::FaceReport & f:faces) {
    const cv::Rect r = meta_region (f, width, height);
    if (r.empty ())
      continue;
    GstVideoRegionOfInterestMeta *meta =
        gst_buffer_add_video_region_of_interest_meta (buf, "face", r.x, r.y,
        r.width, r.height);
    meta->id = f.id;
    gst_video_region_of_interest_meta_add_param (meta,
        gst_structure_new ("aamfaceswap",
            "outcome", G_TYPE_STRING, aam::outcome_name (f.outcome),
            "quality", G_TYPE_DOUBLE, f.quality, NULL));
  }
}

/* x0, y0, x1, y1, ... of a face's landmarks (empty unless tracked). */
static void
take_landmarks (GstStructure * s, const aam::FaceReport * face)
{
  GValue landmarks = G_VALUE_INIT;
  const bool have = face && face->tracked && face->landmarks.rows () > 0;
  gst_value_array_init (&landmarks, have ? face->landmarks.size () : 0);
  if (have) {
    /* Row by row: the landmarks matrix is stored column-major. */
    for (Eigen::Index i = 0; i < face->landmarks.rows (); i++) {
      append_double (&landmarks, face->landmarks (i, 0));
      append_double (&landmarks, face->landmarks (i, 1));
    }
  }
  gst_structure_take_value (s, "landmarks", &landmarks);
}

static void
post_frame_message (GstAamFaceSwap * self, GstBuffer * buf,
    const std::vector<aam::FaceReport> & faces, double alpha, int width,
    int height)
{
  GstBaseTransform *trans = GST_BASE_TRANSFORM (self);
  const GstClockTime timestamp = GST_BUFFER_PTS (buf);
  const aam::FaceReport *first = nullptr;
  bool started = false;
  for (const aam::FaceReport & f:faces) {
    if (f.tracked && !first)
      first = &f;
    started = started || (f.tracked && f.started);
  }
  const aam::Similarity2 pose = first ? first->pose : aam::Similarity2 ();

  GstStructure *s = gst_structure_new ("aamfaceswap",
      "timestamp", G_TYPE_UINT64, timestamp,
      "stream-time", G_TYPE_UINT64, stream_time_of (trans, timestamp),
      "running-time", G_TYPE_UINT64, running_time_of (trans, timestamp),
      "duration", G_TYPE_UINT64, GST_BUFFER_DURATION (buf),
      "tracked", G_TYPE_BOOLEAN, (gboolean) (first != nullptr),
      "detected", G_TYPE_BOOLEAN, (gboolean) started,
      "quality", G_TYPE_DOUBLE, first ? first->quality : 0.0,
      "pose-scale", G_TYPE_DOUBLE, first ? pose.scale : 0.0,
      "pose-angle", G_TYPE_DOUBLE,
      first ? std::atan2 (pose.rotation (1, 0), pose.rotation (0, 0)) : 0.0,
      "pose-x", G_TYPE_DOUBLE, first ? pose.translation.x () : 0.0,
      "pose-y", G_TYPE_DOUBLE, first ? pose.translation.y () : 0.0,
      "alpha", G_TYPE_DOUBLE, alpha,
      "width", G_TYPE_INT, width, "height", G_TYPE_INT, height, NULL);
  take_landmarks (s, first);

  GValue list = G_VALUE_INIT;
  gst_value_array_init (&list, faces.size ());
  for (const aam::FaceReport & f:faces) {
    GstStructure *face = gst_structure_new ("face",
        "id", G_TYPE_INT, f.id,
        "tracked", G_TYPE_BOOLEAN, (gboolean) f.tracked,
        "started", G_TYPE_BOOLEAN, (gboolean) (f.tracked && f.started),
        "vouched", G_TYPE_BOOLEAN, (gboolean) f.vouched,
        "swapped", G_TYPE_BOOLEAN,
        (gboolean) (f.outcome == aam::FaceOutcome::Swapped),
        "concealed", G_TYPE_BOOLEAN,
        (gboolean) (f.outcome == aam::FaceOutcome::Concealed),
        "quality", G_TYPE_DOUBLE, f.quality,
        "x", G_TYPE_INT, f.region.x, "y", G_TYPE_INT, f.region.y,
        "width", G_TYPE_INT, f.region.width,
        "height", G_TYPE_INT, f.region.height,
        "target", G_TYPE_INT, f.target, NULL);
    take_landmarks (face, &f);
    GValue item = G_VALUE_INIT;
    g_value_init (&item, GST_TYPE_STRUCTURE);
    g_value_take_boxed (&item, face);
    gst_value_array_append_and_take_value (&list, &item);
  }
  gst_structure_take_value (s, "faces", &list);

  gst_element_post_message (GST_ELEMENT (self),
      gst_message_new_element (GST_OBJECT (self), s));
}

/* Says in the debug log what became of each face since the last frame:
 * found, re-detected (a lingering track taken up again), lost, gone (its
 * lingering ended), vouched for or in doubt, and a change of outcome. */
static void
log_face_events (GstAamFaceSwap * self,
    const std::vector<aam::FaceReport> & faces)
{
  AamFaceSwapState *st = self->state;
  st->seen_now.clear ();
  for (const aam::FaceReport & f:faces) {
    if (f.id <= 0)
      continue;
    const SeenFace *before = nullptr;
    for (const SeenFace & s:st->seen)
      if (s.id == f.id)
        before = &s;
    const cv::Rect & r = f.region;
    if (f.tracked && f.started && !before)
      GST_INFO_OBJECT (self, "face %d found at %dx%d+%d+%d, quality %.3f, "
          "target %d", f.id, r.width, r.height, r.x, r.y, f.quality, f.target);
    else if (f.tracked && f.started)
      GST_INFO_OBJECT (self, "face %d re-detected at %dx%d+%d+%d (its track "
          "resumes), quality %.3f", f.id, r.width, r.height, r.x, r.y,
          f.quality);
    else if (!f.tracked && before && before->tracked)
      GST_INFO_OBJECT (self, "face %d lost at %dx%d+%d+%d (it lingers there "
          "up to %d frames)", f.id, r.width, r.height, r.x, r.y,
          st->wanted.options.linger_frames);
    if (f.tracked && (!before || !before->tracked || before->vouched !=
            f.vouched))
      GST_DEBUG_OBJECT (self, "face %d %s, quality %.3f", f.id, f.vouched ?
          "vouched for" : "in doubt: not drawn on", f.quality);
    if (before && before->outcome != f.outcome)
      GST_DEBUG_OBJECT (self, "face %d now %s (was %s)", f.id,
          aam::outcome_name (f.outcome), aam::outcome_name (before->outcome));
    st->seen_now.push_back ({f.id, f.tracked, f.vouched, f.outcome});
  }
  for (const SeenFace & s:st->seen) {
    bool still = false;
    for (const SeenFace & n:st->seen_now)
      still = still || n.id == s.id;
    if (!still)
      GST_INFO_OBJECT (self, "face %d gone: its track ended", s.id);
  }
  st->seen.swap (st->seen_now);
}

/* The first half of a frame's work: takes the settings and any new models,
 * then tracks the faces without writing the frame (mapped read-only), and
 * decides whether the frame will be written. */
static GstFlowReturn
track_frame (GstAamFaceSwap * self, GstVideoFrame * frame)
{
  AamFaceSwapState *st = self->state;
  st->awaiting_frame = false;
  st->frame_tracked = false;

  /* Copied into a buffer kept from frame to frame: no allocation. */
  SETTINGS_LOCK (self);
  st->wanted = st->settings;
  SETTINGS_UNLOCK (self);
  Settings & want = st->wanted;
  if (want.detection == GST_AAM_FACE_SWAP_DETECTION_AUTO && st->live < 0)
    st->live = upstream_is_live (self);
  want.options.background_detection =
      want.detection == GST_AAM_FACE_SWAP_DETECTION_BACKGROUND ||
      (want.detection == GST_AAM_FACE_SWAP_DETECTION_AUTO && st->live > 0);

  std::unique_ptr<aam::FaceSwapper> retired;    /* freed after the mutex is let go */
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    if (st->pending) {
      GST_INFO_OBJECT (self, "new models and settings take over (%zu target "
          "model(s)): tracking restarts", st->pending->target_count ());
      retired = std::move (st->swapper);
      st->swapper = std::move (st->pending);
      st->seen.clear ();
    }
  }
  if (!st->swapper) {
    GST_ELEMENT_ERROR (self, CORE, FAILED, ("Not started"), (NULL));
    return GST_FLOW_ERROR;
  }
  aam::FaceSwapper & swapper = *st->swapper;
  if (st->reset_pending.exchange (false)) {
    const unsigned causes = st->reset_causes.exchange (0);
    GST_INFO_OBJECT (self, "tracking restarts: %s (%zu face(s) forgotten)",
        reset_causes_text (causes).c_str (), st->seen.size ());
    swapper.reset ();
    st->seen.clear ();
  }
  for (const std::string & refused:swapper.update (want.options))
    GST_ELEMENT_WARNING (self, RESOURCE, SETTINGS, ("%s", refused.c_str ()),
        ("keeping the previous value"));

  try {
    st->faces = &swapper.track (st->frame_view (frame, *st));
  } catch (const std::exception & e) {
    GST_ELEMENT_ERROR (self, STREAM, FAILED, ("Face tracking failed: %s",
            e.what ()), (NULL));
    return GST_FLOW_ERROR;
  }
  st->frame_writes = swapper.writes ();
  st->frame_tracked = true;
  return GST_FLOW_OK;
}

/* The end of a frame's work, once written or not: the log, the metas and
 * the message. */
static void
finish_frame (GstAamFaceSwap * self, GstBuffer * buf)
{
  AamFaceSwapState *st = self->state;
  const aam::FaceSwapper & swapper = *st->swapper;
  const std::vector<aam::FaceReport> & faces = *st->faces;
  st->frame_tracked = false;

  const aam::SwapTimings & t = swapper.timings ();
  GST_LOG_OBJECT (self, "%zu face(s), %d swapped, frame %s: track %.2f ms, "
      "detect %.2f ms, transfer %.2f ms, composite %.2f ms (placement %.2f, "
      "colour %.2f, render %.2f), conceal %.2f ms, total %.2f ms",
      faces.size (), t.swapped, st->frame_writes ? "written" : "untouched",
      t.track_ms, t.detect_ms, t.transfer_ms, t.composite.total (),
      t.composite.placement_ms, t.composite.colour_ms, t.composite.render_ms,
      t.conceal_ms, t.total_ms);
  log_face_events (self, faces);

  add_face_metas (buf, faces, st->width, st->height);
  if (st->wanted.post_messages)
    post_frame_message (self, buf, faces, swapper.options ().alpha,
        st->width, st->height);
}

/* Tracks the frame before GstBaseTransform would make the buffer writable,
 * which copies a buffer that is shared (behind a tee, or with an extra ref
 * held upstream): the buffer goes on as it is when nothing is drawn into it
 * and no meta is added (no face), and is made writable only when it is
 * (drawn into: pixels copied if shared; metas only: a new GstBuffer
 * sharing the memory). */
static GstFlowReturn
gst_aam_face_swap_prepare_output_buffer (GstBaseTransform * trans,
    GstBuffer * inbuf, GstBuffer ** outbuf)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;
  GstVideoFrame frame;
  if (!gst_video_frame_map (&frame, &GST_VIDEO_FILTER (trans)->in_info, inbuf,
          (GstMapFlags) (GST_MAP_READ | GST_VIDEO_FRAME_MAP_FLAG_NO_REF))) {
    GST_ELEMENT_ERROR (self, STREAM, FAILED, ("Invalid video buffer"),
        ("cannot map a buffer of %" G_GSIZE_FORMAT " bytes as the negotiated "
            "%dx%d video", gst_buffer_get_size (inbuf), st->width, st->height));
    return GST_FLOW_ERROR;
  }
  const GstFlowReturn ret = track_frame (self, &frame);
  gst_video_frame_unmap (&frame);
  if (ret != GST_FLOW_OK)
    return ret;

  if (st->frame_writes || wants_face_metas (*st->faces, st->width,
          st->height))
    return GST_BASE_TRANSFORM_CLASS (parent_class)->prepare_output_buffer
        (trans, inbuf, outbuf);
  GST_LOG_OBJECT (self, "nothing to write: the buffer goes on as it is");
  *outbuf = inbuf;
  return GST_FLOW_OK;
}

/* A frame that is written is mapped writable by GstVideoFilter, which calls
 * transform_frame_ip; one that is not is never mapped again. */
static GstFlowReturn
gst_aam_face_swap_transform_ip (GstBaseTransform * trans, GstBuffer * buf)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;
  if (!st->frame_tracked) {
    GST_ELEMENT_ERROR (self, CORE, FAILED, ("Internal error"),
        ("a buffer reached transform_ip without being tracked"));
    return GST_FLOW_ERROR;
  }
  if (st->frame_writes)
    return GST_BASE_TRANSFORM_CLASS (parent_class)->transform_ip (trans, buf);
  finish_frame (self, buf);
  return GST_FLOW_OK;
}

/* The second half of a frame's work, on the frame mapped writable: draws
 * what track_frame found. */
static GstFlowReturn
gst_aam_face_swap_transform_frame_ip (GstVideoFilter * filter,
    GstVideoFrame * frame)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (filter);
  AamFaceSwapState *st = self->state;

  try {
    aam::ImageView image = st->frame_view (frame, *st);
    st->swapper->composite (image);
  } catch (const std::exception & e) {
    st->frame_tracked = false;
    GST_ELEMENT_ERROR (self, STREAM, FAILED, ("Face swap failed: %s",
            e.what ()), (NULL));
    return GST_FLOW_ERROR;
  }
  finish_frame (self, frame->buffer);
  return GST_FLOW_OK;
}

static gboolean
plugin_init (GstPlugin * plugin)
{
  models_beside_plugin = find_models_beside (plugin);
  return GST_ELEMENT_REGISTER (aamfaceswap, plugin);
}

GST_PLUGIN_DEFINE (GST_VERSION_MAJOR,
    GST_VERSION_MINOR,
    aamfaceswap,
    "Face swap and expression transfer with Active Appearance Models",
    plugin_init, VERSION, GST_LICENSE, GST_PACKAGE_NAME, GST_PACKAGE_ORIGIN)
