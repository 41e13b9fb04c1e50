// Enrolment: the frame summary and selection (near-duplicates dropped,
// distinct expressions kept), the hold-back, the person training options, and
// training from pictures in memory.
#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "aam/enrolment.h"
#include "aam/fitter.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

// A "fit" of the generic model: shape parameters given in standard
// deviations, at a pose. `from_landmarks`: the state is recovered from the
// landmarks in the image (as labels from elsewhere would be), otherwise it is
// the state itself, as the tracker's fit holds it.
TrackResult synthetic_fit(const Model& m, const Eigen::VectorXd& sds, const Similarity2& pose, int texture_modes,
                          bool from_landmarks = false) {
  FitState truth;
  truth.pose = pose;
  truth.params = sds.cwiseProduct(m.shape.variances.cwiseSqrt());
  TrackResult r;
  r.tracked = true;
  r.landmarks = shape_in_image(m, truth);
  r.state = from_landmarks ? state_of_shape(m, r.landmarks) : truth;
  r.texture_params = Eigen::VectorXd::Zero(texture_modes);
  return r;
}

struct Clip {
  std::vector<Eigen::VectorXd> summaries;
  std::vector<int> expression;  // which expression each frame shows
};

// `counts[e]` frames of expression e: expression 0 is neutral (the mean
// shape), expression e > 0 is 2.5 sd along shape mode e − 1. Each frame adds
// fitting noise of 0.05 sd on every mode and its own position, size and
// in-plane turn.
Clip synthetic_clip(const Model& m, const std::vector<int>& counts, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> noise(0, 0.05);
  std::uniform_real_distribution<double> u(-1, 1);
  Clip clip;
  const int ks = m.shape.modes();
  for (size_t e = 0; e < counts.size(); ++e) {
    for (int i = 0; i < counts[e]; ++i) {
      Eigen::VectorXd sds(ks);
      for (int k = 0; k < ks; ++k) sds[k] = noise(gen);
      if (e > 0) sds[e - 1] += 2.5;
      const Similarity2 pose =
          testing_support::similarity(120 * (1 + 0.2 * u(gen)), 0.15 * u(gen), 320 + 40 * u(gen), 240 + 30 * u(gen));
      TrackResult r = synthetic_fit(m, sds, pose, m.texture.modes());
      for (int k = 0; k < r.texture_params.size(); ++k)
        r.texture_params[k] = noise(gen) * std::sqrt(m.texture.variances[k]);
      clip.summaries.push_back(frame_summary(m, r));
      clip.expression.push_back(static_cast<int>(e));
    }
  }
  return clip;
}

}  // namespace

TEST(Enrolment, SummaryIgnoresPositionSizeAndTurnButNotExpression) {
  const auto generic = testing_support::shipped_model("generic-ibug68.aam");
  const int ks = generic->shape.modes();
  Eigen::VectorXd smile = Eigen::VectorXd::Zero(ks);
  smile[1] = 2.0;
  const TrackResult a = synthetic_fit(*generic, smile, testing_support::similarity(100, 0, 200, 200), 10, true);
  const TrackResult b = synthetic_fit(*generic, smile, testing_support::similarity(160, 0.3, 420, 260), 10, true);
  const TrackResult c =
      synthetic_fit(*generic, Eigen::VectorXd::Zero(ks), testing_support::similarity(100, 0, 200, 200), 10, true);
  const Eigen::VectorXd sa = frame_summary(*generic, a), sb = frame_summary(*generic, b);
  const Eigen::VectorXd sc = frame_summary(*generic, c);
  EXPECT_EQ(sa.size(), ks + FrameSummaryOptions{}.texture_modes);
  EXPECT_LT((sa - sb).norm(), 0.05);
  EXPECT_NEAR((sa - sc).norm(), 2.0, 0.1);  // in standard deviations
}

TEST(Enrolment, SelectionDropsNearDuplicatesAndKeepsEveryExpression) {
  const auto generic = testing_support::shipped_model("generic-ibug68.aam");
  // Mostly neutral, as a talking head is; expressions 3 and 5 are seen in
  // two frames only, and must be kept all the same.
  const std::vector<int> counts = {120, 30, 25, 2, 40, 2};
  const Clip clip = synthetic_clip(*generic, counts, 7);
  const EnrolmentOptions defaults;
  double separation = 0;
  const std::vector<int> chosen =
      select_diverse(clip.summaries, defaults.max_frames, defaults.min_separation, &separation);
  std::set<int> expressions;
  for (int i : chosen) expressions.insert(clip.expression[i]);
  EXPECT_EQ(expressions.size(), counts.size()) << "an expression was left out";
  // One frame per expression: the rest are near-duplicates of it.
  EXPECT_EQ(chosen.size(), counts.size());
  EXPECT_GT(separation, 2.0);  // the expressions lie 2.5 sd from neutral
  // The first is the most typical frame: a neutral one.
  EXPECT_EQ(clip.expression[chosen[0]], 0);
}

TEST(Enrolment, SelectionStopsAtTheCapAndSpreadsOut) {
  const auto generic = testing_support::shipped_model("generic-ibug68.aam");
  const Clip clip = synthetic_clip(*generic, {50, 50, 50, 50, 50, 50, 50}, 3);
  // A cap of three: the neutral face, then the two expressions farthest from
  // everything chosen (each 2.5 sd along its mode: any two, but different).
  const std::vector<int> chosen = select_diverse(clip.summaries, 3, 0.8);
  ASSERT_EQ(chosen.size(), 3u);
  std::set<int> expressions;
  for (int i : chosen) expressions.insert(clip.expression[i]);
  EXPECT_EQ(expressions.size(), 3u);
  // With no spacing asked for, every frame is taken in the end; none twice.
  const std::vector<int> all = select_diverse(clip.summaries, 100000, 0);
  EXPECT_EQ(std::set<int>(all.begin(), all.end()).size(), clip.summaries.size());
  EXPECT_TRUE(select_diverse({}, 10, 0.8).empty());
  EXPECT_THROW(select_diverse({Eigen::VectorXd::Zero(3), Eigen::VectorXd::Zero(4)}, 10, 0.8), std::invalid_argument);
}

TEST(Enrolment, HoldsBackEveryTenthFrame) {
  const std::vector<bool> h = held_back(25, 10);
  ASSERT_EQ(h.size(), 25u);
  for (int i = 0; i < 25; ++i) EXPECT_EQ(h[i], i == 9 || i == 19) << i;
  const std::vector<bool> few = held_back(15, 10);
  EXPECT_EQ(std::count(few.begin(), few.end(), true), 0);
  const std::vector<bool> none = held_back(100, 0);
  EXPECT_EQ(std::count(none.begin(), none.end(), true), 0);
}

TEST(Enrolment, PersonOptionsAreThoseOfTheShippedPersonModels) {
  const auto generic = testing_support::shipped_model("generic-ibug68.aam");
  const ModelTrainingOptions o = person_training_options(*generic);
  ASSERT_TRUE(o.appearance.reference.has_value());
  EXPECT_EQ(o.appearance.reference->id(), generic->reference_frame.id());
  EXPECT_EQ(o.appearance.texture_modes.max_modes, 40);
  EXPECT_DOUBLE_EQ(o.appearance.combined_modes.variance_fraction, 1.0);
  EXPECT_DOUBLE_EQ(o.fitter.outline_margin, 0.0);
  EXPECT_TRUE(o.fitting);
  EXPECT_TRUE(o.choose_shape_modes);
  EXPECT_FALSE(o.fitter.detectors.empty());
  EXPECT_EQ(o.fitter.detectors[0], "haarcascade_frontalface_alt2.xml");
}

TEST(Enrolment, TrainsFromPicturesInMemoryInTheGivenFrame) {
  TempDir data, scratch;
  const auto files = testing_support::write_synthetic_dataset(data.path(), 12, 5);
  std::vector<LabelledImage> pictures;
  for (const auto& f : files) pictures.push_back({cv::imread(f.image_path, cv::IMREAD_COLOR), f.shape});
  ModelTrainingOptions o;
  o.fitting = false;
  o.choose_shape_modes = false;
  o.appearance.texture_width = 60;
  const TrainedModel from_files = train_model(scheme_by_name("ibug68"), files, o);
  o.appearance.reference = from_files.model.reference_frame;
  const TrainedModel in_memory = train_model(scheme_by_name("ibug68"), pictures, o, scratch.path().string());
  EXPECT_EQ(in_memory.model.info.image_count, 12);
  EXPECT_EQ(in_memory.model.reference_frame.id(), from_files.model.reference_frame.id());
  EXPECT_TRUE(compatible(in_memory.model, from_files.model));
  // PNG is lossless: the same pictures give the same texture model.
  ASSERT_EQ(in_memory.model.texture.modes(), from_files.model.texture.modes());
  EXPECT_LT((in_memory.model.texture.mean - from_files.model.texture.mean).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_THROW(train_model(scheme_by_name("ibug68"), pictures, o, scratch.file("missing")), std::runtime_error);
  ModelTrainingOptions choose_without_fitting = o;
  choose_without_fitting.choose_shape_modes = true;
  EXPECT_THROW(train_model(scheme_by_name("ibug68"), files, choose_without_fitting), std::invalid_argument);
}
