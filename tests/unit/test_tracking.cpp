// Fitting and tracking on synthetic faces: feature sampling, a regression
// stage, fits from perturbed starts, and the tracked → lost → re-detected
// state machine, on frames rendered from a model at known parameters.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "aam/fitter_training.h"
#include "aam/model_builder.h"
#include "aam/model_io.h"
#include "aam/tracker.h"
#include "synthetic_world.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;
using namespace synthetic;


TEST(WorkingImage, ColourAndGreyPathsAgreeAndMapCoordinates) {
  const cv::Mat colour = testing_support::synthetic_texture_image(101, 77, 5);
  cv::Mat grey;
  to_grey(colour, PixelLayout::bgr(), grey);
  const cv::Vec3b px = colour.at<cv::Vec3b>(10, 20);
  EXPECT_EQ(grey.at<uint8_t>(10, 20), grey_level(px[2], px[1], px[0]));
  for (int factor : {1, 2, 3}) {
    WorkingImage a, b;
    const cv::Rect roi(7, 5, 80, 61);
    a.build(colour, PixelLayout::bgr(), roi, factor);
    b.build(grey, PixelLayout::grey(), roi, factor);
    ASSERT_EQ(a.level(0).size(), b.level(0).size());
    EXPECT_EQ(cv::norm(a.level(0), b.level(0), cv::NORM_INF), 0.0) << "factor " << factor;
    // A block of level 0 is the mean of the pixels it covers, and to_level
    // maps that block's centre onto its index.
    const int j = 4, i = 3;
    int sum = 0;
    for (int dy = 0; dy < factor; ++dy)
      for (int dx = 0; dx < factor; ++dx) sum += grey.at<uint8_t>(roi.y + i * factor + dy, roi.x + j * factor + dx);
    EXPECT_NEAR(a.level(0).at<uint8_t>(i, j), sum / double(factor * factor), 0.5 + 1e-9);
    Shape p(1, 2);
    p << roi.x + j * factor + 0.5 * (factor - 1), roi.y + i * factor + 0.5 * (factor - 1);
    const Shape q = a.to_level(p, 0);
    EXPECT_NEAR(q(0, 0), j, 1e-12);
    EXPECT_NEAR(q(0, 1), i, 1e-12);
    EXPECT_NEAR(a.to_level(p, 1)(0, 0), j / 2.0, 1e-12);
  }
  // A region off the frame gives an empty working image, not a crash.
  WorkingImage off;
  off.build(colour, PixelLayout::bgr(), cv::Rect(500, 500, 40, 40), 1);
  EXPECT_TRUE(off.empty());
}

TEST(FeatureSampling, FeaturesAreNormalisedAndIgnoreBrightnessAndContrast) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const FeatureSampler sampler(m, {32}, m.fitting->working_face_width, m.fitting->outline_margin);
  const FitState s = state_at(m, 70, 0.1, 100, 100, {});
  const cv::Mat frame = render_frame(m, s, {200, 200}, 3);
  std::vector<float> f(sampler.count(32)), g(f.size());
  WorkingImage wi;
  ASSERT_TRUE(sampler.prepare(frame, PixelLayout::bgr(), s, wi));
  ASSERT_TRUE(sampler.sample(wi, s, 32, f.data()));
  Eigen::Map<Eigen::VectorXf> fv(f.data(), f.size());
  EXPECT_NEAR(fv.mean(), 0.0f, 1e-4f);
  EXPECT_NEAR(fv.squaredNorm() / fv.size(), 1.0f, 1e-3f);
  // Halving the contrast and adding light leaves the features (almost) alone.
  cv::Mat dimmer;
  frame.convertTo(dimmer, -1, 0.5, 60);
  WorkingImage wj;
  ASSERT_TRUE(sampler.prepare(dimmer, PixelLayout::bgr(), s, wj));
  ASSERT_TRUE(sampler.sample(wj, s, 32, g.data()));
  const double diff = (fv - Eigen::Map<Eigen::VectorXf>(g.data(), g.size())).norm() / fv.norm();
  EXPECT_LT(diff, 0.05);
  // The same face in an RGBA frame (another layout) gives the same features.
  cv::Mat rgba;
  cv::cvtColor(frame, rgba, cv::COLOR_BGR2RGBA);
  WorkingImage wk;
  ASSERT_TRUE(sampler.prepare(rgba, PixelLayout{4, 0, 1, 2}, s, wk));
  ASSERT_TRUE(sampler.sample(wk, s, 32, g.data()));
  EXPECT_LT((fv - Eigen::Map<Eigen::VectorXf>(g.data(), g.size())).norm(), 1e-4);
  // A flat region has nothing to fit.
  const cv::Mat flat(200, 200, CV_8UC3, cv::Scalar(90, 90, 90));
  WorkingImage wf;
  ASSERT_TRUE(sampler.prepare(flat, PixelLayout::bgr(), s, wf));
  EXPECT_FALSE(sampler.sample(wf, s, 32, g.data()));
}

TEST(FeatureSampling, GradientHistogramsPutARampIntoItsOrientationBin) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const std::unique_ptr<TextureFrame> frame =
      make_feature_frame(m.reference_frame.reference_shape, *m.scheme, 32, m.fitting->outline_margin);
  for (int bins : {8, 12}) {
    const GradientLayout layout(*frame, 4, bins);
    ASSERT_GT(layout.cell_count(), 10);
    EXPECT_EQ(layout.count(), layout.cell_count() * bins);
    EXPECT_EQ(feature_count(*frame, FeatureSpec{FeatureKind::Gradient, 4, bins}), layout.count());
    EXPECT_EQ(feature_count(*frame, FeatureSpec{FeatureKind::GreyGradient, 4, bins}),
              frame->pixel_count() + layout.count());
    // Grey rising to the right (angle 0), then downwards (a quarter turn on):
    // bins start at -180°, so the first ramp is in bin bins/2 and the second
    // a quarter of the bins further on (all but what the frame's border
    // pixels, which copy a neighbour, turn aside).
    for (int axis : {0, 1}) {
      std::vector<float> grey, hist(layout.count()), scratch;
      for (const auto& p : frame->pixels()) grey.push_back(static_cast<float>(axis == 0 ? p.x : p.y));
      layout.histograms(grey.data(), hist.data(), scratch);
      const int bin = bins / 2 + axis * bins / 4;
      double in_bin = 0, total = 0;
      for (int c = 0; c < layout.cell_count(); ++c)
        for (int b = 0; b < bins; ++b) {
          total += hist[c * bins + b];
          if (b == bin) in_bin += hist[c * bins + b];
          EXPECT_GE(hist[c * bins + b], 0.0f);
        }
      EXPECT_GT(total, 0.0);
      EXPECT_GT(in_bin / total, 0.9) << "bins " << bins << ", axis " << axis;
    }
  }
  EXPECT_THROW(GradientLayout(*frame, 0, 8), std::invalid_argument);
  EXPECT_THROW(GradientLayout(*frame, 4, 1), std::invalid_argument);
  EXPECT_THROW(GradientLayout(*frame, kMaxFeatureCell + 1, 8), std::invalid_argument);
}

// The orientation is worked out in SIMD lanes, runs of pixels at a time, by a
// polynomial folded into each octant: a ramp at any angle, on either side of
// every octant boundary and of the ±180° wrap, must put its mass into the
// two bins around that angle in the share its position between them gives,
// and twice as steep a ramp twice the mass.
TEST(FeatureSampling, GradientHistogramsFollowTheAngleInEveryOctant) {
  const auto model = synthetic_model();
  const Model& m = *model;
  // Wide enough for several runs of pixels and a partial last one.
  const std::unique_ptr<TextureFrame> frame =
      make_feature_frame(m.reference_frame.reference_shape, *m.scheme, 64, m.fitting->outline_margin);
  ASSERT_GT(frame->pixel_count(), 600);
  const int bins = 8;
  const GradientLayout layout(*frame, 3, bins);
  std::vector<float> scratch;
  for (int k = 0; k < 32; ++k) {
    // 1° either side of each multiple of 22.5°: both sides of every bin centre and octant boundary.
    const double degrees = -180.0 + 11.25 * k + (k % 2 ? -1.0 : 1.0);
    const double theta = degrees * M_PI / 180;
    std::vector<float> hist[2];
    for (int steep : {0, 1}) {
      std::vector<float> grey;
      for (const auto& p : frame->pixels())
        grey.push_back(static_cast<float>((1 + steep) * (std::cos(theta) * p.x + std::sin(theta) * p.y)));
      hist[steep].resize(layout.count());
      layout.histograms(grey.data(), hist[steep].data(), scratch);
    }
    const double position = (theta + M_PI) * bins / (2 * M_PI);
    const int lower = static_cast<int>(std::floor(position)) % bins, upper = (lower + 1) % bins;
    const double upper_share = position - std::floor(position);
    double in_lower = 0, in_upper = 0, total = 0, steep_total = 0;
    for (int c = 0; c < layout.cell_count(); ++c) {
      in_lower += hist[0][c * bins + lower];
      in_upper += hist[0][c * bins + upper];
      for (int b = 0; b < bins; ++b) {
        total += hist[0][c * bins + b];
        steep_total += hist[1][c * bins + b];
      }
    }
    ASSERT_GT(total, 0.0);
    EXPECT_GT((in_lower + in_upper) / total, 0.9) << degrees << "°";
    EXPECT_NEAR(in_upper / (in_lower + in_upper), upper_share, 0.03) << degrees << "°";
    EXPECT_NEAR(steep_total / total, 2.0, 1e-3) << degrees << "°";
  }
}

TEST(FeatureSampling, GradientFeaturesAreNormalisedAndIgnoreBrightnessAndContrast) {
  const auto model = synthetic_model();
  const Model& m = *model;
  for (FeatureKind kind : {FeatureKind::Gradient, FeatureKind::GreyGradient}) {
    const FeatureSpec spec{kind, 4, 8};
    const FeatureSampler sampler(m, {32}, m.fitting->working_face_width, m.fitting->outline_margin, {spec});
    const int grey = kind == FeatureKind::Gradient ? 0 : sampler.count(32);
    ASSERT_GT(sampler.count(32, spec), grey);
    EXPECT_GE(sampler.max_count(), sampler.count(32, spec));
    const FitState s = state_at(m, 70, 0.1, 100, 100, {});
    const cv::Mat frame = render_frame(m, s, {200, 200}, 3);
    std::vector<float> f(sampler.count(32, spec)), g(f.size());
    WorkingImage wi;
    ASSERT_TRUE(sampler.prepare(frame, PixelLayout::bgr(), s, wi));
    ASSERT_TRUE(sampler.sample(wi, s, 32, spec, f.data()));
    // Each part has zero mean and unit variance.
    const Eigen::Map<Eigen::VectorXf> fv(f.data(), f.size());
    const Eigen::VectorXf hist = fv.tail(fv.size() - grey);
    EXPECT_NEAR(hist.mean(), 0.0f, 1e-4f);
    EXPECT_NEAR(hist.squaredNorm() / hist.size(), 1.0f, 1e-3f);
    if (grey > 0) {
      std::vector<float> plain(sampler.count(32));
      ASSERT_TRUE(sampler.sample(wi, s, 32, plain.data()));
      EXPECT_LT((fv.head(grey) - Eigen::Map<Eigen::VectorXf>(plain.data(), grey)).norm(), 1e-5);
    }
    cv::Mat dimmer;
    frame.convertTo(dimmer, -1, 0.5, 60);
    WorkingImage wj;
    ASSERT_TRUE(sampler.prepare(dimmer, PixelLayout::bgr(), s, wj));
    ASSERT_TRUE(sampler.sample(wj, s, 32, spec, g.data()));
    EXPECT_LT((fv - Eigen::Map<Eigen::VectorXf>(g.data(), g.size())).norm() / fv.norm(), 0.05);
    // A shifted face gives other features.
    FitState off = s;
    off.pose.translation.x() += 6;
    ASSERT_TRUE(sampler.sample(wi, off, 32, spec, g.data()));
    EXPECT_GT((fv - Eigen::Map<Eigen::VectorXf>(g.data(), g.size())).norm() / fv.norm(), 0.15);
    const cv::Mat flat(200, 200, CV_8UC3, cv::Scalar(90, 90, 90));
    WorkingImage wf;
    ASSERT_TRUE(sampler.prepare(flat, PixelLayout::bgr(), s, wf));
    EXPECT_FALSE(sampler.sample(wf, s, 32, spec, g.data()));
    EXPECT_EQ(Eigen::Map<Eigen::VectorXf>(g.data(), g.size()).norm(), 0.0f);
  }
}

TEST(RegressionStage, AGradientFeatureCascadeIsLearntRunAndSaved) {
  FitterTrainingOptions fo = small_fitting_options();
  fo.stage_widths = {32, 32};
  fo.features = FeatureSpec{FeatureKind::Gradient, 4, 8};
  FitterTrainingReport report;
  Model m = world().appearance;
  m.fitting = train_fitting(m, world().rendered, fo, &report);
  ASSERT_EQ(m.fitting->stages.size(), 2u);
  for (const auto& s : m.fitting->stages) EXPECT_EQ(s.features, fo.features);
  ASSERT_EQ(report.stage_errors.size(), 2u);
  EXPECT_LT(report.stage_errors[1], 0.5 * report.start_error)
      << "start " << report.start_error << ", after two stages " << report.stage_errors[1];
  // The fitter runs it, and it comes back from its file the same.
  TempDir tmp;
  save_model(m, tmp.file("g.aam"));
  const auto loaded = std::make_shared<const Model>(load_model(tmp.file("g.aam")));
  ASSERT_EQ(loaded->fitting->stages.size(), 2u);
  EXPECT_EQ(loaded->fitting->stages[1].features, fo.features);
  EXPECT_EQ(loaded->fitting->stages[1].weights, m.fitting->stages[1].weights);
  Fitter fitter(loaded);
  const FitState truth = state_at(*loaded, 70, 0.05, 120, 110, {});
  const cv::Mat frame = render_frame(*loaded, truth, {240, 220}, 11);
  // Started with the mean shape, 6 % too large and 8 pixels off (as the
  // Fitting test below starts the grey cascade).
  FitState start = truth;
  start.params.setZero();
  start.pose.scale *= 1.06;
  start.pose.translation += Eigen::Vector2d(8, -5);
  WorkingImage wi;
  ASSERT_TRUE(fitter.prepare(frame, PixelLayout::bgr(), start, wi));
  FitState fitted = start;
  fitter.run(wi, fitted);
  const Shape target = shape_in_image(*loaded, truth);
  EXPECT_LT(error_of(*loaded, shape_in_image(*loaded, fitted), target),
            0.5 * error_of(*loaded, shape_in_image(*loaded, start), target));
}

TEST(RegressionStage, OneStageRemovesMostOfTheErrorOfSimulatedStarts) {
  FitterTrainingOptions fo = small_fitting_options();
  fo.stage_widths = {32};
  FitterTrainingReport report;
  const FittingData fd = train_fitting(world().appearance, world().rendered, fo, &report);
  ASSERT_EQ(fd.stages.size(), 1u);
  EXPECT_EQ(fd.stages[0].weights.rows(), 4 + world().appearance.shape.modes());
  ASSERT_EQ(report.stage_errors.size(), 1u);
  EXPECT_LT(report.stage_errors[0], 0.5 * report.start_error)
      << "start " << report.start_error << ", after one stage " << report.stage_errors[0];
}

TEST(Fitting, RecoversKnownLandmarksFromPerturbedStarts) {
  const auto model = synthetic_model();
  const Model& m = *model;
  Fitter fitter(model);
  std::mt19937 gen(7);
  std::normal_distribution<double> z(0, 1);
  double start_sum = 0, end_sum = 0;
  const int trials = 20;
  for (int t = 0; t < trials; ++t) {
    Eigen::VectorXd texture_params;
    const FitState truth = random_state(m, gen, texture_params);
    const cv::Mat frame = render_frame(m, truth, {240, 220}, 100 + t, texture_params);
    const Shape target = shape_in_image(m, truth);
    // Start with the mean shape, 6% off in position and scale, tilted.
    FitState start = truth;
    start.params.setZero();
    start.pose.scale *= 1.06;
    start.pose.translation += Eigen::Vector2d(0.06 * 60 * z(gen), 0.06 * 60 * z(gen));
    WorkingImage wi;
    ASSERT_TRUE(fitter.prepare(frame, PixelLayout::bgr(), start, wi));
    start_sum += error_of(m, shape_in_image(m, start), target);
    FitState fitted = start;
    fitter.run(wi, fitted);
    end_sum += error_of(m, shape_in_image(m, fitted), target);
    EXPECT_GT(fitter.quality(wi, fitted), m.fitting->quality.threshold);
  }
  EXPECT_LT(end_sum / trials, 0.025) << "mean start error " << start_sum / trials;
  EXPECT_LT(end_sum, 0.35 * start_sum);
}

TEST(Tracker, TracksLosesAndFindsTheFaceAgain) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  Tracker tracker(model, std::move(detector));
  const cv::Size size(260, 220);
  auto truth_at = [&](int frame) {
    return state_at(m, 62, 0.05 * std::sin(frame * 0.3), 120 + 2.0 * frame, 110 + std::sin(frame * 0.2) * 4, {});
  };
  // Frames 0-9: the face moves right; 10-14: no face; 15-19: back again.
  int detections_when_tracking = 0;
  for (int f = 0; f < 20; ++f) {
    const bool present = f < 10 || f >= 15;
    const FitState truth = truth_at(f);
    const cv::Mat frame = present ? render_frame(m, truth, size, 500 + f)
                                  : testing_support::synthetic_texture_image(size.width, size.height, 500 + f);
    det.boxes = present ? std::vector<cv::Rect>{box_for(m, truth)} : std::vector<cv::Rect>{};
    const int calls_before = det.calls;
    const bool was_tracking = tracker.tracking();
    const TrackResult& r = tracker.track(frame, PixelLayout::bgr());
    SCOPED_TRACE("frame " + std::to_string(f));
    if (present) {
      ASSERT_TRUE(r.tracked);
      EXPECT_EQ(r.landmarks.rows(), 68);
      EXPECT_LT(error_of(m, r.landmarks, shape_in_image(m, truth)), 0.03);
      EXPECT_GE(r.quality, tracker.threshold());
      if (was_tracking && r.tracked) detections_when_tracking += det.calls - calls_before;
    } else {
      EXPECT_FALSE(r.tracked) << "quality " << r.quality;
      EXPECT_EQ(r.landmarks.rows(), 0) << "no made-up points for a frame without a face";
    }
    if (f == 0 || f == 15) {
      EXPECT_TRUE(r.detected) << "the detector starts the track";
    }
  }
  EXPECT_EQ(detections_when_tracking, 0) << "while tracking, the detector does not run";
  // After a reset the next frame is detected afresh.
  tracker.reset();
  EXPECT_FALSE(tracker.tracking());
  const FitState truth = truth_at(3);
  det.boxes = {box_for(m, truth)};
  const int calls = det.calls;
  EXPECT_TRUE(tracker.track(render_frame(m, truth, size, 900), PixelLayout::bgr()).tracked);
  EXPECT_EQ(det.calls, calls + 1);
}

// A face in doubt: the fit on a partly covered face falls just under the
// threshold a new track needs. A track already running keeps it while the
// detector still sees a face there, and loses it when the detector does not;
// a new track takes it only where several starts agree on it.
TEST(Tracker, KeepsAFaceInDoubtOnlyWhileTheDetectorSeesIt) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const FitState truth = state_at(m, 62, 0.02, 120, 110, {});
  const cv::Mat clean = render_frame(m, truth, {240, 220}, 41);
  cv::Mat covered = clean.clone();
  const Shape face = shape_in_image(m, truth);
  const Shape mouth = face.middleRows(48, 20);
  const cv::Point corner(static_cast<int>(mouth.col(0).minCoeff()), static_cast<int>(mouth.col(1).minCoeff()));
  cv::rectangle(covered, corner, corner + cv::Point(30, 16), cv::Scalar(128, 128, 128), cv::FILLED);

  // How well each frame fits, started from the detector's box.
  auto probe_detector = std::make_unique<KnownFaceDetector>();
  probe_detector->boxes = {box_for(m, truth)};
  Tracker probe(model, std::move(probe_detector));
  const double clean_quality = probe.track(clean, PixelLayout::bgr()).quality;
  probe.reset();
  const double covered_quality = probe.track(covered, PixelLayout::bgr()).quality;
  ASSERT_GT(clean_quality, covered_quality + 0.01) << "covering the mouth lowers the fit quality";

  TrackerOptions o;
  o.quality_threshold = covered_quality + std::min(0.5 * o.keep_margin, 0.5 * (clean_quality - covered_quality));
  for (const bool detector_sees_it : {true, false}) {
    SCOPED_TRACE(detector_sees_it ? "detector sees the face" : "detector sees nothing");
    auto detector = std::make_unique<KnownFaceDetector>();
    KnownFaceDetector& det = *detector;
    Tracker tracker(model, std::move(detector), o);
    det.boxes = {box_for(m, truth)};
    ASSERT_TRUE(tracker.track(clean, PixelLayout::bgr()).tracked);
    if (!detector_sees_it) det.boxes.clear();
    const TrackResult& r = tracker.track(covered, PixelLayout::bgr());
    EXPECT_EQ(r.tracked, detector_sees_it) << "quality " << r.quality << ", threshold " << tracker.threshold();
    if (r.tracked) {
      EXPECT_LT(r.quality, tracker.threshold());
      EXPECT_LT(error_of(m, r.landmarks, face), 0.05);
    }
  }
  // A new track on the covered face needs the full threshold, unless three
  // or more starts from the box end on the face (choose_start): from one
  // start it is not started, from the default five (which all find it) it is.
  for (const int starts : {1, 5}) {
    TrackerOptions fresh_options = o;
    fresh_options.box_starts = starts;
    auto detector = std::make_unique<KnownFaceDetector>();
    detector->boxes = {box_for(m, truth)};
    Tracker fresh(model, std::move(detector), fresh_options);
    const TrackResult& r = fresh.track(covered, PixelLayout::bgr());
    EXPECT_EQ(r.tracked, starts == 5) << starts << " starts, quality " << r.quality;
    if (r.tracked) {
      EXPECT_TRUE(r.starts_agree);
      EXPECT_LT(error_of(m, r.landmarks, face), 0.05);
    }
  }
}

// A face followed from its last fit runs the first follow_stages stages of
// the cascade, no more (0: all of them).
TEST(FaceFitting, AFollowedFaceRunsOnlyTheFirstFollowStages) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const int stages = static_cast<int>(m.fitting->stages.size());
  ASSERT_GE(stages, 2);
  std::mt19937 gen(11);
  Eigen::VectorXd texture_params;
  const FitState truth = random_state(m, gen, texture_params);
  const cv::Mat frame = render_frame(m, truth, {240, 220}, 900, texture_params);
  FitState start = truth;
  start.params.setZero();
  start.pose.scale *= 1.05;
  start.pose.translation += Eigen::Vector2d(3, -2);
  // The stages run by hand, from the same start.
  const auto by_hand = [&](int last) {
    Fitter fitter(model);
    WorkingImage wi;
    FitState s = start;
    EXPECT_TRUE(fitter.prepare(frame, PixelLayout::bgr(), s, wi));
    fitter.run(wi, s, 0, last);
    return s;
  };
  const auto followed = [&](int follow_stages) {
    TrackerOptions o;
    o.follow_stages = follow_stages;
    FaceFitting fitting(model, DetectorCalibration{}, o);
    TrackResult r;
    r.state = start;
    fitting.fit(frame, PixelLayout::bgr(), r, 0.0);
    return r.state;
  };
  const FitState fewer = followed(stages - 1), all = followed(0);
  EXPECT_TRUE(fewer.params.isApprox(by_hand(stages - 1).params));
  EXPECT_TRUE(fewer.pose.translation.isApprox(by_hand(stages - 1).pose.translation));
  EXPECT_TRUE(all.params.isApprox(by_hand(stages).params));
  EXPECT_TRUE(followed(stages + 3).params.isApprox(all.params)) << "more than the model has: all of them";
  EXPECT_GT((fewer.params - all.params).norm(), 1e-6) << "the last stage must change the fit for this test to tell";
}

TEST(Tracker, FollowsExpressionChanges) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  Tracker tracker(model, std::move(detector));
  double worst = 0;
  for (int f = 0; f < 15; ++f) {
    Eigen::VectorXd params = Eigen::VectorXd::Zero(m.shape.modes());
    params[0] = 1.5 * std::sqrt(m.shape.variances[0]) * std::sin(f * 0.5);
    params[1] = 1.5 * std::sqrt(m.shape.variances[1]) * std::cos(f * 0.4);
    const FitState truth = state_at(m, 60, 0, 120, 110, params);
    det.boxes = {box_for(m, truth)};
    const TrackResult& r = tracker.track(render_frame(m, truth, {240, 220}, 700 + f), PixelLayout::bgr());
    ASSERT_TRUE(r.tracked) << "frame " << f;
    worst = std::max(worst, error_of(m, r.landmarks, shape_in_image(m, truth)));
  }
  EXPECT_LT(worst, 0.03);
}

TEST(Tracker, ComputesAppearanceParametersOnRequest) {
  const auto model = synthetic_model();
  const Model& m = *model;
  auto detector = std::make_unique<KnownFaceDetector>();
  KnownFaceDetector& det = *detector;
  TrackerOptions o;
  o.compute_appearance = true;
  Tracker tracker(model, std::move(detector), o);
  const FitState truth = state_at(m, 60, 0, 120, 110, {});
  det.boxes = {box_for(m, truth)};
  const TrackResult& r = tracker.track(render_frame(m, truth, {240, 220}, 11), PixelLayout::bgr());
  ASSERT_TRUE(r.tracked);
  EXPECT_EQ(r.texture_params.size(), m.texture.modes());
  EXPECT_EQ(r.rho.size(), m.appearance_modes());
  // The mean texture was drawn: its parameters are near zero.
  EXPECT_LT(r.texture_params.norm(), 0.35 * std::sqrt(m.texture.variances.sum()));
}

// The appearance is projected from part of the texture's pixels
// (appearance_step 2) by least squares: a face drawn with known texture
// parameters gives them back nearly as well as the projection from every
// pixel does.
TEST(FaceFitting, AppearanceFromPartOfThePixelsMatchesAllOfThem) {
  const auto model = synthetic_model();
  const Model& m = *model;
  std::mt19937 gen(23);
  double worst_all = 0, worst_step = 0, worst_apart = 0;
  for (int trial = 0; trial < 6; ++trial) {
    Eigen::VectorXd drawn;
    const FitState truth = random_state(m, gen, drawn);
    const cv::Mat frame = render_frame(m, truth, {240, 220}, 300 + trial, drawn);
    const auto projected = [&](int step) {
      TrackerOptions o;
      o.appearance_step = step;
      FaceFitting fitting(model, DetectorCalibration{}, o);
      TrackResult r;
      r.tracked = true;
      r.state = truth;
      r.landmarks = shape_in_image(m, truth);
      fitting.finish(frame, PixelLayout::bgr(), true, r);
      EXPECT_EQ(r.texture_params.size(), m.texture.modes());
      EXPECT_EQ(r.rho.size(), m.appearance_modes());
      return Eigen::VectorXd(r.texture_params);
    };
    const Eigen::VectorXd all = projected(1), step = projected(2);
    // In units of the texture's spread, so that the modes weigh alike.
    const double spread = std::sqrt(m.texture.variances.sum());
    worst_all = std::max(worst_all, (all - drawn).norm() / spread);
    worst_step = std::max(worst_step, (step - drawn).norm() / spread);
    worst_apart = std::max(worst_apart, (step - all).norm() / spread);
  }
  // Drawing and sampling again blur the face (0.14 of the spread from every
  // pixel here); a quarter of them adds a little to that, not more. (The
  // basis's own rows of those pixels without the least squares would give
  // a quarter of every parameter.)
  EXPECT_LT(worst_all, 0.2);
  EXPECT_LT(worst_step, 1.25 * worst_all);
  EXPECT_LT(worst_apart, 0.06) << "all pixels " << worst_all << ", every second " << worst_step;
}

TEST(Tracker, RefusesAModelWithoutFittingData) {
  auto plain = std::make_shared<Model>(*synthetic_model());
  plain->fitting.reset();
  EXPECT_THROW(Tracker(plain, std::make_unique<KnownFaceDetector>()), std::invalid_argument);
}

TEST(FittingFile, FittingDataRoundTripsAndIsValidated) {
  TempDir tmp;
  const Model& m = *synthetic_model();
  save_model(m, tmp.file("m.aam"));
  const Model r = load_model(tmp.file("m.aam"));
  ASSERT_TRUE(r.fitting.has_value());
  ASSERT_EQ(r.fitting->stages.size(), m.fitting->stages.size());
  for (size_t s = 0; s < m.fitting->stages.size(); ++s) EXPECT_EQ(r.fitting->stages[s].weights, m.fitting->stages[s].weights);
  EXPECT_EQ(r.fitting->quality.threshold, m.fitting->quality.threshold);
  ASSERT_EQ(r.fitting->calibrations.size(), m.fitting->calibrations.size());
  EXPECT_EQ(r.fitting->calibrations[0].detector, m.fitting->calibrations[0].detector);
  EXPECT_EQ(r.fitting->calibrations[0].scale_ratio, m.fitting->calibrations[0].scale_ratio);
  EXPECT_NO_THROW(Fitter(std::make_shared<const Model>(r)));

  auto expect_rejected = [&](Model bad, const std::string& words) {
    save_model(bad, tmp.file("bad.aam"));
    try {
      load_model(tmp.file("bad.aam"));
      ADD_FAILURE() << "accepted: " << words;
    } catch (const ModelFileError& e) {
      EXPECT_NE(std::string(e.what()).find("section FITD"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  Model bad = m;
  bad.fitting->stages[1].weights.conservativeResize(Eigen::NoChange, bad.fitting->stages[1].weights.cols() - 1);
  expect_rejected(bad, "fitting stage 1 is");
  bad = m;
  bad.fitting->stages[0].weights(2, 3) = std::nanf("");
  expect_rejected(bad, "fitting stage 0 holds NaN");
  bad = m;
  bad.fitting->quality.threshold = 1.5;
  expect_rejected(bad, "fit-quality threshold is out of range");
  bad = m;
  bad.fitting->calibrations[0].scale_ratio = -1;
  expect_rejected(bad, "scale is not positive");
  bad = m;
  bad.fitting->calibrations[0].detector.clear();
  expect_rejected(bad, "no face detector named");
}

TEST(CascadeDetector, MissingCascadeIsAClearError) {
  DetectorCalibration c;
  c.detector = "no_such_cascade.xml";
  try {
    CascadeDetector d(c, "/nonexistent");
    FAIL();
  } catch (const DetectorUnavailable& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_cascade.xml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("opencv-data"), std::string::npos);
  }
}

// A box whose prediction lies off the face sideways (as the CNN's do for
// turned faces): more starts find a fit at least as good, and here better.
TEST(Tracker, StartsBesideAnOffCentreBoxFindTheFace) {
  const auto model = synthetic_model();
  const Model& m = *model;
  const FitState truth = state_at(m, 62, 0.03, 120, 110, {});
  const cv::Mat frame = render_frame(m, truth, {240, 220}, 77);
  const DetectorCalibration& c = m.fitting->calibrations.front();
  const Shape& ref = m.reference_frame.reference_shape;
  const double spread = c.offset_sd * truth.pose.scale * (ref.col(0).maxCoeff() - ref.col(0).minCoeff());
  // Four spreads off: too far for one start (error 0.07 when written), not
  // for the start one spread back towards the face.
  const cv::Rect box = box_for(m, truth) + cv::Point(static_cast<int>(std::lround(4 * spread)), 0);
  double quality[2], error[2];
  for (int k = 0; k < 2; ++k) {
    TrackerOptions o;
    o.box_starts = k == 0 ? 1 : 3;
    Tracker tracker(model, std::make_unique<KnownFaceDetector>(), o);
    const TrackResult& r = tracker.fit_box(frame, PixelLayout::bgr(), box);
    quality[k] = r.quality;
    error[k] = error_of(m, shape_in_image(m, r.state), shape_in_image(m, truth));
  }
  EXPECT_GE(quality[1], quality[0]);
  EXPECT_LT(error[1], 0.6 * error[0]) << "1 start: error " << error[0] << ", 3 starts: " << error[1];
  EXPECT_LT(error[1], 0.035);
}

// Which start's fit a box gives: the best by quality when another fit
// agrees with it; a lone best is passed over for a fit that three or more
// others ended on (a wrong minimum can score well, agreement is harder to
// fool), but not for one only two share; and three or more on one face make
// a fit a little under the threshold good enough.
TEST(StartChoice, AgreementVouchesForAFitMoreThanALoneBestQuality) {
  const auto square = [](double x, double y, double size) {
    Shape s(4, 2);
    s << x, y, x + size, y, x + size, y + size, x, y + size;
    return s;
  };
  const StartAgreement a;  // 3 % of the face's size, 5 % at quality 0.85
  // Five starts: one wrong fit of the best quality, four on the face.
  std::vector<Shape> fits = {square(140, 100, 100), square(100, 100, 100), square(101, 100, 100),
                             square(100, 101, 100), square(100.5, 100.5, 100)};
  std::vector<double> quality = {0.84, 0.80, 0.78, 0.79, 0.76};
  std::vector<char> good = {1, 1, 1, 1, 1}, near = good;
  StartChoice c = choose_start(fits, quality, good, near, a);
  EXPECT_EQ(c.start, 1) << "the best of the four that agree";
  EXPECT_TRUE(c.agree);
  EXPECT_TRUE(c.good);
  EXPECT_EQ(c.agreeing, 3);
  // Agreed on by only two: the lone best stays, not vouched for.
  fits[3] = square(60, 100, 100);
  fits[4] = square(100, 160, 100);
  c = choose_start(fits, quality, good, near, a);
  EXPECT_EQ(c.start, 0);
  EXPECT_FALSE(c.agree);
  EXPECT_TRUE(c.good) << "good by its quality; not vouched for is for the caller to weigh";
  // The best with a partner is taken as it is.
  fits[2] = square(141, 100, 100);
  c = choose_start(fits, quality, good, near, a);
  EXPECT_EQ(c.start, 0);
  EXPECT_TRUE(c.agree);
  // A cluster of fits far under the threshold does not take over.
  fits = {square(140, 100, 100), square(100, 100, 100), square(101, 100, 100), square(100, 101, 100)};
  quality = {0.84, 0.60, 0.58, 0.59};
  good = {1, 0, 0, 0};
  near = {1, 0, 0, 0};
  c = choose_start(fits, quality, good, near, a);
  EXPECT_EQ(c.start, 0);
  EXPECT_FALSE(c.agree);
  // Just under it (within the keep margin), three on one face take over...
  near = {1, 1, 1, 1};
  c = choose_start(fits, quality, good, near, a);
  EXPECT_EQ(c.start, 1);
  EXPECT_TRUE(c.good);
  // ... and make the best good enough when it is one of them; two do not.
  fits[0] = square(100.5, 100, 100);
  quality[0] = 0.69;
  good = {0, 0, 0, 0};
  c = choose_start(fits, quality, good, near, a);
  EXPECT_EQ(c.start, 0);
  EXPECT_TRUE(c.agree);
  EXPECT_TRUE(c.good);
  fits[3] = square(60, 100, 100);
  fits[2] = square(100, 160, 100);
  c = choose_start(fits, quality, good, near, a);
  EXPECT_TRUE(c.agree);
  EXPECT_FALSE(c.good) << "under the threshold, two on one face are not enough";
  // No start gave a fit.
  EXPECT_EQ(choose_start({Shape(), Shape()}, {-1.0, -1.0}, {0, 0}, {0, 0}, a).start, -1);
}
