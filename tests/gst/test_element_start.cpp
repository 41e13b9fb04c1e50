// aamfaceswap refuses to start with models, scenes or settings it cannot use,
// with an error of the RESOURCE domain whose message names the file and the
// reason; and starts again once they are fixed.
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>

#include "aam/model_builder.h"
#include "aam/model_io.h"
#include "aam/scheme.h"
#include "gst_test_support.h"
#include "test_support.h"

using namespace gsttest;
using testing_support::TempDir;

namespace {

struct StartResult {
  GstStateChangeReturn ret;
  std::vector<Problem> errors, warnings;
};

// Takes a fresh element with these properties to PAUSED (which loads the
// models) and back to NULL.
StartResult start(const Properties& properties) {
  GstElement* e = gst_element_factory_make("aamfaceswap", nullptr);
  EXPECT_NE(e, nullptr);
  gst_object_ref_sink(e);
  GstBus* bus = gst_bus_new();
  gst_element_set_bus(e, bus);
  for (const auto& [name, value] : properties) gst_util_set_object_arg(G_OBJECT(e), name.c_str(), value.c_str());
  StartResult r;
  r.ret = gst_element_set_state(e, GST_STATE_PAUSED);
  EXPECT_EQ(gst_element_set_state(e, GST_STATE_NULL), GST_STATE_CHANGE_SUCCESS);
  BusMessages m = pop_messages(bus);
  r.errors = m.errors;
  r.warnings = m.warnings;
  gst_element_set_bus(e, nullptr);
  gst_object_unref(bus);
  gst_object_unref(e);
  return r;
}

// The start fails with one error of `code` whose message holds every one of `says`.
void expect_refused(const Properties& properties, GstResourceError code, const std::vector<std::string>& says) {
  const StartResult r = start(properties);
  EXPECT_EQ(r.ret, GST_STATE_CHANGE_FAILURE);
  ASSERT_EQ(r.errors.size(), 1u);
  const Problem& p = r.errors[0];
  EXPECT_EQ(p.domain, GST_RESOURCE_ERROR) << p.text;
  EXPECT_EQ(p.code, code) << p.text;
  for (const std::string& s : says) EXPECT_TRUE(contains(p.text, s)) << "'" << p.text << "' does not say '" << s << "'";
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

// A model trained on synthetic faces in a reference frame of its own: it
// cannot exchange expressions with the shipped models, and it has no fitting
// data, so it cannot track either.
const std::string& foreign_model_path() {
  static TempDir dir;
  static const std::string path = [] {
    const auto faces = testing_support::write_synthetic_dataset(dir.path() / "faces", 12, 5);
    aam::TrainingOptions o;
    o.texture_width = 40;
    o.shape_modes = aam::ModeSelection::count(3);
    o.texture_modes = aam::ModeSelection::count(3);
    const aam::Model m = aam::build_model(aam::scheme_by_name("ibug68"), faces, o);
    EXPECT_FALSE(aam::compatible(m, *generic_model()));
    const std::string p = dir.file("foreign-ibug68.aam");
    aam::save_model(m, p);
    return p;
  }();
  return path;
}

}  // namespace

TEST_F(ElementTest, StartsWithTheShippedModels) {
  const StartResult r = start({});
  EXPECT_EQ(r.ret, GST_STATE_CHANGE_SUCCESS);
  EXPECT_TRUE(r.errors.empty());
  EXPECT_TRUE(r.warnings.empty());
}

TEST_F(ElementTest, MissingModelFiles) {
  expect_refused({{"source-model", "/nonexistent.aam"}}, GST_RESOURCE_ERROR_NOT_FOUND,
                 {"source-model", "/nonexistent.aam", "no such file"});
  expect_refused({{"target-model", "/nowhere/target.aam"}}, GST_RESOURCE_ERROR_NOT_FOUND,
                 {"target-model", "/nowhere/target.aam"});
}

TEST_F(ElementTest, ModelFilesThatCannotBeRead) {
  TempDir dir;
  const std::string garbage = dir.file("garbage.aam"), text = dir.file("notes.aam"), image = dir.file("face.png"),
                    truncated = dir.file("truncated.aam");
  std::string noise(5000, '\0');
  for (size_t i = 0; i < noise.size(); ++i) noise[i] = static_cast<char>((i * 2654435761u) >> 13);
  write_file(garbage, noise);
  write_file(text, "hello\n");
  ASSERT_TRUE(cv::imwrite(image, bgr_frame(64, 48, 0, {1, 2, 3}, *generic_model())));
  {
    std::ifstream in(model_path("generic-ibug68.aam"), std::ios::binary);
    std::string head(100000, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    write_file(truncated, head);
  }
  const GstResourceError unreadable = GST_RESOURCE_ERROR_OPEN_READ;
  expect_refused({{"source-model", garbage}}, unreadable, {"source-model", garbage, "not an aamfaceswap model"});
  expect_refused({{"target-model", text}}, unreadable, {"target-model", text, "too short"});
  expect_refused({{"source-model", image}}, unreadable, {image, "not an aamfaceswap model"});
  expect_refused({{"target-model", truncated}}, unreadable, {truncated, "truncated"});
  expect_refused({{"source-model", dir.path().string()}}, unreadable, {dir.path().string(), "folder"});
}

TEST_F(ElementTest, ModelsThatCannotBeUsed) {
  const std::string foreign = foreign_model_path();
  expect_refused({{"target-model", foreign}}, GST_RESOURCE_ERROR_SETTINGS,
                 {foreign, model_path("generic-ibug68.aam"), "cannot be used together"});
  expect_refused({{"source-model", foreign}}, GST_RESOURCE_ERROR_SETTINGS, {"source-model", foreign, "fitting data"});
}

TEST_F(ElementTest, WeightsThatDoNotFitTheModels) {
  // 58 values fit the imm58 scheme, so they are taken before the models are
  // loaded, but not by ibug68 models.
  std::string weights = "<";
  for (int i = 0; i < 58; ++i) weights += std::string(i ? ", " : "") + "1.0";
  weights += ">";
  expect_refused({{"landmark-weights", weights}}, GST_RESOURCE_ERROR_SETTINGS, {"58 values", "68"});
}

TEST_F(ElementTest, ExpressionTransferNeedsAUsableScene) {
  TempDir dir;
  const std::string no_face = dir.file("wall.png"), not_image = dir.file("scene.png"), good = dir.file("franck.png");
  ASSERT_TRUE(cv::imwrite(no_face, bgr_frame(640, 480, 0, {200, 180, 160}, *generic_model())));
  write_file(not_image, "not an image");
  ASSERT_TRUE(cv::imwrite(good, bgr_frame(640, 480, 90, {60, 90, 200}, *franck_model())));
  const Properties et{{"mode", "expression-transfer"}};
  auto with = [&](const std::string& scene) {
    Properties p = et;
    p.push_back({"target-scene", scene});
    return p;
  };
  expect_refused(et, GST_RESOURCE_ERROR_SETTINGS, {"expression-transfer", "target-scene"});
  expect_refused(with("/nonexistent/scene.jpg"), GST_RESOURCE_ERROR_NOT_FOUND,
                 {"target-scene", "/nonexistent/scene.jpg"});
  expect_refused(with(not_image), GST_RESOURCE_ERROR_OPEN_READ, {"target-scene", not_image});
  expect_refused(with(no_face), GST_RESOURCE_ERROR_SETTINGS, {"target-scene", no_face, "no face"});

  const StartResult ok = start(with(good));
  EXPECT_EQ(ok.ret, GST_STATE_CHANGE_SUCCESS);
  EXPECT_TRUE(ok.errors.empty());

  // Outside expression-transfer a bad scene only warns.
  const StartResult warned = start({{"target-scene", no_face}});
  EXPECT_EQ(warned.ret, GST_STATE_CHANGE_SUCCESS);
  ASSERT_EQ(warned.warnings.size(), 1u);
  EXPECT_TRUE(contains(warned.warnings[0].text, no_face));
}

// A failed start leaves nothing behind: the same element starts once its
// properties are fixed.
TEST_F(ElementTest, StartsAfterAFailureOnceFixed) {
  GstElement* e = gst_element_factory_make("aamfaceswap", nullptr);
  gst_object_ref_sink(e);
  GstBus* bus = gst_bus_new();
  gst_element_set_bus(e, bus);
  g_object_set(e, "source-model", "/nonexistent.aam", nullptr);
  EXPECT_EQ(gst_element_set_state(e, GST_STATE_PAUSED), GST_STATE_CHANGE_FAILURE);
  EXPECT_EQ(pop_messages(bus).errors.size(), 1u);
  gst_element_set_state(e, GST_STATE_NULL);
  g_object_set(e, "source-model", nullptr, nullptr);
  EXPECT_EQ(gst_element_set_state(e, GST_STATE_PLAYING), GST_STATE_CHANGE_SUCCESS);
  EXPECT_TRUE(pop_messages(bus).errors.empty());
  EXPECT_EQ(gst_element_set_state(e, GST_STATE_NULL), GST_STATE_CHANGE_SUCCESS);
  gst_element_set_bus(e, nullptr);
  gst_object_unref(bus);
  gst_object_unref(e);
}

// Every error and warning says, in its debug string, the function that met
// the failure (issue 11): the start, the build worker of a change made while
// playing, the setter that refused a value; never a helper they share.
TEST_F(ElementTest, ProblemsNameTheFunctionThatMetThem) {
  const StartResult failed = start({{"source-model", "/nonexistent.aam"}});
  ASSERT_EQ(failed.errors.size(), 1u);
  EXPECT_TRUE(contains(failed.errors[0].debug, "gstaamfaceswap.cpp")) << failed.errors[0].debug;
  EXPECT_TRUE(contains(failed.errors[0].debug, "gst_aam_face_swap_start ()")) << failed.errors[0].debug;

  const StartResult refused = start({{"landmark-weights", "<1.0, 1.0, 1.0>"}});
  ASSERT_FALSE(refused.warnings.empty());
  EXPECT_TRUE(contains(refused.warnings[0].debug, "set_landmark_weights ()")) << refused.warnings[0].debug;

  Harness h;
  const TestFrame frame = make_frame(GST_VIDEO_FORMAT_BGRx, 160, 120, 0);
  h.set_caps(frame.info);
  gst_buffer_unref(h.process(frame));
  h.set("source-model", "/nonexistent.aam");
  GstMessage* warning = wait_message(h.bus, GST_MESSAGE_WARNING, 20 * GST_SECOND);
  ASSERT_NE(warning, nullptr) << "no warning for a model that cannot be loaded while playing";
  const Problem p = problem_of(warning);
  gst_message_unref(warning);
  EXPECT_TRUE(contains(p.text, "/nonexistent.aam")) << p.text;
  EXPECT_TRUE(contains(p.debug, "build_worker ()")) << p.debug;
  EXPECT_TRUE(contains(p.debug, "keeping the models and settings in use")) << p.debug;
}
