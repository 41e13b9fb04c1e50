// Face detection on the shared data: the CNN finds the annotated HELEN faces,
// turned ones too, and nothing else in single-person pictures; a model
// calibrated for it starts fits from its boxes. The cascade is checked as
// the fallback. bench_detection prints the full comparison.
#include <gtest/gtest.h>

#include <map>
#include <opencv2/imgcodecs.hpp>

#include "aam/detector.h"
#include "data_sets.h"
#include "test_support.h"

using namespace aam;
using namespace testing_support;

namespace {

std::string g_data;

const std::vector<TrainingImage>& helen() {
  static const auto images = load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme_by_name("ibug68"));
  return images;
}

struct HelenRecall {
  int found = 0, turned = 0, turned_found = 0;  // turned: |yaw| 30-45 degrees
};

HelenRecall helen_recall(FaceDetector& detector) {
  HelenRecall r;
  for (const auto& im : helen()) {
    const cv::Mat img = cv::imread(im.image_path, cv::IMREAD_COLOR);
    const bool found = box_of_face(detector.detect(img, PixelLayout::bgr()), im.shape) != nullptr;
    const double yaw = std::abs(head_yaw_degrees(im.shape, img.size()));
    r.found += found;
    if (yaw >= 30 && yaw < 45) ++r.turned, r.turned_found += found;
  }
  return r;
}

}  // namespace

TEST(Detection, TheCnnFindsTheHelenFacesTurnedOnesToo) {
  std::string why;
  if (detector_network_path(&why).empty()) GTEST_SKIP() << why;
  const auto cnn = make_detector(kCnnDetector);
  const HelenRecall r = helen_recall(*cnn);
  std::printf("[ figure ] %s: HELEN %d of %zu, turned 30-45 degrees %d of %d\n", kCnnDetector, r.found, helen().size(),
              r.turned_found, r.turned);
  ASSERT_EQ(helen().size(), 250u);
  EXPECT_GE(r.found, 0.95 * 250);
  EXPECT_GT(r.turned, 20);
  EXPECT_GE(r.turned_found, 0.9 * r.turned);
}

TEST(Detection, TheCnnSeesOnlyTheOneFaceInSinglePersonFrames) {
  std::string why;
  if (detector_network_path(&why).empty()) GTEST_SKIP() << why;
  const auto cnn = make_detector(kCnnDetector);
  const auto frames = load_annotated(g_data + "/fgnet_talking_face/images", g_data + "/fgnet_talking_face/points_ibug68_dlib",
                                     scheme_by_name("ibug68"));
  int checked = 0, extra = 0, missed = 0;
  for (size_t i = 0; i < frames.size(); i += 20, ++checked) {
    const cv::Mat img = cv::imread(frames[i].image_path, cv::IMREAD_COLOR);
    const auto boxes = cnn->detect(img, PixelLayout::bgr());
    const bool on_face = box_of_face(boxes, frames[i].shape) != nullptr;
    missed += !on_face;
    extra += static_cast<int>(boxes.size()) - on_face;
  }
  EXPECT_EQ(missed, 0) << "of " << checked << " Talking Face frames";
  EXPECT_EQ(extra, 0) << "boxes off the face in " << checked << " Talking Face frames";
}

TEST(Detection, TheHaarCascadeFindsMostHelenFaces) {
  const auto haar = make_detector(kHaarCascade);
  const HelenRecall r = helen_recall(*haar);
  std::printf("[ figure ] %s: HELEN %d of %zu, turned 30-45 degrees %d of %d\n", kHaarCascade, r.found, helen().size(),
              r.turned_found, r.turned);
  EXPECT_GE(r.found, 0.88 * 250);
}

// A model calibrated for the CNN (HELEN 0-199) fits the unseen HELEN faces
// from the CNN's boxes as well as from the cascade's, and from more of them.
TEST(Detection, AModelCalibratedForTheCnnFitsFromItsBoxes) {
  std::string why;
  if (detector_network_path(&why).empty()) GTEST_SKIP() << why;
  FitterTrainingOptions fo;
  fo.detectors = {kHaarCascade, kCnnDetector};
  const std::vector<TrainingImage> train(helen().begin(), helen().begin() + 200);
  const auto model = std::make_shared<const Model>(train_tracking_model(scheme_by_name("ibug68"), train, fo, 0, true));
  ASSERT_EQ(model->fitting->calibrations.size(), 2u);
  for (const auto& c : model->fitting->calibrations)
    std::printf("[ figure ] calibration of %s: found %d of %d training faces; scale sd %.3f, offset sd %.3f, "
                "rotation sd %.3f\n",
                c.detector.c_str(), c.calibration_images, c.training_images, c.scale_sd, c.offset_sd, c.rotation_sd);
  EXPECT_GE(model->fitting->calibration_for(kCnnDetector)->calibration_images, 195);
  // Errors per test image (-1: the detector missed it), to compare on the
  // faces both find.
  std::map<std::string, std::vector<double>> error_of;
  const std::vector<TrainingImage> test(helen().begin() + 200, helen().end());
  for (const char* name : {kCnnDetector, kHaarCascade}) {
    TrackerOptions o;
    o.detector = name;
    Tracker tracker(model, o);
    const StillsResult stills = fit_stills(tracker, test);
    error_of[name] = stills.per_image;
    const std::vector<double>& errors = stills.errors;
    const int misses = stills.misses;
    const long failures = std::count_if(errors.begin(), errors.end(), [](double e) { return e > 0.1; });
    std::printf("[ figure ] HELEN 200-249 from %s boxes: misses %d, mean error %.4f, median %.4f, failures (> 0.1) %ld\n",
                name, misses, mean_of(errors), aam::percentile(errors, 50), failures);
    if (std::string(name) == kCnnDetector) {
      EXPECT_LE(misses, 1);
      EXPECT_LT(mean_of(errors), 0.09);
    }
  }
  std::vector<double> cnn_common, haar_common;
  for (size_t k = 0; k < error_of[kCnnDetector].size(); ++k)
    if (error_of[kCnnDetector][k] >= 0 && error_of[kHaarCascade][k] >= 0)
      cnn_common.push_back(error_of[kCnnDetector][k]), haar_common.push_back(error_of[kHaarCascade][k]);
  std::printf("[ figure ] on the %zu faces both find: mean error from %s boxes %.4f, from %s boxes %.4f\n",
              cnn_common.size(), kCnnDetector, mean_of(cnn_common), kHaarCascade, mean_of(haar_common));
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  g_data = require_shared_data({"fgnet_talking_face", "ibug_300w_helen_testset"});
  return RUN_ALL_TESTS();
}
