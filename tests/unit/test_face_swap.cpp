// The whole per-frame job with the shipped models, on frames with a face
// rendered from a model and on frames without one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <opencv2/imgproc.hpp>

#include "aam/face_swap.h"
#include "aam/model_io.h"
#include "test_support.h"

using namespace aam;
using testing_support::shipped_model;

namespace {

// A frame with `model`'s mean face at the given place, on a textured background.
cv::Mat face_frame(const Model& model, cv::Size size, double scale, cv::Point2d centre, unsigned seed = 3) {
  cv::Mat frame = testing_support::synthetic_texture_image(size.width, size.height, seed);
  FitState s;
  s.pose.scale = scale;
  s.pose.translation << centre.x, centre.y;
  s.params = Eigen::VectorXd::Zero(model.shape.modes());
  render_texture(*model.texture_frame, model.texture.mean.data(), shape_in_image(model, s), frame, PixelLayout::bgr());
  return frame;
}

cv::Rect changed_region(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  cv::Mat any;
  cv::transform(diff, any, cv::Matx<float, 1, 3>(1, 1, 1));
  std::vector<cv::Point> nz;
  cv::findNonZero(any > 0, nz);
  return nz.empty() ? cv::Rect() : cv::boundingRect(nz);
}

// Detection on the caller's thread: the same result every run.
SwapOptions synchronous() {
  SwapOptions o;
  o.background_detection = false;
  return o;
}

int count(const std::vector<FaceReport>& faces, FaceOutcome outcome) {
  return static_cast<int>(std::count_if(faces.begin(), faces.end(), [&](const FaceReport& f) { return f.outcome == outcome; }));
}

bool any_tracked(const std::vector<FaceReport>& faces) {
  return std::any_of(faces.begin(), faces.end(), [](const FaceReport& f) { return f.tracked; });
}

}  // namespace

TEST(FaceSwap, ReplacesTheTrackedFaceAndNothingElse) {
  const auto source = shipped_model("generic-ibug68.aam"), target = shipped_model("franck-ibug68.aam");
  FaceSwapper swapper(source, target, synchronous());
  const cv::Mat input = face_frame(*source, {640, 480}, 90, {330, 250});
  cv::Mat frame = input.clone();
  const std::vector<FaceReport>& faces = swapper.process(frame, PixelLayout::bgr());
  ASSERT_EQ(faces.size(), 1u);
  const FaceReport& r = faces[0];
  ASSERT_TRUE(r.tracked);
  EXPECT_EQ(r.outcome, FaceOutcome::Swapped);
  EXPECT_EQ(r.id, 1);
  EXPECT_TRUE(r.started);
  const cv::Rect changed = changed_region(input, frame);
  ASSERT_GT(changed.area(), 0) << "the face was not replaced";
  const double x0 = r.landmarks.col(0).minCoeff(), x1 = r.landmarks.col(0).maxCoeff();
  const double y0 = r.landmarks.col(1).minCoeff(), y1 = r.landmarks.col(1).maxCoeff();
  const double pad = 0.15 * (x1 - x0);
  EXPECT_GE(changed.x, x0 - pad);
  EXPECT_LE(changed.x + changed.width, x1 + pad);
  EXPECT_GE(changed.y, y0 - pad);
  EXPECT_LE(changed.y + changed.height, y1 + pad);
  EXPECT_GT(changed.area(), 0.3 * (x1 - x0) * (y1 - y0));
  const auto& t = swapper.timings();
  EXPECT_GT(t.transfer_ms + t.composite.render_ms, 0.0);
}

TEST(FaceSwap, FramesWithoutAFaceAreLeftBitIdentical) {
  SwapOptions o = synchronous();
  o.conceal = ConcealMode::Blur;
  FaceSwapper swapper(shipped_model("generic-ibug68.aam"), shipped_model("franck-ibug68.aam"), o);
  for (unsigned seed : {1u, 2u, 3u}) {
    const cv::Mat input = testing_support::synthetic_texture_image(320, 240, seed);
    cv::Mat frame = input.clone();
    EXPECT_TRUE(swapper.process(frame, PixelLayout::bgr()).empty());
    EXPECT_EQ(cv::norm(input, frame, cv::NORM_INF), 0.0);
  }
}

TEST(FaceSwap, ExpressionTransferPaintsTheSceneWithTheTargetFace) {
  const auto source = shipped_model("generic-ibug68.aam"), target = shipped_model("franck-ibug68.aam");
  SwapOptions o = synchronous();
  o.mode = SwapMode::ExpressionTransfer;
  FaceSwapper swapper(source, target, o);
  // The scene: the target's own face, in a picture of another size.
  const cv::Mat scene = face_frame(*target, {500, 400}, 100, {250, 200}, 7);
  swapper.set_scene(scene);
  const cv::Mat input = face_frame(*source, {640, 480}, 90, {300, 250});
  cv::Mat frame = input.clone();
  ASSERT_TRUE(any_tracked(swapper.process(frame, PixelLayout::bgr())));
  // The output is the scene (scaled to cover 640 × 480), not the input.
  cv::Mat scaled;
  cv::resize(scene, scaled, cv::Size(640, 512));
  const cv::Mat expected = scaled(cv::Rect(0, 16, 640, 480));
  const cv::Rect corner(0, 0, 80, 80);
  EXPECT_LT(cv::norm(frame(corner), expected(corner), cv::NORM_L1) / corner.area(), 10.0);
  EXPECT_GT(cv::norm(frame(corner), input(corner), cv::NORM_L1) / corner.area(), 10.0);
  // A frame without a face shows the scene as it is.
  cv::Mat empty = testing_support::synthetic_texture_image(640, 480, 11);
  swapper.reset();
  EXPECT_FALSE(any_tracked(swapper.process(empty, PixelLayout::bgr())));
  EXPECT_LT(cv::norm(empty(corner), expected(corner), cv::NORM_L1) / corner.area(), 10.0);
  // A scene without a face is refused.
  EXPECT_THROW(swapper.set_scene(testing_support::synthetic_texture_image(300, 300, 5)), std::runtime_error);
}

TEST(FaceSwap, TrackModeDrawsOnlyTheLandmarks) {
  const auto source = shipped_model("generic-ibug68.aam");
  SwapOptions o = synchronous();
  o.mode = SwapMode::Track;
  FaceSwapper swapper(source, shipped_model("franck-ibug68.aam"), o);
  const cv::Mat input = face_frame(*source, {640, 480}, 90, {320, 240});
  cv::Mat frame = input.clone();
  const std::vector<FaceReport>& faces = swapper.process(frame, PixelLayout::bgr());
  ASSERT_EQ(faces.size(), 1u);
  ASSERT_TRUE(faces[0].tracked);
  EXPECT_EQ(faces[0].outcome, FaceOutcome::Drawn);
  cv::Mat diff;
  cv::absdiff(input, frame, diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  const int changed = cv::countNonZero(diff);
  EXPECT_GT(changed, 68);
  EXPECT_LT(changed, 68 * 30) << "only small dots at the landmarks";
}

TEST(FaceSwap, AlphaWeightsAndModeAreCheckedWhenSet) {
  FaceSwapper swapper(shipped_model("generic-ibug68.aam"), shipped_model("franck-ibug68.aam"), SwapOptions{});
  EXPECT_THROW(swapper.set_alpha(1.2), std::invalid_argument);
  EXPECT_THROW(swapper.set_weights(std::vector<double>(10, 1.0)), std::invalid_argument);
  EXPECT_THROW(swapper.set_mode(SwapMode::ExpressionTransfer), std::invalid_argument) << "no scene yet";
  SwapOptions bad;
  bad.alpha = -1;
  EXPECT_THROW(FaceSwapper(shipped_model("generic-ibug68.aam"), shipped_model("franck-ibug68.aam"), bad), std::invalid_argument);
}

TEST(FaceSwap, ShippedModelsShareOneFrame) {
  std::string why;
  EXPECT_TRUE(compatible(*shipped_model("generic-ibug68.aam"), *shipped_model("franck-ibug68.aam"), &why)) << why;
  EXPECT_TRUE(compatible(*shipped_model("generic-ibug68.aam"), *shipped_model("cap12-ibug68.aam"), &why)) << why;
  for (const char* name : {"generic-ibug68.aam", "franck-ibug68.aam", "cap12-ibug68.aam"}) {
    EXPECT_TRUE(shipped_model(name)->fitting.has_value()) << name;
    EXPECT_EQ(shipped_model(name)->scheme->name, "ibug68");
  }
}
