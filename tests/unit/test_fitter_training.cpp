// The steps of the fitting training that need no rendering: the choice of
// the fit-quality threshold (docs/method.md, section 4, "Fit quality") and
// the split of reading the training images from calibrating the detectors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "aam/fitter_training.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

// What a threshold costs on these qualities: lost good fits (under it), each
// counting `miss_weight`, and kept wrong ones (at or over it), as shares.
double cost_at(double t, const std::vector<double>& good, const std::vector<double>& wrong, double miss_weight) {
  const double lost = static_cast<double>(std::count_if(good.begin(), good.end(), [&](double q) { return q < t; }));
  const double kept = static_cast<double>(std::count_if(wrong.begin(), wrong.end(), [&](double q) { return q >= t; }));
  return miss_weight * lost / good.size() + kept / wrong.size();
}

const std::vector<double> kGood = {0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.92, 0.95};
const std::vector<double> kOverlappingWrong = {0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.58, 0.62, 0.66};

}  // namespace

TEST(QualityThreshold, LiesBetweenSeparateGroupsAQuarterOfTheWayUpFromTheWrongFits) {
  const std::vector<double> wrong = {0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.42, 0.45, 0.47};
  const QualityThreshold t = choose_quality_threshold(kGood, wrong, 3.0);
  EXPECT_GT(t.threshold, *std::max_element(wrong.begin(), wrong.end()));
  EXPECT_LT(t.threshold, *std::min_element(kGood.begin(), kGood.end()));
  EXPECT_DOUBLE_EQ(t.threshold, 0.47 + 0.25 * (0.55 - 0.47));
  EXPECT_EQ(t.error_rate, 0.0) << "nothing is misjudged";
}

TEST(QualityThreshold, OnOverlappingGroupsWeighsALostGoodFitAgainstAKeptWrongOne) {
  // Losing a good fit costs three times keeping a wrong one: every good fit
  // is kept, and the three wrong fits above the lowest good one get through.
  const QualityThreshold keep_good = choose_quality_threshold(kGood, kOverlappingWrong, 3.0);
  EXPECT_DOUBLE_EQ(keep_good.threshold, 0.5 + 0.25 * (0.55 - 0.5));
  EXPECT_DOUBLE_EQ(keep_good.error_rate, 0.3 / 2);
  // Costing a fifth as much, three good fits are given up to keep out every
  // wrong one.
  const QualityThreshold reject_wrong = choose_quality_threshold(kGood, kOverlappingWrong, 0.2);
  EXPECT_DOUBLE_EQ(reject_wrong.threshold, 0.66 + 0.25 * (0.7 - 0.66));
  EXPECT_NEAR(reject_wrong.error_rate, 0.2 * 0.3 / 2, 1e-12);

  // Whatever the weight, no threshold within the qualities' range costs less,
  // and the reported rate is half the chosen one's cost.
  for (double w : {0.1, 0.5, 1.0, 2.0, 3.0, 10.0}) {
    const QualityThreshold t = choose_quality_threshold(kGood, kOverlappingWrong, w);
    const double chosen = cost_at(t.threshold, kGood, kOverlappingWrong, w);
    for (double x = 0.2; x <= 0.95; x += 0.001)
      EXPECT_LE(chosen, cost_at(x, kGood, kOverlappingWrong, w) + 1e-12) << "weight " << w << ", threshold " << x;
    EXPECT_NEAR(t.error_rate, chosen / 2, 1e-12) << "weight " << w;
  }
}

TEST(QualityThreshold, DoesNotDependOnTheOrderOfTheQualities) {
  std::vector<double> good = kGood, wrong = kOverlappingWrong;
  std::mt19937 gen(3);
  std::shuffle(good.begin(), good.end(), gen);
  std::shuffle(wrong.begin(), wrong.end(), gen);
  EXPECT_EQ(choose_quality_threshold(good, wrong, 3.0).threshold,
            choose_quality_threshold(kGood, kOverlappingWrong, 3.0).threshold);
}

TEST(QualityThreshold, WithoutEnoughWrongFitsSitsUnderNearlyAllGoodOnes) {
  // Nine wrong fits are too few to weigh: 0.9 of the good fits' 1st
  // percentile (of ten, the lowest), wherever the wrong fits are.
  const std::vector<double> nine_wrong(kOverlappingWrong.begin(), kOverlappingWrong.begin() + 9);
  const QualityThreshold few = choose_quality_threshold(kGood, nine_wrong, 3.0);
  EXPECT_DOUBLE_EQ(few.threshold, 0.9 * 0.55);
  EXPECT_EQ(few.error_rate, 0.0);
  EXPECT_DOUBLE_EQ(choose_quality_threshold(kGood, {}, 3.0).threshold, 0.9 * 0.55);
  // No good fit at all: the middle of the range.
  EXPECT_EQ(choose_quality_threshold({}, kOverlappingWrong, 3.0).threshold, 0.5);
  // Always a quality.
  EXPECT_EQ(choose_quality_threshold({1.5, 1.6}, {}, 3.0).threshold, 1.0);
}

TEST(FittingTrainingSet, ReadsTheImagesWithoutRunningAnyDetector) {
  TempDir dir;
  const auto images = testing_support::write_synthetic_dataset(dir.path(), 4, 11);
  const Model m = testing_support::small_model_of(images, 3);
  FitterTrainingOptions fo;
  fo.detectors = {"no such detector"};  // calibrate_detectors would refuse it
  fo.mirror = true;
  fo.extra_resolutions = {0.5};
  const FittingTrainingSet set(m, images, fo);
  EXPECT_EQ(set.image_count(), 4);
  ASSERT_EQ(set.crops().size(), 16u) << "each image, shrunk, and both mirrored";
  EXPECT_EQ(set.crops()[4].image_index, 0);
  EXPECT_EQ(set.crops()[15].image_index, 3);
  EXPECT_THROW(calibrate_detectors(m, images, fo), std::invalid_argument);

  // Calibrations given are taken as they are, for this many images.
  DetectorCalibration given = default_detector_settings(kHaarCascade);
  given.scale_ratio = 0.4;
  fo.calibrations = {given};
  const auto calibrations = calibrate_detectors(m, images, fo);
  ASSERT_EQ(calibrations.size(), 1u);
  EXPECT_EQ(calibrations[0].scale_ratio, 0.4);
  EXPECT_EQ(calibrations[0].training_images, 4);
}

// The augmented copies: a turned copy's landmarks still lie on the same
// parts of the face, a side-lit copy is darker on one side than the other and
// keeps its landmarks, and a covered copy differs from its image only in one
// band of the face.
TEST(FittingTrainingSet, AugmentedCopiesKeepTheirLandmarksOnTheFace) {
  TempDir dir;
  const auto images = testing_support::write_synthetic_dataset(dir.path(), 4, 11);
  const Model m = testing_support::small_model_of(images, 3);
  FitterTrainingOptions fo;
  fo.detectors = {"no such detector"};
  fo.extra_rotations = {20};
  fo.extra_side_light = true;
  fo.extra_occlusion = true;
  const FittingTrainingSet set(m, images, fo);
  ASSERT_EQ(set.crops().size(), 16u) << "each image, turned, side-lit and covered";
  const auto at = [](const cv::Mat& grey, double x, double y) {
    cv::Mat patch;
    cv::getRectSubPix(grey, cv::Size(1, 1), cv::Point2f(static_cast<float>(x), static_cast<float>(y)), patch, CV_32F);
    return static_cast<double>(patch.at<float>(0, 0));
  };
  for (int i = 0; i < 4; ++i) {
    SCOPED_TRACE(i);
    const auto& original = set.crops()[i];
    const auto& turned = set.crops()[4 + i];
    const auto& lit = set.crops()[8 + i];
    const auto& covered = set.crops()[12 + i];
    EXPECT_EQ(turned.image_index, i);
    // Turned: the points moved by 20 degrees about the face's centre...
    const Eigen::Vector2d a = original.shape.row(0) - original.shape.row(16);
    const Eigen::Vector2d b = turned.shape.row(0) - turned.shape.row(16);
    const double turn = std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b)) * 180.0 / M_PI;
    EXPECT_NEAR(std::abs(turn), 20.0, 0.01);
    EXPECT_NEAR(a.norm(), b.norm(), 1e-9);
    // ...and the image with them: the grey values under the points agree.
    double diff = 0;
    for (Eigen::Index k = 0; k < original.shape.rows(); ++k)
      diff += std::abs(at(original.grey, original.shape(k, 0), original.shape(k, 1)) -
                       at(turned.grey, turned.shape(k, 0), turned.shape(k, 1)));
    EXPECT_LT(diff / original.shape.rows(), 6.0);
    // Side-lit: the same points, one side of the face darker.
    EXPECT_EQ((lit.shape - original.shape).norm(), 0.0);
    const cv::Mat ratio = [&] {
      cv::Mat o, l;
      original.grey.convertTo(o, CV_32F);
      lit.grey.convertTo(l, CV_32F);
      return cv::Mat((l + 1) / (o + 1));
    }();
    const double left = cv::mean(ratio(cv::Rect(0, 0, ratio.cols / 4, ratio.rows)))[0];
    const double right = cv::mean(ratio(cv::Rect(ratio.cols * 3 / 4, 0, ratio.cols / 4, ratio.rows)))[0];
    EXPECT_GT(std::abs(left - right), 0.4);
    // Covered: the same points; changed pixels only in a band of the face.
    EXPECT_EQ((covered.shape - original.shape).norm(), 0.0);
    cv::Mat changed = covered.grey != original.grey;
    ASSERT_GT(cv::countNonZero(changed), 0);
    const cv::Rect band = cv::boundingRect(changed);
    const Eigen::Vector2d lo = original.shape.colwise().minCoeff(), hi = original.shape.colwise().maxCoeff();
    EXPECT_LT(band.area(), 0.4 * (hi - lo).prod());
    EXPECT_GE(band.x, std::floor(lo.x()) - 1);
    EXPECT_LE(band.br().x, std::ceil(hi.x()) + 1);
  }
}

// `aamtool train --preset generic` and bench_tracking train the shipped
// generic model's fitting: the settings models/README.md and docs/training.md
// state (--features gradient --stages 24,32,40,48,56,64 --resolutions 0.5),
// everything else the defaults.
TEST(FittingPreset, GenericIsTheShippedGenericModelsSettings) {
  FitterTrainingOptions o;
  o.samples_per_image = 7;
  o.stage_widths = {16};
  ASSERT_TRUE(fitting_preset("generic", o));
  EXPECT_EQ(o.features.kind, FeatureKind::Gradient);
  EXPECT_EQ(o.features.cell, 3);
  EXPECT_EQ(o.features.bins, 8);
  EXPECT_EQ(o.stage_widths, (std::vector<double>{24, 32, 40, 48, 56, 64}));
  EXPECT_EQ(o.extra_resolutions, std::vector<double>{0.5});
  EXPECT_FALSE(o.extra_side_light);
  EXPECT_TRUE(o.extra_rotations.empty());
  EXPECT_FALSE(o.extra_occlusion);
  const FitterTrainingOptions d;
  EXPECT_EQ(o.samples_per_image, d.samples_per_image);
  EXPECT_EQ(o.mirror, d.mirror);
  EXPECT_EQ(o.working_face_width, d.working_face_width);
  EXPECT_EQ(o.outline_margin, d.outline_margin);
  EXPECT_EQ(o.ridge, d.ridge);
  EXPECT_EQ(o.quality_width, d.quality_width);
  EXPECT_EQ(o.quality_modes, d.quality_modes);
  EXPECT_EQ(o.quality_miss_weight, d.quality_miss_weight);
  EXPECT_EQ(o.detectors, d.detectors);
  EXPECT_TRUE(o.calibrations.empty());
  EXPECT_EQ(o.cascade_dir, d.cascade_dir);
  EXPECT_EQ(o.shape_limit, d.shape_limit);
  EXPECT_EQ(o.seed, d.seed);
  EXPECT_EQ(o.threads, d.threads);
  EXPECT_EQ(o.learn_quality, d.learn_quality);
  EXPECT_FALSE(o.progress);
  const FitterTrainingOptions g = generic_model_fitting();
  EXPECT_EQ(g.features, o.features);
  EXPECT_EQ(g.stage_widths, o.stage_widths);
  EXPECT_EQ(g.extra_resolutions, o.extra_resolutions);
}

TEST(FittingPreset, AnUnknownNameLeavesTheOptionsAlone) {
  FitterTrainingOptions o;
  o.samples_per_image = 7;
  EXPECT_FALSE(fitting_preset("Generic", o));
  EXPECT_FALSE(fitting_preset("", o));
  EXPECT_EQ(o.samples_per_image, 7);
}
