#include "gst_test_support.h"

#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "aam/fitter.h"
#include "aam/model_io.h"
#include "aam/warp.h"
#include "test_support.h"

namespace gsttest {

std::string model_path(const std::string& name) { return testing_support::shipped_model_path(name); }

std::shared_ptr<const aam::Model> generic_model() { return testing_support::shipped_model("generic-ibug68.aam"); }

std::shared_ptr<const aam::Model> franck_model() { return testing_support::shipped_model("franck-ibug68.aam"); }

aam::PixelLayout layout_of(GstVideoFormat format) {
  switch (format) {
    case GST_VIDEO_FORMAT_RGB: return {3, 0, 1, 2};
    case GST_VIDEO_FORMAT_BGR: return {3, 2, 1, 0};
    case GST_VIDEO_FORMAT_RGBx:
    case GST_VIDEO_FORMAT_RGBA: return {4, 0, 1, 2};
    case GST_VIDEO_FORMAT_BGRx:
    case GST_VIDEO_FORMAT_BGRA: return {4, 2, 1, 0};
    case GST_VIDEO_FORMAT_xRGB:
    case GST_VIDEO_FORMAT_ARGB: return {4, 1, 2, 3};
    case GST_VIDEO_FORMAT_xBGR:
    case GST_VIDEO_FORMAT_ABGR: return {4, 3, 2, 1};
    default: throw std::invalid_argument("not a format of the element");
  }
}

const std::vector<GstVideoFormat>& element_formats() {
  static const std::vector<GstVideoFormat> formats = {
      GST_VIDEO_FORMAT_RGB,  GST_VIDEO_FORMAT_BGR,  GST_VIDEO_FORMAT_RGBx, GST_VIDEO_FORMAT_BGRx,
      GST_VIDEO_FORMAT_xRGB, GST_VIDEO_FORMAT_xBGR, GST_VIDEO_FORMAT_RGBA, GST_VIDEO_FORMAT_BGRA,
      GST_VIDEO_FORMAT_ARGB, GST_VIDEO_FORMAT_ABGR};
  return formats;
}

const std::vector<GstVideoFormat>& yuv_formats() {
  static const std::vector<GstVideoFormat> formats = {
      GST_VIDEO_FORMAT_I420, GST_VIDEO_FORMAT_YV12, GST_VIDEO_FORMAT_NV12, GST_VIDEO_FORMAT_NV21,
      GST_VIDEO_FORMAT_YUY2, GST_VIDEO_FORMAT_UYVY, GST_VIDEO_FORMAT_Y42B, GST_VIDEO_FORMAT_Y444};
  return formats;
}

bool is_yuv(GstVideoFormat format) { return GST_VIDEO_FORMAT_INFO_IS_YUV(gst_video_format_get_info(format)); }

std::vector<guint8> convert_bytes(const GstVideoInfo& from, const std::vector<guint8>& bytes, const GstVideoInfo& to) {
  std::vector<guint8> out(GST_VIDEO_INFO_SIZE(&to), 0);
  GstVideoFrame in_frame, out_frame;
  GstVideoInfo in_info = from, out_info = to;
  // Frames over plain memory: GstVideoFrame needs buffers.
  GstBuffer* in_buf = gst_buffer_new_wrapped_full(GST_MEMORY_FLAG_READONLY, const_cast<guint8*>(bytes.data()),
                                                  bytes.size(), 0, bytes.size(), nullptr, nullptr);
  GstBuffer* out_buf = gst_buffer_new_wrapped_full(GstMemoryFlags(0), out.data(), out.size(), 0, out.size(), nullptr,
                                                   nullptr);
  EXPECT_TRUE(gst_video_frame_map(&in_frame, &in_info, in_buf, GST_MAP_READ));
  EXPECT_TRUE(gst_video_frame_map(&out_frame, &out_info, out_buf, GST_MAP_WRITE));
  GstVideoConverter* converter = gst_video_converter_new(&in_info, &out_info, nullptr);
  gst_video_converter_frame(converter, &in_frame, &out_frame);
  gst_video_converter_free(converter);
  gst_video_frame_unmap(&in_frame);
  gst_video_frame_unmap(&out_frame);
  gst_buffer_unref(in_buf);
  gst_buffer_unref(out_buf);
  return out;
}

namespace {

// Calls f(byte offset, component, sample x, sample y) for every sample of
// every component of a frame of `info`.
template <typename F>
void for_each_sample(const GstVideoInfo& info, const F& f) {
  const GstVideoFormatInfo* finfo = info.finfo;
  for (guint c = 0; c < GST_VIDEO_INFO_N_COMPONENTS(&info); ++c) {
    const int plane = GST_VIDEO_FORMAT_INFO_PLANE(finfo, c);
    const size_t base = GST_VIDEO_INFO_PLANE_OFFSET(&info, plane) + GST_VIDEO_FORMAT_INFO_POFFSET(finfo, c);
    const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&info, plane), pstride = GST_VIDEO_INFO_COMP_PSTRIDE(&info, c);
    for (int sy = 0; sy < GST_VIDEO_INFO_COMP_HEIGHT(&info, c); ++sy)
      for (int sx = 0; sx < GST_VIDEO_INFO_COMP_WIDTH(&info, c); ++sx)
        f(base + static_cast<size_t>(sy) * stride + static_cast<size_t>(sx) * pstride, static_cast<int>(c), sx, sy);
  }
}

aam::Shape face_shape(const aam::Model& m, double scale, double cx, double cy) {
  aam::FitState s;
  s.pose.scale = scale;
  s.pose.translation << cx, cy;
  s.params = Eigen::VectorXd::Zero(m.shape.modes());
  return aam::shape_in_image(m, s);
}

}  // namespace

GstBuffer* TestFrame::buffer(GstClockTime pts, GstClockTime duration) const {
  GstBuffer* buf = gst_buffer_new_allocate(nullptr, bytes.size(), nullptr);
  gst_buffer_fill(buf, 0, bytes.data(), bytes.size());
  gst_buffer_add_video_meta_full(buf, GST_VIDEO_FRAME_FLAG_NONE, GST_VIDEO_INFO_FORMAT(&info),
                                 GST_VIDEO_INFO_WIDTH(&info), GST_VIDEO_INFO_HEIGHT(&info),
                                 GST_VIDEO_INFO_N_PLANES(&info), const_cast<gsize*>(info.offset),
                                 const_cast<gint*>(info.stride));
  GST_BUFFER_PTS(buf) = pts;
  GST_BUFFER_DURATION(buf) = duration;
  return buf;
}

cv::Rect TestFrame::face_box(double margin) const {
  if (face.rows() == 0) return {};
  const double x0 = face.col(0).minCoeff(), x1 = face.col(0).maxCoeff();
  const double y0 = face.col(1).minCoeff(), y1 = face.col(1).maxCoeff();
  const double m = margin * (x1 - x0);
  const int left = std::max(0, static_cast<int>(std::floor(x0 - m)));
  const int top = std::max(0, static_cast<int>(std::floor(y0 - m)));
  const int right = std::min(GST_VIDEO_INFO_WIDTH(&info), static_cast<int>(std::ceil(x1 + m)) + 1);
  const int bottom = std::min(GST_VIDEO_INFO_HEIGHT(&info), static_cast<int>(std::ceil(y1 + m)) + 1);
  return {left, top, right - left, bottom - top};
}

TestFrame make_frame(GstVideoFormat format, int width, int height, double face_scale, const GstVideoAlignment* align,
                     cv::Vec3b background, const aam::Model* model, double cx, double cy) {
  TestFrame f;
  if (is_yuv(format))  // drawn in BGRx, then converted
    return converted(make_frame(GST_VIDEO_FORMAT_BGRx, width, height, face_scale, nullptr, background, model, cx, cy),
                     format, align);
  gst_video_info_set_format(&f.info, format, width, height);
  if (align) {
    GstVideoAlignment a = *align;
    EXPECT_TRUE(gst_video_info_align(&f.info, &a));
  }
  f.other = 0x5a;
  f.padding = 0xa5;
  f.bytes.assign(GST_VIDEO_INFO_SIZE(&f.info), f.padding);
  const aam::PixelLayout layout = layout_of(format);
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&f.info, 0);
  guint8* plane = f.bytes.data() + GST_VIDEO_INFO_PLANE_OFFSET(&f.info, 0);
  for (int y = 0; y < height; ++y) {
    guint8* row = plane + static_cast<size_t>(y) * stride;
    for (int x = 0; x < width; ++x) {
      guint8* px = row + static_cast<size_t>(x) * layout.channels;
      for (int c = 0; c < layout.channels; ++c) px[c] = f.other;
      px[layout.r] = background[0];
      px[layout.g] = background[1];
      px[layout.b] = background[2];
    }
  }
  if (face_scale > 0) {
    add_face(f, face_scale, cx < 0 ? width / 2.0 : cx, cy < 0 ? height / 2.0 : cy, model);
    f.face = f.faces.front();
  }
  return f;
}

TestFrame converted(const TestFrame& rgb, GstVideoFormat format, const GstVideoAlignment* align) {
  TestFrame f;
  gst_video_info_set_format(&f.info, format, GST_VIDEO_INFO_WIDTH(&rgb.info), GST_VIDEO_INFO_HEIGHT(&rgb.info));
  if (align) {
    GstVideoAlignment a = *align;
    EXPECT_TRUE(gst_video_info_align(&f.info, &a));
  }
  f.padding = 0xa5;
  const std::vector<guint8> bytes = convert_bytes(rgb.info, rgb.bytes, f.info);
  // The padding keeps its own byte.
  f.bytes.assign(bytes.size(), f.padding);
  for_each_sample(f.info, [&](size_t at, int, int, int) { f.bytes[at] = bytes[at]; });
  f.face = rgb.face;
  f.faces = rgb.faces;
  return f;
}

void add_face(TestFrame& f, double scale, double cx, double cy, const aam::Model* model) {
  const aam::Model& m = model ? *model : *generic_model();
  const GstVideoFormat format = GST_VIDEO_INFO_FORMAT(&f.info);
  if (is_yuv(format)) throw std::invalid_argument("add_face draws into packed RGB frames only");
  const aam::PixelLayout layout = layout_of(format);
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&f.info, 0);
  guint8* plane = f.bytes.data() + GST_VIDEO_INFO_PLANE_OFFSET(&f.info, 0);
  const aam::Shape face = face_shape(m, scale, cx, cy);
  cv::Mat image(GST_VIDEO_INFO_HEIGHT(&f.info), GST_VIDEO_INFO_WIDTH(&f.info),
                layout.channels == 3 ? CV_8UC3 : CV_8UC4, plane, static_cast<size_t>(stride));
  aam::render_texture(*m.texture_frame, m.texture.mean.data(), face, image, layout);
  f.faces.push_back(face);
}

cv::Mat bgr_frame(int width, int height, double face_scale, cv::Vec3b background, const aam::Model& model) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(background[2], background[1], background[0]));
  if (face_scale > 0)
    aam::render_texture(*model.texture_frame, model.texture.mean.data(),
                        face_shape(model, face_scale, width / 2.0, height / 2.0), image, aam::PixelLayout::bgr());
  return image;
}

std::vector<guint8> buffer_bytes(GstBuffer* buffer) {
  GstMapInfo map;
  EXPECT_TRUE(gst_buffer_map(buffer, &map, GST_MAP_READ));
  std::vector<guint8> bytes(map.data, map.data + map.size);
  gst_buffer_unmap(buffer, &map);
  return bytes;
}

ByteDiff compare_bytes(const TestFrame& in, const std::vector<guint8>& out, const cv::Rect& allowed) {
  ByteDiff d;
  EXPECT_EQ(in.bytes.size(), out.size());
  if (is_yuv(GST_VIDEO_INFO_FORMAT(&in.info))) {
    // Every byte is padding unless it is a sample of a component.
    std::vector<signed char> inside(in.bytes.size(), -1);
    const GstVideoFormatInfo* finfo = in.info.finfo;
    for_each_sample(in.info, [&](size_t at, int c, int sx, int sy) {
      const int ws = GST_VIDEO_FORMAT_INFO_W_SUB(finfo, c), hs = GST_VIDEO_FORMAT_INFO_H_SUB(finfo, c);
      const cv::Rect covered(sx << ws, sy << hs, 1 << ws, 1 << hs);
      inside[at] = (covered & allowed).area() > 0;
    });
    const size_t n = std::min(in.bytes.size(), out.size());
    for (size_t i = 0; i < n; ++i) {
      if (in.bytes[i] == out[i]) continue;
      if (inside[i] < 0)
        ++d.padding;
      else if (inside[i])
        ++d.colour_inside;
      else
        ++d.colour_outside;
    }
    return d;
  }
  const aam::PixelLayout layout = layout_of(GST_VIDEO_INFO_FORMAT(&in.info));
  const size_t offset = GST_VIDEO_INFO_PLANE_OFFSET(&in.info, 0);
  const size_t stride = GST_VIDEO_INFO_PLANE_STRIDE(&in.info, 0);
  const size_t width = GST_VIDEO_INFO_WIDTH(&in.info), height = GST_VIDEO_INFO_HEIGHT(&in.info);
  const size_t n = std::min(in.bytes.size(), out.size());
  for (size_t i = 0; i < n; ++i) {
    if (in.bytes[i] == out[i]) continue;
    if (i < offset) {
      ++d.padding;
      continue;
    }
    const size_t y = (i - offset) / stride, col = (i - offset) % stride;
    if (y >= height || col >= width * layout.channels) {
      ++d.padding;
      continue;
    }
    const int x = static_cast<int>(col / layout.channels), c = static_cast<int>(col % layout.channels);
    if (c != layout.r && c != layout.g && c != layout.b)
      ++d.other;
    else if (allowed.contains(cv::Point(x, static_cast<int>(y))))
      ++d.colour_inside;
    else
      ++d.colour_outside;
  }
  return d;
}

bool parse_frame_message(GstMessage* message, FrameMessage& out) {
  if (GST_MESSAGE_TYPE(message) != GST_MESSAGE_ELEMENT) return false;
  const GstStructure* s = gst_message_get_structure(message);
  if (!s || !gst_structure_has_name(s, "aamfaceswap")) return false;
  gboolean tracked = FALSE, detected = FALSE;
  bool ok = gst_structure_get_uint64(s, "timestamp", &out.timestamp) &&
            gst_structure_get_uint64(s, "stream-time", &out.stream_time) &&
            gst_structure_get_uint64(s, "running-time", &out.running_time) &&
            gst_structure_get_uint64(s, "duration", &out.duration) &&
            gst_structure_get_boolean(s, "tracked", &tracked) &&
            gst_structure_get_boolean(s, "detected", &detected) &&
            gst_structure_get_double(s, "quality", &out.quality) &&
            gst_structure_get_double(s, "alpha", &out.alpha) &&
            gst_structure_get_double(s, "pose-scale", &out.pose_scale) &&
            gst_structure_get_double(s, "pose-angle", &out.pose_angle) &&
            gst_structure_get_double(s, "pose-x", &out.pose_x) &&
            gst_structure_get_double(s, "pose-y", &out.pose_y) &&
            gst_structure_get_int(s, "width", &out.width) && gst_structure_get_int(s, "height", &out.height);
  EXPECT_TRUE(ok) << "a field is missing or of the wrong type in " << gst_structure_to_string(s);
  out.tracked = tracked;
  out.detected = detected;
  const GValue* faces = gst_structure_get_value(s, "faces");
  EXPECT_TRUE(faces && GST_VALUE_HOLDS_ARRAY(faces)) << "faces is not a GstValueArray";
  out.faces.clear();
  for (guint i = 0; faces && GST_VALUE_HOLDS_ARRAY(faces) && i < gst_value_array_get_size(faces); ++i) {
    const GValue* v = gst_value_array_get_value(faces, i);
    EXPECT_TRUE(GST_VALUE_HOLDS_STRUCTURE(v));
    if (!GST_VALUE_HOLDS_STRUCTURE(v)) continue;
    const GstStructure* f = gst_value_get_structure(v);
    EXPECT_TRUE(gst_structure_has_name(f, "face"));
    FaceMessage m;
    gboolean tracked = FALSE, started = FALSE, vouched = FALSE, swapped = FALSE, concealed = FALSE;
    const bool complete =
        gst_structure_get_int(f, "id", &m.id) && gst_structure_get_int(f, "target", &m.target) &&
        gst_structure_get_boolean(f, "tracked", &tracked) && gst_structure_get_boolean(f, "started", &started) &&
        gst_structure_get_boolean(f, "vouched", &vouched) && gst_structure_get_boolean(f, "swapped", &swapped) &&
        gst_structure_get_boolean(f, "concealed", &concealed) && gst_structure_get_double(f, "quality", &m.quality) &&
        gst_structure_get_int(f, "x", &m.region.x) && gst_structure_get_int(f, "y", &m.region.y) &&
        gst_structure_get_int(f, "width", &m.region.width) && gst_structure_get_int(f, "height", &m.region.height);
    EXPECT_TRUE(complete) << "a face field is missing in " << gst_structure_to_string(f);
    m.tracked = tracked, m.started = started, m.vouched = vouched, m.swapped = swapped, m.concealed = concealed;
    const GValue* lm = gst_structure_get_value(f, "landmarks");
    EXPECT_TRUE(lm && GST_VALUE_HOLDS_ARRAY(lm));
    if (lm && GST_VALUE_HOLDS_ARRAY(lm)) m.landmarks = gst_value_array_get_size(lm);
    out.faces.push_back(m);
  }
  const GValue* landmarks = gst_structure_get_value(s, "landmarks");
  EXPECT_TRUE(landmarks && GST_VALUE_HOLDS_ARRAY(landmarks)) << "landmarks is not a GstValueArray";
  if (landmarks && GST_VALUE_HOLDS_ARRAY(landmarks)) {
    out.landmarks.clear();
    for (guint i = 0; i < gst_value_array_get_size(landmarks); ++i) {
      const GValue* v = gst_value_array_get_value(landmarks, i);
      EXPECT_TRUE(G_VALUE_HOLDS_DOUBLE(v));
      out.landmarks.push_back(G_VALUE_HOLDS_DOUBLE(v) ? g_value_get_double(v) : NAN);
    }
  }
  return true;
}

bool parse_models_ready(GstMessage* message, ModelsReady& out) {
  if (GST_MESSAGE_TYPE(message) != GST_MESSAGE_ELEMENT) return false;
  const GstStructure* s = gst_message_get_structure(message);
  if (!s || !gst_structure_has_name(s, "aamfaceswap-models-ready")) return false;
  out = ModelsReady();
  const gchar* source = gst_structure_get_string(s, "source-model");
  EXPECT_NE(source, nullptr) << "no source-model in " << gst_structure_to_string(s);
  if (source) out.source_model = source;
  EXPECT_TRUE(gst_structure_has_field_typed(s, "target-scene", G_TYPE_STRING)) << gst_structure_to_string(s);
  if (const gchar* scene = gst_structure_get_string(s, "target-scene")) out.target_scene = scene;
  EXPECT_TRUE(gst_structure_get_int(s, "identity-frames", &out.identity_frames)) << gst_structure_to_string(s);
  EXPECT_TRUE(gst_structure_get_double(s, "quality-threshold", &out.quality_threshold)) << gst_structure_to_string(s);
  const GValue* targets = gst_structure_get_value(s, "target-models");
  EXPECT_TRUE(targets && GST_VALUE_HOLDS_ARRAY(targets)) << "target-models is not a GstValueArray";
  if (targets && GST_VALUE_HOLDS_ARRAY(targets)) {
    for (guint i = 0; i < gst_value_array_get_size(targets); ++i) {
      const GValue* v = gst_value_array_get_value(targets, i);
      EXPECT_TRUE(G_VALUE_HOLDS_STRING(v));
      out.target_models.push_back(G_VALUE_HOLDS_STRING(v) && g_value_get_string(v) ? g_value_get_string(v) : "");
    }
  }
  return true;
}

Problem problem_of(GstMessage* message) {
  Problem p;
  GError* error = nullptr;
  gchar* debug = nullptr;
  if (GST_MESSAGE_TYPE(message) == GST_MESSAGE_ERROR)
    gst_message_parse_error(message, &error, &debug);
  else if (GST_MESSAGE_TYPE(message) == GST_MESSAGE_WARNING)
    gst_message_parse_warning(message, &error, &debug);
  if (error) {
    p.text = error->message;
    p.domain = error->domain;
    p.code = error->code;
    g_error_free(error);
  }
  if (debug) p.debug = debug;
  g_free(debug);
  return p;
}

namespace {

void sort_message(GstMessage* m, BusMessages& all) {
  FrameMessage f;
  ModelsReady ready;
  if (parse_frame_message(m, f))
    all.frames.push_back(f);
  else if (parse_models_ready(m, ready))
    all.models_ready.push_back(ready);
  else if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_WARNING)
    all.warnings.push_back(problem_of(m));
  else if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_ERROR)
    all.errors.push_back(problem_of(m));
  else if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_EOS)
    all.eos = true;
  gst_message_unref(m);
}

}  // namespace

BusMessages pop_messages(GstBus* bus) {
  BusMessages all;
  while (GstMessage* m = gst_bus_pop(bus)) sort_message(m, all);
  return all;
}

BusMessages run_to_end(GstBus* bus, GstClockTime timeout) {
  BusMessages all;
  while (!all.eos && all.errors.empty()) {
    GstMessage* m = gst_bus_timed_pop(bus, timeout);
    if (!m) {
      ADD_FAILURE() << "no message for " << timeout / GST_SECOND << " s";
      break;
    }
    sort_message(m, all);
  }
  return all;
}

GstMessage* wait_message(GstBus* bus, GstMessageType types, GstClockTime timeout) {
  return gst_bus_timed_pop_filtered(bus, timeout, types);
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

Harness::Harness(const Properties& properties) {
  element = gst_element_factory_make("aamfaceswap", nullptr);
  if (!element) throw std::runtime_error("no aamfaceswap element: is GST_PLUGIN_PATH set to the plugin's folder?");
  gst_object_ref_sink(element);
  // Unless a test says otherwise, detection runs on the streaming thread, so
  // that a frame with a face is tracked the moment it is pushed.
  set("detection", "synchronous");
  for (const auto& [name, value] : properties) set(name, value);
  bus = gst_bus_new();
  gst_element_set_bus(element, bus);
  h = gst_harness_new_with_element(element, "sink", "src");  // starts it: loads the models
}

Harness::~Harness() {
  gst_harness_teardown(h);
  gst_element_set_bus(element, nullptr);
  gst_object_unref(bus);
  gst_object_unref(element);
}

void Harness::set_caps(const GstVideoInfo& info, int fps) {
  GstVideoInfo i = info;
  i.fps_n = fps;
  i.fps_d = 1;
  gst_harness_set_src_caps(h, gst_video_info_to_caps(&i));
}

void Harness::set(const std::string& property, const std::string& value) {
  gst_util_set_object_arg(G_OBJECT(element), property.c_str(), value.c_str());
}

GstBuffer* Harness::process(const TestFrame& frame) {
  const GstClockTime pts = frame_number * 40 * GST_MSECOND;
  ++frame_number;
  EXPECT_EQ(gst_harness_push(h, frame.buffer(pts)), GST_FLOW_OK);
  GstBuffer* out = gst_harness_pull(h);
  EXPECT_NE(out, nullptr) << "no output buffer";
  return out;
}

std::vector<guint8> Harness::process_bytes(const TestFrame& frame, FrameMessage* message) {
  GstBuffer* out = process(frame);
  if (!out) return {};
  std::vector<guint8> bytes = buffer_bytes(out);
  gst_buffer_unref(out);
  const std::vector<FrameMessage> frames = collect();
  EXPECT_EQ(frames.size(), 1u) << "one message per frame";
  if (message && !frames.empty()) *message = frames.back();
  return bytes;
}

std::vector<FrameMessage> Harness::collect() {
  BusMessages m = pop_messages(bus);
  warnings.insert(warnings.end(), m.warnings.begin(), m.warnings.end());
  errors.insert(errors.end(), m.errors.begin(), m.errors.end());
  std::vector<FrameMessage> frames;
  frames.swap(held_frames_);
  frames.insert(frames.end(), m.frames.begin(), m.frames.end());
  return frames;
}

bool Harness::wait_for_models_ready(GstClockTime timeout, ModelsReady* ready) {
  const GstClockTime deadline = gst_util_get_timestamp() + timeout;
  for (;;) {
    const GstClockTime now = gst_util_get_timestamp();
    GstMessage* m = gst_bus_timed_pop(bus, now < deadline ? deadline - now : 0);
    if (!m) return false;
    BusMessages one;
    sort_message(m, one);  // unrefs it
    held_frames_.insert(held_frames_.end(), one.frames.begin(), one.frames.end());
    warnings.insert(warnings.end(), one.warnings.begin(), one.warnings.end());
    errors.insert(errors.end(), one.errors.begin(), one.errors.end());
    if (!one.models_ready.empty()) {
      if (ready) *ready = one.models_ready.back();
      return true;
    }
    if (!one.warnings.empty() || !one.errors.empty()) return false;
  }
}

std::vector<std::string> Harness::take_warnings() {
  collect();
  std::vector<std::string> texts;
  for (const Problem& p : warnings) texts.push_back(p.text + " (" + p.debug + ")");
  warnings.clear();
  return texts;
}

namespace {

std::atomic<int> warnings{0}, criticals{0};

GLogWriterOutput count_and_write(GLogLevelFlags level, const GLogField* fields, gsize n_fields, gpointer) {
  if (level & G_LOG_LEVEL_CRITICAL) ++criticals;
  if (level & G_LOG_LEVEL_WARNING) ++warnings;
  return g_log_writer_default(level, fields, n_fields, nullptr);
}

}  // namespace

int glib_warnings() { return warnings; }
int glib_criticals() { return criticals; }
void install_log_counter() { g_log_set_writer_func(count_and_write, nullptr, nullptr); }

namespace {

using Clock = std::chrono::steady_clock;

struct TimingProbe {
  Clock::time_point in, first_in, last_out;
  bool started = false;
  std::atomic<bool> tracked{false};
  TimedRun* run = nullptr;
};

GstPadProbeReturn on_timed_sink(GstPad*, GstPadProbeInfo*, gpointer data) {
  TimingProbe* p = static_cast<TimingProbe*>(data);
  p->in = Clock::now();
  if (!p->started) p->first_in = p->in, p->started = true;
  p->tracked = false;
  return GST_PAD_PROBE_OK;
}

GstPadProbeReturn on_timed_src(GstPad*, GstPadProbeInfo*, gpointer data) {
  TimingProbe* p = static_cast<TimingProbe*>(data);
  p->last_out = Clock::now();
  const double ms = std::chrono::duration<double, std::milli>(p->last_out - p->in).count();
  p->run->cost_ms.push_back(ms);
  if (p->tracked) p->run->tracked_ms.push_back(ms);
  p->run->tracked += p->tracked;
  ++p->run->frames;
  return GST_PAD_PROBE_OK;
}

GstBusSyncReply on_timed_bus(GstBus*, GstMessage* message, gpointer data) {
  if (GST_MESSAGE_TYPE(message) != GST_MESSAGE_ELEMENT) return GST_BUS_PASS;
  const GstStructure* s = gst_message_get_structure(message);
  if (!s || !gst_structure_has_name(s, "aamfaceswap")) return GST_BUS_PASS;
  gboolean tracked = FALSE;
  gst_structure_get_boolean(s, "tracked", &tracked);
  static_cast<TimingProbe*>(data)->tracked = tracked;
  return GST_BUS_DROP;
}

double process_cpu_seconds() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

}  // namespace

TimedRun run_timed(const std::string& description) {
  TimedRun run;
  GError* error = nullptr;
  GstElement* pipeline = gst_parse_launch(description.c_str(), &error);
  if (!pipeline || error) {
    std::printf("  cannot build %s: %s\n", description.c_str(), error ? error->message : "?");
    if (error) g_error_free(error);
    if (pipeline) gst_object_unref(pipeline);
    return run;
  }
  GstElement* el = gst_bin_get_by_name(GST_BIN(pipeline), "el");
  if (!el) {
    std::printf("  no element named el in %s\n", description.c_str());
    gst_object_unref(pipeline);
    return run;
  }
  TimingProbe probe;
  probe.run = &run;
  GstPad* sink = gst_element_get_static_pad(el, "sink");
  GstPad* src = gst_element_get_static_pad(el, "src");
  gst_pad_add_probe(sink, GST_PAD_PROBE_TYPE_BUFFER, on_timed_sink, &probe, nullptr);
  gst_pad_add_probe(src, GST_PAD_PROBE_TYPE_BUFFER, on_timed_src, &probe, nullptr);
  GstBus* bus = gst_element_get_bus(pipeline);
  gst_bus_set_sync_handler(bus, on_timed_bus, &probe, nullptr);
  const double cpu0 = process_cpu_seconds();
  const auto t0 = Clock::now();
  gst_element_set_state(pipeline, GST_STATE_PLAYING);
  GstMessage* end = gst_bus_timed_pop_filtered(bus, 600 * GST_SECOND,
                                               static_cast<GstMessageType>(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  run.ok = end && GST_MESSAGE_TYPE(end) == GST_MESSAGE_EOS;
  if (!end) std::printf("  no end of stream within 600 s: %s\n", description.c_str());
  if (end && !run.ok) {
    GError* e = nullptr;
    gst_message_parse_error(end, &e, nullptr);
    std::printf("  error: %s\n", e->message);
    g_error_free(e);
  }
  if (end) gst_message_unref(end);
  gst_element_set_state(pipeline, GST_STATE_NULL);
  const double frames = std::max(1, run.frames);
  run.wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count() / frames;
  run.cpu_ms = 1000.0 * (process_cpu_seconds() - cpu0) / frames;
  if (probe.started) run.seconds = std::chrono::duration<double>(probe.last_out - probe.first_in).count();
  gst_bus_set_sync_handler(bus, nullptr, nullptr, nullptr);
  gst_object_unref(bus);
  gst_object_unref(sink);
  gst_object_unref(src);
  gst_object_unref(el);
  gst_object_unref(pipeline);
  return run;
}

}  // namespace gsttest
