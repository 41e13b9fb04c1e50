// Tracking on the shared data: a person-specific model on the Talking Face
// sequence, a generic model on unseen HELEN stills and on the webcam video,
// and a face that leaves the picture and comes back.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "aam/landmark_io.h"
#include "data_sets.h"
#include "test_support.h"

using namespace aam;
using namespace testing_support;

namespace {

std::string g_data;

std::vector<TrainingImage> slice(const std::vector<TrainingImage>& v, size_t a, size_t b) {
  return std::vector<TrainingImage>(v.begin() + a, v.begin() + std::min(b, v.size()));
}

const std::vector<TrainingImage>& talking_face() {
  static const auto frames = load_annotated(g_data + "/fgnet_talking_face/images", g_data + "/fgnet_talking_face/points",
                                            scheme_by_name("fgnet68"));
  return frames;
}

// The person-specific model of the Talking Face protocol: frames 0-449.
std::shared_ptr<const Model> franck_model() {
  static const auto model = [] {
    FitterTrainingOptions fo;
    fo.outline_margin = 0;
    fo.shape_limit = 20;
    return std::make_shared<const Model>(
        train_tracking_model(scheme_by_name("fgnet68"), slice(talking_face(), 0, 450), fo));
  }();
  return model;
}

void print_errors(const std::string& what, const std::vector<double>& e, int lost) {
  std::printf("[ figure ] %s: mean %.4f, median %.4f, p90 %.4f, max %.4f over %zu frames, %d without a face\n",
              what.c_str(), mean_of(e), aam::percentile(e, 50), aam::percentile(e, 90), aam::percentile(e, 100), e.size(),
              lost);
}

}  // namespace

TEST(DataTracking, PersonSpecificModelTracksTheRestOfTheTalkingFace) {
  ASSERT_EQ(talking_face().size(), 600u);
  Tracker tracker(franck_model());
  const SequenceResult r = track_sequence(tracker, slice(talking_face(), 450, 600));
  print_errors("Talking Face 450-599, fgnet68 person-specific", r.errors, r.lost);
  EXPECT_EQ(r.lost, 0);
  EXPECT_LT(mean_of(r.errors), 0.012);
  EXPECT_LT(aam::percentile(r.errors, 100), 0.04);
}

TEST(DataTracking, FaceThatLeavesAndComesBackIsFoundAgain) {
  Tracker tracker(franck_model());
  // 30 frames of the face, 10 frames of a still life without it, 30 more frames.
  const auto before = slice(talking_face(), 450, 480), after = slice(talking_face(), 500, 530);
  const cv::Mat empty_frame = testing_support::synthetic_texture_image(720, 576, 9);
  SequenceResult r1 = track_sequence(tracker, before);
  EXPECT_EQ(r1.lost, 0);
  for (int k = 0; k < 10; ++k) {
    const TrackResult& t = tracker.track(empty_frame, PixelLayout::bgr());
    EXPECT_FALSE(t.tracked) << "empty frame " << k << " quality " << t.quality;
    EXPECT_EQ(t.landmarks.rows(), 0);
  }
  SequenceResult r2 = track_sequence(tracker, after);
  EXPECT_LE(r2.lost, 1) << "found again within a frame";
  EXPECT_LT(mean_of(r2.errors), 0.02);
}

TEST(DataTracking, GenericModelFitsUnseenHelenStills) {
  const auto helen = load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme_by_name("ibug68"));
  ASSERT_EQ(helen.size(), 250u);
  const auto model = std::make_shared<const Model>(
      train_tracking_model(scheme_by_name("ibug68"), slice(helen, 0, 200), FitterTrainingOptions{}, 0, true));
  Tracker tracker(model);
  const StillsResult r = fit_stills(tracker, slice(helen, 200, 250));
  print_errors("HELEN stills 200-249, generic ibug68 (trained on 0-199)", r.errors, r.misses);
  std::printf("[ figure ] HELEN stills: detector misses %d of 50, failures (> 0.1) %ld\n", r.misses,
              std::count_if(r.errors.begin(), r.errors.end(), [](double e) { return e > 0.1; }));
  EXPECT_LE(r.misses, 8);
  EXPECT_LT(mean_of(r.errors), 0.09);
}

TEST(DataTracking, GenericModelFollowsTheWebcamVideo) {
  const auto helen = load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme_by_name("ibug68"));
  const auto model = std::make_shared<const Model>(
      train_tracking_model(scheme_by_name("ibug68"), helen, FitterTrainingOptions{}, 0, true));
  const auto webcam = load_annotated(g_data + "/webcam_cap12/frames", g_data + "/webcam_cap12/points_ibug68_dlib",
                                     scheme_by_name("ibug68"));
  ASSERT_EQ(webcam.size(), 1337u);
  Tracker tracker(model);
  const SequenceResult r = track_sequence(tracker, webcam);
  print_errors("webcam_cap12 against its dlib landmarks, generic ibug68", r.errors, r.lost);
  EXPECT_LT(r.lost, 0.05 * 1337) << "tracked most frames";
  EXPECT_LT(aam::percentile(r.errors, 50), 0.08);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  g_data = require_shared_data({"fgnet_talking_face", "ibug_300w_helen_testset", "webcam_cap12"});
  return RUN_ALL_TESTS();
}
