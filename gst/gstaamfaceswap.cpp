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
 * Tracks a face through the video with an Active Appearance Model (the
 * source-model), transfers its expression onto another person's model (the
 * target-model) and composites the result into the frame, in place: the
 * target's face replaces the tracked one (mode face-swap), or every frame
 * shows a still photo of the target wearing the tracked expression (mode
 * expression-transfer), or only the tracked landmarks are drawn (mode track).
 * Frames in which no face is tracked pass through unchanged. Only the colour
 * bytes of the face's region are written: alpha and padding bytes never are.
 *
 * The models are loaded when the element starts (READY to PAUSED); a model or
 * scene that cannot be used makes that state change fail with an error that
 * names the file. Models, scene and tracking settings can be changed while
 * playing: the new ones are loaded in a thread of their own and take over at
 * the next frame once ready (a failure posts a warning and keeps the old ones).
 * alpha is controllable (#GstController) and, like the other per-frame
 * settings, takes effect on the next frame.
 *
 * For every frame the element posts an element message named "aamfaceswap"
 * (unless #GstAamFaceSwap:post-messages is %FALSE) with these fields:
 *
 * * `timestamp`, `stream-time`, `running-time`, `duration` (#GstClockTime):
 *   of the buffer
 * * `tracked` (#gboolean): a face is tracked in this frame
 * * `detected` (#gboolean): the face detector (re)started the track in this
 *   frame (after a loss, a seek, a flush, a dropped frame or new caps)
 * * `quality` (#gdouble): fit quality in [0, 1]
 * * `landmarks` (#GstValueArray of #gdouble): x0, y0, x1, y1, ... of every
 *   landmark of the models' scheme in pixels of the frame (0-based, x right,
 *   y down); empty when no face is tracked
 * * `pose-scale`, `pose-angle`, `pose-x`, `pose-y` (#gdouble): the similarity
 *   placing the model's reference shape (unit RMS radius) on the face: its
 *   scale (about the face's RMS radius in pixels), rotation in radians, and
 *   where the face's centre is in pixels; all 0 when no face is tracked
 * * `alpha` (#gdouble): the alpha this frame was made with
 * * `width`, `height` (#gint): of the frame
 *
 * Each buffer with a tracked face also carries a
 * #GstVideoRegionOfInterestMeta of type "face" covering the bounding box of
 * the tracked landmarks.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 v4l2src ! videoconvert ! aamfaceswap alpha=0.8 ! videoconvert ! autovideosink
 * ]| Live face swap from a webcam onto the shipped target model.
 * |[
 * gst-launch-1.0 filesrc location=in.mp4 ! decodebin ! videoconvert ! \
 *     aamfaceswap ! videoconvert ! video/x-raw,format=I420 ! x264enc ! mp4mux ! \
 *     filesink location=out.mp4
 * ]| Face swap from file to file.
 */

#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "gstaamfaceswap.h"

#include <atomic>
#include <cmath>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <vector>

#include "aam/face_swap.h"
#include "aam/model_io.h"
#include "aam/scheme.h"
#include "aam/transfer.h"

GST_DEBUG_CATEGORY_STATIC (gst_aam_face_swap_debug);
#define GST_CAT_DEFAULT gst_aam_face_swap_debug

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
#define DEFAULT_PROP_POST_MESSAGES TRUE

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
};

#define VIDEO_CAPS \
    GST_VIDEO_CAPS_MAKE ("{ RGB, BGR, RGBx, BGRx, xRGB, xBGR, RGBA, BGRA, ARGB, ABGR }")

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

namespace
{

/* The settings applied to the FaceSwapper on the streaming thread at the
 * next frame, without rebuilding it. */
struct FrameSettings
{
  double alpha = DEFAULT_PROP_ALPHA;
  std::vector<double> weights;  /* empty: the scheme's defaults */
  aam::SwapMode mode = aam::SwapMode::FaceSwap;
  bool colour_transfer = DEFAULT_PROP_COLOR_TRANSFER;
  double feather = DEFAULT_PROP_FEATHER;
  double smoothing = DEFAULT_PROP_SMOOTHING;
  bool post_messages = DEFAULT_PROP_POST_MESSAGES;

  aam::CompositorOptions compositor () const
  {
    aam::CompositorOptions o;
    o.colour_transfer = colour_transfer;
    o.feather = feather;
    o.placement_smoothing = smoothing;
    return o;
  }
};

/* The settings a FaceSwapper is built from: changing one while playing
 * builds a new one off the streaming thread. */
struct BuildSettings
{
  std::string source_model, target_model, target_scene;
  int identity_frames = DEFAULT_PROP_IDENTITY_FRAMES;
  double quality_threshold = DEFAULT_PROP_QUALITY_THRESHOLD;

  bool operator== (const BuildSettings & o) const
  {
    return source_model == o.source_model && target_model == o.target_model
        && target_scene == o.target_scene
        && identity_frames == o.identity_frames
        && quality_threshold == o.quality_threshold;
  }
  bool operator!= (const BuildSettings & o) const
  {
    return !(*this == o);
  }
};

struct Models
{
  std::string source_path, target_path;
  std::shared_ptr<const aam::Model> source, target;
};

/* Everything the streaming thread processes frames with. */
struct Engine
{
  Models models;
  FrameSettings applied;
  std::unique_ptr<aam::FaceSwapper> swapper;
};

/* Why a FaceSwapper could not be built, in words that name the file. */
struct BuildProblem
{
  GstResourceError code;
  std::string text;
};

}  /* namespace */

/* The C++ side of the element, created in _init and deleted in finalize. */
struct AamFaceSwapState
{
  /* Property values, under the object lock. */
  FrameSettings frame_settings;
  BuildSettings build_settings;

  /* Under `mutex`: the build worker and what it hands over. */
  std::mutex mutex;
  bool started = false;
  bool worker_running = false;
  std::thread worker;
  BuildSettings requested;  /* the last settings a build was attempted for */
  std::unique_ptr<Engine> pending;  /* built, waiting for the next frame */
  Models models;  /* of the newest engine, reused by the next build */

  /* Streaming thread only. */
  std::unique_ptr<Engine> engine;
  FrameSettings wanted;  /* the properties' values for this frame */
  aam::PixelLayout layout;
  int width = 0, height = 0;
  bool awaiting_frame = false;

  /* Set by events and caps, honoured at the next frame. */
  std::atomic<bool> reset_pending {false};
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
        "The target's face replaces the tracked face", "face-swap"},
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

/* The shipped models: from AAMFACESWAP_MODEL_DIR when set (an uninstalled
 * build), else from where meson installs them. */
static std::string
shipped_model_path (const char *file)
{
  const gchar *dir = g_getenv ("AAMFACESWAP_MODEL_DIR");
  if (dir == NULL || *dir == '\0')
    dir = AAMFACESWAP_MODELS_DIR;
  gchar *path = g_build_filename (dir, file, NULL);
  std::string result (path);
  g_free (path);
  return result;
}

static std::string default_source_model, default_target_model;

/* Posts an error or warning of the RESOURCE domain with a message chosen at
 * run time. */
static void
post_problem (GstAamFaceSwap * self, GstMessageType type,
    GstResourceError code, const std::string & text, const gchar * debug)
{
  gst_element_message_full (GST_ELEMENT (self), type, GST_RESOURCE_ERROR, code,
      g_strdup (text.c_str ()), g_strdup (debug), __FILE__, GST_FUNCTION,
      __LINE__);
}

static std::shared_ptr<const aam::Model>
load_model_file (const char *property, const std::string & path,
    const std::string & loaded_path,
    const std::shared_ptr<const aam::Model> & loaded)
{
  if (loaded && path == loaded_path)
    return loaded;
  try {
    return std::make_shared<const aam::Model> (aam::load_model (path));
  } catch (const aam::ModelFileError & e) {
    const bool missing = !g_file_test (path.c_str (), G_FILE_TEST_EXISTS);
    throw BuildProblem {missing ? GST_RESOURCE_ERROR_NOT_FOUND :
          GST_RESOURCE_ERROR_OPEN_READ, std::string (property) + " " + e.what ()};
  } catch (const std::exception & e) {
    throw BuildProblem {GST_RESOURCE_ERROR_OPEN_READ,
        std::string (property) + " " + path + ": " + e.what ()};
  }
}

/* Gives the swapper its scene; throws BuildProblem naming the file. */
static void
load_scene (aam::FaceSwapper & swapper, const std::string & path)
{
  if (!g_file_test (path.c_str (), G_FILE_TEST_EXISTS))
    throw BuildProblem {GST_RESOURCE_ERROR_NOT_FOUND,
        "target-scene " + path + ": no such file"};
  const cv::Mat scene = cv::imread (path, cv::IMREAD_COLOR);
  if (scene.empty ())
    throw BuildProblem {GST_RESOURCE_ERROR_OPEN_READ,
        "target-scene " + path + ": cannot be read as an image"};
  try {
    swapper.set_scene (scene);
  } catch (const std::exception & e) {
    throw BuildProblem {GST_RESOURCE_ERROR_SETTINGS,
        "target-scene " + path + ": " + e.what ()};
  }
}

/* Loads what `build` names (reusing the models of `loaded` where the paths
 * are the same) and builds a FaceSwapper with the per-frame settings of
 * `frame`. Throws BuildProblem for anything that cannot be used; a scene
 * that cannot be used outside expression-transfer only adds to `warnings`. */
static std::unique_ptr<Engine>
build_engine (const BuildSettings & build, const FrameSettings & frame,
    const Models & loaded, std::vector<BuildProblem> & warnings)
{
  auto engine = std::make_unique<Engine> ();
  Models & m = engine->models;
  m.source_path = build.source_model;
  m.target_path = build.target_model;
  m.source = load_model_file ("source-model", m.source_path,
      loaded.source_path, loaded.source);
  if (!m.source->fitting)
    throw BuildProblem {GST_RESOURCE_ERROR_SETTINGS,
        "source-model " + m.source_path + ": the model has no fitting data, "
          "so it cannot track a face (train it with aamtool train)"};
  m.target = load_model_file ("target-model", m.target_path,
      loaded.target_path, loaded.target);

  aam::SwapOptions options;
  options.alpha = frame.alpha;
  options.weights = frame.weights;
  options.compositor = frame.compositor ();
  options.identity_frames = build.identity_frames;
  options.tracker.quality_threshold = build.quality_threshold;
  try {
    engine->swapper = std::make_unique<aam::FaceSwapper> (m.source, m.target,
        options);
  } catch (const aam::IncompatibleModels & e) {
    throw BuildProblem {GST_RESOURCE_ERROR_SETTINGS,
        "source-model " + m.source_path + " and target-model " +
          m.target_path + " cannot be used together: " + e.what ()};
  } catch (const std::invalid_argument & e) {
    throw BuildProblem {GST_RESOURCE_ERROR_SETTINGS, e.what ()};
  } catch (const std::exception & e) {
    throw BuildProblem {GST_RESOURCE_ERROR_OPEN_READ,
        "cannot track with source-model " + m.source_path + ": " + e.what ()};
  }

  const bool scene_needed = frame.mode == aam::SwapMode::ExpressionTransfer;
  if (!build.target_scene.empty ()) {
    try {
      load_scene (*engine->swapper, build.target_scene);
    } catch (const BuildProblem & p) {
      if (scene_needed)
        throw;
      warnings.push_back (p);
    }
  } else if (scene_needed) {
    throw BuildProblem {GST_RESOURCE_ERROR_SETTINGS,
        "mode expression-transfer needs a target-scene (a still image of the "
          "target-model's person)"};
  }
  engine->swapper->set_mode (frame.mode);
  engine->applied = frame;
  return engine;
}

/* Why `weights` cannot be used, or "" if they can: against the scheme of
 * the loaded models, or, before they are loaded, against any known scheme
 * with that many landmarks (start() checks them against the models). */
static std::string
weights_problem (GstAamFaceSwap * self, const std::vector<double> & weights)
{
  AamFaceSwapState *st = self->state;
  if (weights.empty ())
    return "";
  const aam::LandmarkScheme *scheme;
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    scheme = st->models.target ? st->models.target->scheme : nullptr;
  }
  if (scheme == nullptr) {
    std::string counts;
    for (const std::string & name : aam::scheme_names ()) {
      const aam::LandmarkScheme & s = aam::scheme_by_name (name);
      if (static_cast<size_t> (s.point_count) == weights.size ()) {
        scheme = &s;
        break;
      }
      counts += (counts.empty ()? "" : ", ") +
          std::to_string (s.point_count) + " (" + name + ")";
    }
    if (scheme == nullptr)
      return "landmark weights: " + std::to_string (weights.size ()) +
          " values given; the landmark schemes have " + counts + " landmarks";
  }
  try {
    aam::checked_weights (*scheme, weights);
  } catch (const std::exception & e) {
    return e.what ();
  }
  return "";
}

/* build_engine, with what cannot be used posted as a message of `type`
 * (with `debug`) and the scene warnings as warnings; null on failure. */
static std::unique_ptr<Engine>
try_build_engine (GstAamFaceSwap * self, const BuildSettings & build,
    const FrameSettings & frame, const Models & loaded, GstMessageType type,
    const gchar * debug)
{
  GST_INFO_OBJECT (self, "loading source-model %s, target-model %s",
      build.source_model.c_str (), build.target_model.c_str ());
  std::vector<BuildProblem> warnings;
  std::unique_ptr<Engine> engine;
  try {
    engine = build_engine (build, frame, loaded, warnings);
  } catch (const BuildProblem & p) {
    post_problem (self, type, p.code, p.text, debug);
  } catch (const std::exception & e) {
    post_problem (self, type, GST_RESOURCE_ERROR_FAILED, e.what (), debug);
  }
  if (engine)
    for (const BuildProblem & w : warnings)
      post_problem (self, GST_MESSAGE_WARNING, w.code, w.text, NULL);
  return engine;
}

/* The build worker: builds FaceSwappers for the build settings until they
 * stop changing, handing each over through `pending`. */
static void
build_worker (GstAamFaceSwap * self)
{
  AamFaceSwapState *st = self->state;
  for (;;) {
    BuildSettings build;
    FrameSettings frame;
    Models loaded;
    {
      /* Deciding to stop under the mutex that request_build() takes means a
       * change made meanwhile is either seen here or starts a new worker. */
      std::lock_guard<std::mutex> lock (st->mutex);
      GST_OBJECT_LOCK (self);
      build = st->build_settings;
      frame = st->frame_settings;
      GST_OBJECT_UNLOCK (self);
      if (!st->started || build == st->requested) {
        st->worker_running = false;
        return;
      }
      st->requested = build;
      loaded = st->models;
    }
    std::unique_ptr<Engine> engine = try_build_engine (self, build, frame,
        loaded, GST_MESSAGE_WARNING, "keeping the models and settings in use");
    if (engine) {
      std::lock_guard<std::mutex> lock (st->mutex);
      if (st->started) {
        st->models = engine->models;
        st->pending = std::move (engine);
      }
    }
  }
}

/* Starts the build worker; under st->mutex. Returns why it could not be
 * started, or "": the caller warns after letting go of the mutex (a bus
 * handler may set a property, which takes it). */
static std::string
start_worker_locked (GstAamFaceSwap * self)
{
  AamFaceSwapState *st = self->state;
  try {
    st->worker = std::thread (build_worker, self);
    st->worker_running = true;
  } catch (const std::exception & e) {
    return e.what ();
  }
  return "";
}

static void
warn_worker_problem (GstAamFaceSwap * self, const std::string & problem)
{
  if (!problem.empty ())
    GST_ELEMENT_WARNING (self, RESOURCE, FAILED,
        ("Cannot start loading the new models: %s", problem.c_str ()), (NULL));
}

/* After a change of a build setting: builds a new FaceSwapper in the
 * background if the element is running (start() builds the first one). */
static void
request_build (GstAamFaceSwap * self)
{
  AamFaceSwapState *st = self->state;
  std::string problem;
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    if (!st->started || st->worker_running)
      return;
    if (st->worker.joinable ())
      st->worker.join ();       /* it has finished: worker_running is false */
    problem = start_worker_locked (self);
  }
  warn_worker_problem (self, problem);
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
          "Model file that tracks the person in the video (must have fitting "
          "data); unset: the shipped " DEFAULT_SOURCE_MODEL_FILE,
          default_source_model.c_str (), flags));
  g_object_class_install_property (gobject_class, PROP_TARGET_MODEL,
      g_param_spec_string ("target-model", "Target model",
          "Model file of the person whose face is rendered (same landmark "
          "scheme and reference frame as source-model); unset: the shipped "
          DEFAULT_TARGET_MODEL_FILE, default_target_model.c_str (), flags));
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
          "Temporal smoothing of the face's placement: 0 follows every frame, "
          "values towards 1 follow more slowly", 0.0, 0.95,
          DEFAULT_PROP_SMOOTHING, flags));
  g_object_class_install_property (gobject_class, PROP_IDENTITY_FRAMES,
      g_param_spec_int ("identity-frames", "Identity frames",
          "Learn the source person's own average appearance over this many "
          "tracked frames and transfer only the expression; 0 transfers "
          "everything (for a person-specific source-model)",
          0, G_MAXINT, DEFAULT_PROP_IDENTITY_FRAMES, flags));
  g_object_class_install_property (gobject_class, PROP_QUALITY_THRESHOLD,
      g_param_spec_double ("quality-threshold", "Quality threshold",
          "Fit quality below which the face counts as lost; negative: the "
          "threshold learnt with the source-model", -1.0, 1.0,
          DEFAULT_PROP_QUALITY_THRESHOLD, flags));
  g_object_class_install_property (gobject_class, PROP_POST_MESSAGES,
      g_param_spec_boolean ("post-messages", "Post messages",
          "Post an element message \"aamfaceswap\" for every frame",
          DEFAULT_PROP_POST_MESSAGES, flags));

  gst_element_class_set_static_metadata (element_class,
      "AAM face swap", "Filter/Effect/Video",
      "Tracks a face with an Active Appearance Model and transfers its "
      "expression onto another person's face model",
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
  vfilter_class->set_info = GST_DEBUG_FUNCPTR (gst_aam_face_swap_set_info);
  vfilter_class->transform_frame_ip =
      GST_DEBUG_FUNCPTR (gst_aam_face_swap_transform_frame_ip);

  gst_type_mark_as_plugin_api (GST_TYPE_AAM_FACE_SWAP_MODE, (GstPluginAPIFlags) 0);
}

static void
gst_aam_face_swap_init (GstAamFaceSwap * self)
{
  self->state = new AamFaceSwapState ();
  self->state->build_settings.source_model = default_source_model;
  self->state->build_settings.target_model = default_target_model;
  /* Dropped frames restart tracking (see before_transform). */
  gst_base_transform_set_qos_enabled (GST_BASE_TRANSFORM (self), TRUE);
}

/* Marks the element stopped and waits for a model load in progress. */
static void
stop_worker (AamFaceSwapState * st)
{
  std::thread worker;
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    st->started = false;
    worker = std::move (st->worker);
  }
  if (worker.joinable ())
    worker.join ();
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

/* Sets landmark-weights, or refuses them with a warning naming the problem
 * (the previous weights stay). */
static void
set_landmark_weights (GstAamFaceSwap * self, const GValue * value)
{
  std::vector<double> weights;
  const guint n = gst_value_array_get_size (value);
  for (guint i = 0; i < n; i++)
    weights.push_back (g_value_get_double (gst_value_array_get_value (value,
                i)));
  const std::string problem = weights_problem (self, weights);
  if (!problem.empty ()) {
    GST_ELEMENT_WARNING (self, RESOURCE, SETTINGS,
        ("Refusing landmark-weights: %s", problem.c_str ()),
        ("keeping the previous weights"));
    return;
  }
  GST_OBJECT_LOCK (self);
  self->state->frame_settings.weights = std::move (weights);
  GST_OBJECT_UNLOCK (self);
}

static void
gst_aam_face_swap_set_property (GObject * object, guint prop_id,
    const GValue * value, GParamSpec * pspec)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (object);
  AamFaceSwapState *st = self->state;
  bool rebuild = false;

  /* Checked before the object lock is taken: weights_problem() takes
   * st->mutex, which is always taken before the object lock. */
  if (prop_id == PROP_LANDMARK_WEIGHTS) {
    set_landmark_weights (self, value);
    return;
  }

  GST_OBJECT_LOCK (self);
  FrameSettings & frame = st->frame_settings;
  BuildSettings & build = st->build_settings;
  switch (prop_id) {
    case PROP_ALPHA:
      frame.alpha = g_value_get_double (value);
      break;
    case PROP_SOURCE_MODEL:
      build.source_model = path_or_default (value, default_source_model);
      rebuild = true;
      break;
    case PROP_TARGET_MODEL:
      build.target_model = path_or_default (value, default_target_model);
      rebuild = true;
      break;
    case PROP_MODE:
      frame.mode = swap_mode_of (g_value_get_enum (value));
      break;
    case PROP_TARGET_SCENE:
      build.target_scene = path_or_default (value, "");
      rebuild = true;
      break;
    case PROP_COLOR_TRANSFER:
      frame.colour_transfer = g_value_get_boolean (value);
      break;
    case PROP_FEATHER:
      frame.feather = g_value_get_double (value);
      break;
    case PROP_SMOOTHING:
      frame.smoothing = g_value_get_double (value);
      break;
    case PROP_IDENTITY_FRAMES:
      build.identity_frames = g_value_get_int (value);
      rebuild = true;
      break;
    case PROP_QUALITY_THRESHOLD:
      build.quality_threshold = g_value_get_double (value);
      rebuild = true;
      break;
    case PROP_POST_MESSAGES:
      frame.post_messages = g_value_get_boolean (value);
      break;
    default:
      G_OBJECT_WARN_INVALID_PROPERTY_ID (object, prop_id, pspec);
      break;
  }
  GST_OBJECT_UNLOCK (self);

  if (rebuild)
    request_build (self);
}

static void
gst_aam_face_swap_get_property (GObject * object, guint prop_id,
    GValue * value, GParamSpec * pspec)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (object);
  AamFaceSwapState *st = self->state;

  GST_OBJECT_LOCK (self);
  const FrameSettings & frame = st->frame_settings;
  const BuildSettings & build = st->build_settings;
  switch (prop_id) {
    case PROP_ALPHA:
      g_value_set_double (value, frame.alpha);
      break;
    case PROP_SOURCE_MODEL:
      g_value_set_string (value, build.source_model.c_str ());
      break;
    case PROP_TARGET_MODEL:
      g_value_set_string (value, build.target_model.c_str ());
      break;
    case PROP_LANDMARK_WEIGHTS:
      for (double w:frame.weights) {
        GValue v = G_VALUE_INIT;
        g_value_init (&v, G_TYPE_DOUBLE);
        g_value_set_double (&v, w);
        gst_value_array_append_and_take_value (value, &v);
      }
      break;
    case PROP_MODE:
      g_value_set_enum (value, mode_of_swap (frame.mode));
      break;
    case PROP_TARGET_SCENE:
      g_value_set_string (value, build.target_scene.empty ()? NULL :
          build.target_scene.c_str ());
      break;
    case PROP_COLOR_TRANSFER:
      g_value_set_boolean (value, frame.colour_transfer);
      break;
    case PROP_FEATHER:
      g_value_set_double (value, frame.feather);
      break;
    case PROP_SMOOTHING:
      g_value_set_double (value, frame.smoothing);
      break;
    case PROP_IDENTITY_FRAMES:
      g_value_set_int (value, build.identity_frames);
      break;
    case PROP_QUALITY_THRESHOLD:
      g_value_set_double (value, build.quality_threshold);
      break;
    case PROP_POST_MESSAGES:
      g_value_set_boolean (value, frame.post_messages);
      break;
    default:
      G_OBJECT_WARN_INVALID_PROPERTY_ID (object, prop_id, pspec);
      break;
  }
  GST_OBJECT_UNLOCK (self);
}

/* Loads the models (and scene) like gstonnxinference: a file that cannot be
 * used fails the state change with an error naming it. */
static gboolean
gst_aam_face_swap_start (GstBaseTransform * trans)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;

  GST_OBJECT_LOCK (self);
  const BuildSettings build = st->build_settings;
  const FrameSettings frame = st->frame_settings;
  GST_OBJECT_UNLOCK (self);

  std::unique_ptr<Engine> engine = try_build_engine (self, build, frame,
      Models (), GST_MESSAGE_ERROR, NULL);
  if (!engine)
    return FALSE;

  std::string problem;
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    st->models = engine->models;
    st->requested = build;
    st->pending.reset ();
    st->engine = std::move (engine);
    st->started = true;
    st->awaiting_frame = false;
    st->reset_pending = false;
    /* A build setting changed while this build ran: build again. */
    GST_OBJECT_LOCK (self);
    const bool changed = st->build_settings != build;
    GST_OBJECT_UNLOCK (self);
    if (changed)
      problem = start_worker_locked (self);
  }
  warn_worker_problem (self, problem);
  return TRUE;
}

static gboolean
gst_aam_face_swap_stop (GstBaseTransform * trans)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);
  AamFaceSwapState *st = self->state;
  stop_worker (st);

  std::lock_guard<std::mutex> lock (st->mutex);
  st->pending.reset ();
  st->engine.reset ();
  st->models = Models ();
  st->requested = BuildSettings ();
  st->width = st->height = 0;
  return TRUE;
}

/* Picks the byte layout per caps, never per frame. */
static gboolean
gst_aam_face_swap_set_info (GstVideoFilter * filter, GstCaps *,
    GstVideoInfo * in_info, GstCaps *, GstVideoInfo *)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (filter);
  AamFaceSwapState *st = self->state;
  aam::PixelLayout layout;

  switch (GST_VIDEO_INFO_FORMAT (in_info)) {
    case GST_VIDEO_FORMAT_RGB:
      layout = {3, 0, 1, 2};
      break;
    case GST_VIDEO_FORMAT_BGR:
      layout = {3, 2, 1, 0};
      break;
    case GST_VIDEO_FORMAT_RGBx:
    case GST_VIDEO_FORMAT_RGBA:
      layout = {4, 0, 1, 2};
      break;
    case GST_VIDEO_FORMAT_BGRx:
    case GST_VIDEO_FORMAT_BGRA:
      layout = {4, 2, 1, 0};
      break;
    case GST_VIDEO_FORMAT_xRGB:
    case GST_VIDEO_FORMAT_ARGB:
      layout = {4, 1, 2, 3};
      break;
    case GST_VIDEO_FORMAT_xBGR:
    case GST_VIDEO_FORMAT_ABGR:
      layout = {4, 3, 2, 1};
      break;
    default:
      GST_ERROR_OBJECT (self, "unsupported format %s",
          gst_video_format_to_string (GST_VIDEO_INFO_FORMAT (in_info)));
      return FALSE;
  }
  st->layout = layout;
  /* A face tracked at another size says nothing about this one. */
  if (GST_VIDEO_INFO_WIDTH (in_info) != st->width ||
      GST_VIDEO_INFO_HEIGHT (in_info) != st->height) {
    st->width = GST_VIDEO_INFO_WIDTH (in_info);
    st->height = GST_VIDEO_INFO_HEIGHT (in_info);
    st->reset_pending = true;
  }
  GST_DEBUG_OBJECT (self, "%s %dx%d", gst_video_format_to_string
      (GST_VIDEO_INFO_FORMAT (in_info)), st->width, st->height);
  return TRUE;
}

static gboolean
gst_aam_face_swap_sink_event (GstBaseTransform * trans, GstEvent * event)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (trans);

  /* After a flush or a seek the next frame is unrelated to the last one. */
  switch (GST_EVENT_TYPE (event)) {
    case GST_EVENT_FLUSH_STOP:
    case GST_EVENT_SEGMENT:
      self->state->reset_pending = true;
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
  if (st->awaiting_frame || GST_BUFFER_IS_DISCONT (buf))
    st->reset_pending = true;
  st->awaiting_frame = true;
}

/* Applies what changed in the per-frame settings since the last frame. A
 * setting the swapper refuses is reported once and the old one stays. */
static void
apply_frame_settings (GstAamFaceSwap * self, Engine & engine,
    const FrameSettings & want)
{
  FrameSettings & have = engine.applied;
  aam::FaceSwapper & swapper = *engine.swapper;
  auto attempt =[self] (const char *what, const char *keeping, auto apply) {
    try {
      apply ();
    } catch (const std::exception & e) {
      GST_ELEMENT_WARNING (self, RESOURCE, SETTINGS,
          ("Refusing %s: %s", what, e.what ()), ("%s", keeping));
    }
  };

  if (want.alpha != have.alpha) {
    have.alpha = want.alpha;
    attempt ("alpha", "keeping the previous alpha", [&] {
          swapper.set_alpha (want.alpha);});
  }
  if (want.weights != have.weights) {
    have.weights = want.weights;
    attempt ("landmark-weights", "keeping the previous weights", [&] {
          swapper.set_weights (want.weights);});
  }
  if (want.colour_transfer != have.colour_transfer ||
      want.feather != have.feather || want.smoothing != have.smoothing) {
    have.colour_transfer = want.colour_transfer;
    have.feather = want.feather;
    have.smoothing = want.smoothing;
    attempt ("the compositing settings", "keeping the previous ones", [&] {
          swapper.set_compositor_options (want.compositor ());});
  }
  if (want.mode != have.mode) {
    have.mode = want.mode;
    attempt ("the new mode", "set target-scene to a still image of the "
        "target-model's person for expression-transfer", [&] {
          swapper.set_mode (want.mode);});
  }
}

static void
add_face_meta (GstBuffer * buf, const aam::Shape & landmarks, int width,
    int height)
{
  const double x0 = std::floor (landmarks.col (0).minCoeff ());
  const double y0 = std::floor (landmarks.col (1).minCoeff ());
  const double x1 = std::ceil (landmarks.col (0).maxCoeff ()) + 1;
  const double y1 = std::ceil (landmarks.col (1).maxCoeff ()) + 1;
  const int left = (int) CLAMP (x0, 0.0, (double) width);
  const int top = (int) CLAMP (y0, 0.0, (double) height);
  const int right = (int) CLAMP (x1, 0.0, (double) width);
  const int bottom = (int) CLAMP (y1, 0.0, (double) height);
  if (right > left && bottom > top)
    gst_buffer_add_video_region_of_interest_meta (buf, "face", left, top,
        right - left, bottom - top);
}

static void
post_frame_message (GstAamFaceSwap * self, GstBuffer * buf,
    const aam::TrackResult & r, double alpha, int width, int height)
{
  GstBaseTransform *trans = GST_BASE_TRANSFORM (self);
  const GstClockTime timestamp = GST_BUFFER_PTS (buf);
  const bool tracked = r.tracked && r.landmarks.rows () > 0;
  const aam::Similarity2 & pose = r.state.pose;

  GstStructure *s = gst_structure_new ("aamfaceswap",
      "timestamp", G_TYPE_UINT64, timestamp,
      "stream-time", G_TYPE_UINT64, stream_time_of (trans, timestamp),
      "running-time", G_TYPE_UINT64, running_time_of (trans, timestamp),
      "duration", G_TYPE_UINT64, GST_BUFFER_DURATION (buf),
      "tracked", G_TYPE_BOOLEAN, (gboolean) tracked,
      "detected", G_TYPE_BOOLEAN, (gboolean) (tracked && r.detected),
      "quality", G_TYPE_DOUBLE, r.quality,
      "pose-scale", G_TYPE_DOUBLE, tracked ? pose.scale : 0.0,
      "pose-angle", G_TYPE_DOUBLE,
      tracked ? std::atan2 (pose.rotation (1, 0), pose.rotation (0, 0)) : 0.0,
      "pose-x", G_TYPE_DOUBLE, tracked ? pose.translation.x () : 0.0,
      "pose-y", G_TYPE_DOUBLE, tracked ? pose.translation.y () : 0.0,
      "alpha", G_TYPE_DOUBLE, alpha,
      "width", G_TYPE_INT, width, "height", G_TYPE_INT, height, NULL);

  GValue landmarks = G_VALUE_INIT;
  gst_value_array_init (&landmarks, tracked ? r.landmarks.size () : 0);
  if (tracked) {
    GValue v = G_VALUE_INIT;
    g_value_init (&v, G_TYPE_DOUBLE);
    for (Eigen::Index i = 0; i < r.landmarks.size (); i++) {
      g_value_set_double (&v, r.landmarks.data ()[i]);
      gst_value_array_append_value (&landmarks, &v);
    }
    g_value_unset (&v);
  }
  gst_structure_take_value (s, "landmarks", &landmarks);

  gst_element_post_message (GST_ELEMENT (self),
      gst_message_new_element (GST_OBJECT (self), s));
}

static GstFlowReturn
gst_aam_face_swap_transform_frame_ip (GstVideoFilter * filter,
    GstVideoFrame * frame)
{
  GstAamFaceSwap *self = GST_AAM_FACE_SWAP (filter);
  AamFaceSwapState *st = self->state;
  st->awaiting_frame = false;

  /* Copied into a buffer kept from frame to frame: no allocation. */
  GST_OBJECT_LOCK (self);
  st->wanted = st->frame_settings;
  GST_OBJECT_UNLOCK (self);
  const FrameSettings & want = st->wanted;

  std::unique_ptr<Engine> retired;  /* freed after the mutex is let go */
  {
    std::lock_guard<std::mutex> lock (st->mutex);
    if (st->pending) {
      GST_INFO_OBJECT (self, "new models and settings take over");
      retired = std::move (st->engine);
      st->engine = std::move (st->pending);
    }
  }
  if (!st->engine) {
    GST_ELEMENT_ERROR (self, CORE, FAILED, ("Not started"), (NULL));
    return GST_FLOW_ERROR;
  }
  Engine & engine = *st->engine;
  if (st->reset_pending.exchange (false))
    engine.swapper->reset ();
  apply_frame_settings (self, engine, want);

  const int width = GST_VIDEO_FRAME_WIDTH (frame);
  const int height = GST_VIDEO_FRAME_HEIGHT (frame);
  /* The plane as it is, padded rows included: the core writes only the
   * colour bytes of the face's region. */
  cv::Mat image (height, width, st->layout.channels == 3 ? CV_8UC3 : CV_8UC4,
      GST_VIDEO_FRAME_PLANE_DATA (frame, 0),
      (size_t) GST_VIDEO_FRAME_PLANE_STRIDE (frame, 0));
  const aam::TrackResult *result;
  try {
    result = &engine.swapper->process (image, st->layout);
  } catch (const std::exception & e) {
    GST_ELEMENT_ERROR (self, STREAM, FAILED, ("Face swap failed: %s",
            e.what ()), (NULL));
    return GST_FLOW_ERROR;
  }

  const aam::SwapTimings & t = engine.swapper->timings ();
  GST_LOG_OBJECT (self, "tracked %d quality %.3f: track %.2f ms, transfer "
      "%.2f ms, composite %.2f ms", result->tracked, result->quality,
      t.track_ms, t.transfer_ms, t.composite.placement_ms + t.composite.colour_ms
      + t.composite.render_ms);

  if (result->tracked && result->landmarks.rows () > 0)
    add_face_meta (frame->buffer, result->landmarks, width, height);
  if (want.post_messages)
    post_frame_message (self, frame->buffer, *result, engine.applied.alpha,
        width, height);
  return GST_FLOW_OK;
}

static gboolean
plugin_init (GstPlugin * plugin)
{
  return GST_ELEMENT_REGISTER (aamfaceswap, plugin);
}

GST_PLUGIN_DEFINE (GST_VERSION_MAJOR,
    GST_VERSION_MINOR,
    aamfaceswap,
    "Face swap and expression transfer with Active Appearance Models",
    plugin_init, VERSION, GST_LICENSE, GST_PACKAGE_NAME, GST_PACKAGE_ORIGIN)
