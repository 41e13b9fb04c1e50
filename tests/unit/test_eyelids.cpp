// Eyelid refinement (eyelids.h, eyelid_training.h): learnt from drawn eyes of
// known opening, it finds the lids of eyes it never saw.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "aam/eyelid_training.h"
#include "aam/eyelids.h"
#include "aam/model_builder.h"
#include "aam/pca.h"
#include "aam/scheme.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

// A face of two drawn eyes, each a dark ellipse `opening` pixels high
// between its corners, 30 pixels wide, on skin with a little noise; its
// iBUG 68 points (the eyes' on the ellipses, the rest anywhere on the face).
// A `closed` eye is no dark ellipse but a lash line between the corners
// under a band of darker lid skin, with all its lid points on the line.
struct DrawnEyes {
  cv::Mat image;
  Shape shape;
};

DrawnEyes draw_eyes(double opening, cv::Point2d shift, unsigned seed, bool closed = false) {
  DrawnEyes d;
  d.image = cv::Mat(140, 180, CV_8UC3, cv::Scalar(150, 170, 200));
  cv::Mat noise(d.image.size(), CV_8UC3);
  cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(6));
  cv::theRNG().state = seed;
  d.shape = Shape::Zero(68, 2);
  std::mt19937 rng(seed);
  for (int i = 0; i < 68; ++i) d.shape.row(i) << 40 + 100.0 * (i % 10) / 9, 30 + 80.0 * (i / 10) / 6;
  const double cy = 60 + shift.y, half = 15;
  for (int eye = 0; eye < 2; ++eye) {
    const double cx = (eye == 0 ? 60 : 120) + shift.x;
    if (closed) {
      cv::ellipse(d.image, cv::Point(cvRound(cx * 16), cvRound(cy * 16)), cv::Size(cvRound(half * 16), 5 * 16), 0,
                  180, 360, cv::Scalar(125, 140, 175), cv::FILLED, cv::LINE_AA, 4);
      cv::line(d.image, cv::Point(cvRound((cx - half) * 16), cvRound(cy * 16)),
               cv::Point(cvRound((cx + half) * 16), cvRound(cy * 16)), cv::Scalar(60, 50, 45), 2, cv::LINE_AA, 4);
    } else {
      cv::ellipse(d.image, cv::Point(cvRound(cx * 16), cvRound(cy * 16)),
                  cv::Size(cvRound(half * 16), cvRound(opening / 2 * 16)), 0, 0, 360, cv::Scalar(50, 45, 40),
                  cv::FILLED, cv::LINE_AA, 4);
    }
    const int first = eye == 0 ? 36 : 42;
    // Corner, two upper-lid points, corner, two lower-lid points (iBUG order).
    const double at[2] = {-half / 3, half / 3}, lid = closed ? 0 : opening / 2;
    d.shape.row(first) << cx - half, cy;
    d.shape.row(first + 3) << cx + half, cy;
    for (int k = 0; k < 2; ++k) {
      const double x = at[k], y = lid * std::sqrt(1 - (x / half) * (x / half));
      d.shape.row(first + 1 + k) << cx + x, cy - y;
      d.shape.row(first + 5 - k) << cx + x, cy + y;
    }
  }
  d.image += noise;
  cv::GaussianBlur(d.image, d.image, cv::Size(0, 0), 0.8);
  return d;
}

// The mean height of a shape's four lid gaps.
double eye_opening(const Shape& s) {
  return ((s.row(37) - s.row(41)).norm() + (s.row(38) - s.row(40)).norm() + (s.row(43) - s.row(47)).norm() +
          (s.row(44) - s.row(46)).norm()) /
         4;
}

// The same eyes with every lid point moved to an opening of `opening`.
Shape with_opening(const Shape& s, double opening) {
  Shape out = s;
  for (int first : {36, 42}) {
    const double cy = s(first, 1), half = (s(first + 3, 0) - s(first, 0)) / 2, cx = s(first, 0) + half;
    for (int k = 0; k < 2; ++k) {
      const double x = s(first + 1 + k, 0) - cx, y = opening / 2 * std::sqrt(1 - (x / half) * (x / half));
      out(first + 1 + k, 1) = cy - y;
      out(first + 5 - k, 1) = cy + y;
    }
  }
  return out;
}

const LandmarkScheme& ibug() { return scheme_by_name("ibug68"); }

const EyelidModel& learnt_model() {
  static const EyelidModel model = [] {
    TempDir dir;
    std::vector<TrainingImage> images;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> opening(1, 11), shift(-8, 8);
    for (int i = 0; i < 40; ++i) {
      const DrawnEyes d = draw_eyes(opening(rng), {shift(rng), shift(rng)}, 100 + i);
      const std::string path = dir.file("eyes_" + std::to_string(i) + ".png");
      cv::imwrite(path, d.image);
      images.push_back({path, d.shape});
    }
    EyelidTrainingOptions o;
    o.mirror = true;
    return train_eyelids(ibug(), images, o);
  }();
  return model;
}

}  // namespace

TEST(Eyelids, TheLidsOfEyesTheRegressionNeverSawAreFound) {
  const EyelidModel& model = learnt_model();
  ASSERT_EQ(model.stages.size(), 3u);
  EyelidRefiner refiner(model, ibug());
  ASSERT_TRUE(refiner.enabled());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> opening(1.5, 10), shift(-6, 6);
  double start_error = 0, refined_error = 0;
  const int faces = 20;
  for (int i = 0; i < faces; ++i) {
    const double truth = opening(rng);
    const DrawnEyes d = draw_eyes(truth, {shift(rng), shift(rng)}, 500 + i);
    // Started where a cascade that keeps lids near the mean leaves them.
    Shape fit = with_opening(d.shape, 6);
    ASSERT_TRUE(refiner.refine(ImageView::packed(d.image, PixelLayout::bgr()), fit));
    start_error += std::abs(eye_opening(with_opening(d.shape, 6)) - eye_opening(d.shape));
    refined_error += std::abs(eye_opening(fit) - eye_opening(d.shape));
    // Only the eight lid points move.
    for (int p = 0; p < 68; ++p) {
      const bool lid = (p >= 37 && p <= 38) || (p >= 40 && p <= 41) || (p >= 43 && p <= 44) || (p >= 46 && p <= 47);
      if (!lid) {
        EXPECT_EQ(fit.row(p), d.shape.row(p)) << p;
      }
    }
  }
  start_error /= faces;
  refined_error /= faces;
  EXPECT_GT(start_error, 1.5);
  EXPECT_LT(refined_error, 0.3 * start_error) << "from " << start_error << " px";
  EXPECT_LT(refined_error, 0.8);
}

TEST(Eyelids, ARefinementOfTheTrueLidsStaysOnThem) {
  EyelidRefiner refiner(learnt_model(), ibug());
  const DrawnEyes d = draw_eyes(7, {2, -3}, 900);
  Shape fit = d.shape;
  ASSERT_TRUE(refiner.refine(ImageView::packed(d.image, PixelLayout::bgr()), fit));
  EXPECT_LT((fit - d.shape).rowwise().norm().maxCoeff(), 1.0);
}

TEST(Eyelids, EyesOutsideTheFrameOrTooSmallAreLeftAsTheyAre) {
  EyelidRefiner refiner(learnt_model(), ibug());
  const DrawnEyes d = draw_eyes(6, {0, 0}, 901);
  const ImageView view = ImageView::packed(d.image, PixelLayout::bgr());
  Shape away = d.shape;
  away.col(0).array() += 1000;
  const Shape before = away;
  EXPECT_FALSE(refiner.refine(view, away));
  EXPECT_EQ(away, before);
  // Eyes two pixels apart cannot be sampled.
  Shape tiny = d.shape * 0.02;
  const Shape tiny_before = tiny;
  EXPECT_FALSE(refiner.refine(view, tiny));
  EXPECT_EQ(tiny, tiny_before);
  Shape none(0, 2);
  EXPECT_FALSE(refiner.refine(view, none));
  // Nor points at absurd or undefined places.
  for (double far : {1e12, -1e12, std::nan("")}) {
    Shape odd = d.shape;
    odd(40, 0) = far;
    const Shape odd_before = odd;
    EXPECT_FALSE(refiner.refine(view, odd)) << far;
    EXPECT_TRUE(odd.row(36).isApprox(odd_before.row(36)));
  }
}

TEST(Eyelids, SchemesWithoutSixPointEyesHaveNoEyelidRegressions) {
  EyelidPoints lids;
  EXPECT_TRUE(eyelid_points(ibug(), lids));
  EXPECT_EQ(lids[0].point, 37);
  EXPECT_EQ(lids[0].corner_a, 36);
  EXPECT_EQ(lids[7].point, 47);
  EXPECT_EQ(lids[7].corner_b, 45);
  for (const char* name : {"fgnet68", "imm58"}) {
    EXPECT_FALSE(eyelid_points(scheme_by_name(name), lids)) << name;
    EXPECT_FALSE(EyelidRefiner(learnt_model(), scheme_by_name(name)).enabled()) << name;
    EXPECT_TRUE(train_eyelids(scheme_by_name(name), {}, {}).empty()) << name;
  }
  EXPECT_FALSE(EyelidRefiner(EyelidModel(), ibug()).enabled());
}

TEST(Eyelids, TooFewEyesLearnNoRegressions) {
  TempDir dir;
  const DrawnEyes d = draw_eyes(5, {0, 0}, 902);
  cv::imwrite(dir.file("one.png"), d.image);
  EyelidTrainingOptions o;
  EXPECT_TRUE(train_eyelids(ibug(), {{dir.file("one.png"), d.shape}}, o).empty());
  o.samples = 0;
  EXPECT_THROW(train_eyelids(ibug(), {{dir.file("one.png"), d.shape}}, o), std::invalid_argument);
}

TEST(Eyelids, RegressionsOfTheWrongSizeAreRefused) {
  EyelidModel bad = learnt_model();
  bad.stages[1].weights.conservativeResize(kEyelidPoints, 7);
  EXPECT_THROW(EyelidRefiner(bad, ibug()), std::invalid_argument);
}

namespace {

// Shapes about drawn eyes that vary much in scale (a head nearer or farther,
// a pose) and, `lid_sd` pixels, each eyelid on its own.
Eigen::MatrixXd varied_shapes(double lid_sd) {
  const Shape mean = draw_eyes(6, {0, 0}, 1).shape;
  std::mt19937 rng(5);
  std::normal_distribution<double> unit(0, 1);
  Eigen::MatrixXd samples(300, 136);
  for (int i = 0; i < 300; ++i) {
    Shape s = mean * (1 + 0.2 * unit(rng));
    // Upper lids (37, 38; 43, 44) move up, lower lids (41, 40; 47, 46) down.
    for (const auto& lid : {std::array<int, 2>{37, 38}, {40, 41}, {43, 44}, {46, 47}}) {
      const double move = lid_sd * unit(rng) * (lid[0] == 37 || lid[0] == 43 ? -1 : 1);
      for (int p : lid) s(p, 1) += move;
    }
    samples.row(i) = flat(s).transpose();
  }
  return samples;
}

}  // namespace

TEST(EyelidModes, LidsTheKeptModesDoNotHoldGetModesOfTheirOwn) {
  const Eigen::MatrixXd samples = varied_shapes(0.5);
  const PcaResult p = pca(samples, ModeSelection::count(1));
  ShapeModel shape{p.mean, p.basis, p.variances, p.total_variance};
  ASSERT_EQ(shape.modes(), 1);
  EXPECT_EQ(add_eyelid_modes(ibug(), samples, shape), 4);
  ASSERT_EQ(shape.modes(), 5);
  EXPECT_TRUE((shape.basis.transpose() * shape.basis).isIdentity(1e-9));
  // Each mode's variance is the shapes' along it: a lid of 0.5 px sd moves
  // two points, so about 2 · 0.25.
  for (int k = 1; k < 5; ++k) EXPECT_NEAR(shape.variances(k), 0.5, 0.1) << k;
  // A shape with one eye closed a little is now held (the first mode alone
  // cannot hold it).
  Shape closed = shape_from_flat(p.mean);
  closed(37, 1) += 1, closed(38, 1) += 1, closed(41, 1) -= 1, closed(40, 1) -= 1;
  const Shape held = shape.instance(shape.project(closed));
  EXPECT_LT((held - closed).rowwise().norm().maxCoeff(), 0.05);
  // A scheme without 6-point eyes gets none.
  ShapeModel other{p.mean, p.basis, p.variances, p.total_variance};
  EXPECT_EQ(add_eyelid_modes(scheme_by_name("imm58"), samples, other), 0);
}

TEST(EyelidModes, LidsTheKeptModesHoldGetNone) {
  // The lids vary most: the five modes of most variance are the scale and
  // the four lids.
  const Eigen::MatrixXd samples = varied_shapes(20);
  const PcaResult p = pca(samples, ModeSelection::count(5));
  ShapeModel shape{p.mean, p.basis, p.variances, p.total_variance};
  EXPECT_EQ(add_eyelid_modes(ibug(), samples, shape), 0);
  EXPECT_EQ(shape.modes(), 5);
}

TEST(Eyelids, TheEyesOpeningIsTheLidGapAcrossTheEyesOverTheirSpan) {
  EyelidPoints lids;
  ASSERT_TRUE(eyelid_points(ibug(), lids));
  const DrawnEyes d = draw_eyes(6, {0, 0}, 903);
  const double span = (d.shape.row(36) - d.shape.row(45)).norm();
  EXPECT_NEAR(eyes_opening(d.shape, lids), eye_opening(d.shape) / span, 1e-12);
  // A turned, moved, scaled face has the same opening.
  const double turn = 0.4;
  Eigen::Matrix2d r;
  r << std::cos(turn), -std::sin(turn), std::sin(turn), std::cos(turn);
  const Shape turned = ((2.5 * d.shape * r.transpose()).rowwise() + Eigen::RowVector2d(30, -7)).eval();
  EXPECT_NEAR(eyes_opening(turned, lids), eyes_opening(d.shape, lids), 1e-12);
  // Lids that have crossed give a negative opening; eyes of no span none.
  Shape crossed = d.shape;
  for (const auto& [upper, lower] : {std::pair{37, 41}, {38, 40}, {43, 47}, {44, 46}})
    crossed.row(upper) = d.shape.row(lower), crossed.row(lower) = d.shape.row(upper);
  EXPECT_NEAR(eyes_opening(crossed, lids), -eyes_opening(d.shape, lids), 1e-12);
  EXPECT_EQ(eyes_opening(Shape::Zero(68, 2), lids), 0);
  // One eye's gap, in the shape's units: the two eyes' gaps make up the
  // opening, and lids opened twice as far give twice the gap.
  const int upper[2] = {37, 38}, lower[2] = {41, 40}, left_upper[2] = {43, 44}, left_lower[2] = {47, 46};
  const double right = lid_gap(d.shape, upper, lower, 2, 36, 39);
  EXPECT_NEAR(right, ((d.shape.row(41) - d.shape.row(37)).norm() + (d.shape.row(40) - d.shape.row(38)).norm()) / 2, 1e-12);
  EXPECT_NEAR(lid_gap(with_opening(d.shape, 12), upper, lower, 2, 36, 39),
              2 * lid_gap(with_opening(d.shape, 6), upper, lower, 2, 36, 39), 1e-9);
  EXPECT_EQ(lid_gap(d.shape, upper, lower, 0, 36, 39), 0);
  EXPECT_EQ(lid_gap(d.shape, upper, lower, 2, 36, 36), 0);
  EXPECT_NEAR((lid_gap(d.shape, left_upper, left_lower, 2, 42, 45) + right) / 2 / span, eyes_opening(d.shape, lids),
              1e-12);
}

TEST(Eyelids, RareOpeningsWeighMoreUpToTheLargestWeight) {
  EyelidPoints lids;
  ASSERT_TRUE(eyelid_points(ibug(), lids));
  std::vector<TrainingImage> images;
  for (int i = 0; i < 30; ++i) images.push_back({"open.png", draw_eyes(8, {0, 0}, 1).shape});
  for (int i = 0; i < 2; ++i) images.push_back({"closed.png", draw_eyes(1, {0, 0}, 1).shape});
  for (int i = 0; i < 10; ++i) images.push_back({"half.png", draw_eyes(4, {0, 0}, 1).shape});
  std::vector<double> w = eye_opening_weights(images, lids, 10);
  ASSERT_EQ(w.size(), images.size());
  EXPECT_DOUBLE_EQ(w[0], 1);
  EXPECT_DOUBLE_EQ(w[30], 10);  // 30 / 2, held to 10
  EXPECT_DOUBLE_EQ(w[32], 3);   // 30 / 10
  w = eye_opening_weights(images, lids, 1);
  for (double x : w) EXPECT_EQ(x, 1);
  EXPECT_TRUE(eye_opening_weights({}, lids, 10).empty());
  EyelidTrainingOptions o;
  o.max_opening_weight = 0.5;
  EXPECT_THROW(train_eyelids(ibug(), images, o), std::invalid_argument);
}

// Open eyes outnumber closed ones twenty to one, as in any set of photos:
// weighted by how rare their opening is, the closed ones still teach the
// regressions to find a closed eye's lids.
TEST(Eyelids, AFewClosedEyesAmongManyOpenOnesStillTeachAClosedEye) {
  TempDir dir;
  std::vector<TrainingImage> images;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> open(5, 11), shift(-8, 8);
  for (int i = 0; i < 42; ++i) {
    const DrawnEyes d = draw_eyes(open(rng), {shift(rng), shift(rng)}, 300 + i, i % 21 == 0);
    const std::string path = dir.file("eyes_" + std::to_string(i) + ".png");
    cv::imwrite(path, d.image);
    images.push_back({path, d.shape});
  }
  double error[2] = {0, 0};
  for (int weighted = 0; weighted < 2; ++weighted) {
    EyelidTrainingOptions o;
    o.mirror = true;
    o.max_opening_weight = weighted ? 10 : 1;
    const EyelidModel model = train_eyelids(ibug(), images, o);
    EyelidRefiner refiner(model, ibug());
    for (int i = 0; i < 10; ++i) {
      const DrawnEyes d = draw_eyes(0, {shift(rng), shift(rng)}, 700 + i, true);
      Shape fit = with_opening(d.shape, 6);  // where a cascade of open eyes leaves them
      ASSERT_TRUE(refiner.refine(ImageView::packed(d.image, PixelLayout::bgr()), fit));
      error[weighted] += std::abs(eye_opening(fit) - eye_opening(d.shape)) / 10;
    }
  }
  // Unweighted 0.91 px off, weighted 0.35 px.
  EXPECT_LT(error[1], 0.6 * error[0]) << "unweighted " << error[0] << " px, weighted " << error[1] << " px";
  EXPECT_LT(error[1], 0.6);
}
