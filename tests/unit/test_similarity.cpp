// The weighted Umeyama solver (docs/method.md, section 3, "Placement").
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "aam/similarity.h"
#include "test_support.h"

using namespace aam;
using testing_support::similarity;

namespace {

template <int D>
typename SimilarityTransform<D>::Points random_points(int n, std::mt19937& gen, double spread = 50) {
  std::normal_distribution<double> g(0, spread);
  typename SimilarityTransform<D>::Points p(n, D);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < D; ++d) p(i, d) = g(gen);
  return p;
}

ColourTransform random_rotation3(std::mt19937& gen, double scale) {
  std::normal_distribution<double> g(0, 1);
  Eigen::Quaterniond q(g(gen), g(gen), g(gen), g(gen));
  q.normalize();
  ColourTransform t;
  t.rotation = q.toRotationMatrix();
  t.scale = scale;
  t.translation << g(gen), g(gen), g(gen);
  return t;
}

}  // namespace

TEST(Umeyama, RecoversAnExactSimilarity) {
  std::mt19937 gen(1);
  const auto x = random_points<2>(20, gen);
  const Similarity2 truth = similarity(1.7, 0.6, 12, -30);
  const Similarity2 t = umeyama<2>(x, truth.apply(x));
  EXPECT_NEAR(t.scale, 1.7, 1e-12);
  EXPECT_LT((t.rotation - truth.rotation).norm(), 1e-12);
  EXPECT_LT((t.translation - truth.translation).norm(), 1e-9);
}

TEST(Umeyama, IsUnbiasedUnderNoise) {
  std::mt19937 gen(2);
  std::normal_distribution<double> noise(0, 0.5);
  const Similarity2 truth = similarity(0.8, -1.2, 100, 40);
  double scale_error = 0, angle_error = 0;
  const int trials = 200;
  for (int k = 0; k < trials; ++k) {
    const auto x = random_points<2>(68, gen);
    auto y = truth.apply(x);
    for (int i = 0; i < y.rows(); ++i) y(i, 0) += noise(gen), y(i, 1) += noise(gen);
    const Similarity2 t = umeyama<2>(x, y);
    scale_error += t.scale - truth.scale;
    angle_error += std::atan2(t.rotation(1, 0), t.rotation(0, 0)) - (-1.2);
    EXPECT_NEAR(t.scale, 0.8, 0.01);
  }
  EXPECT_NEAR(scale_error / trials, 0, 1e-3);
  EXPECT_NEAR(angle_error / trials, 0, 1e-3);
}

TEST(Umeyama, MinimisesTheWeightedError) {
  std::mt19937 gen(3);
  std::normal_distribution<double> noise(0, 2);
  std::uniform_real_distribution<double> uw(0, 1);
  const auto x = random_points<2>(30, gen);
  auto y = similarity(1.1, 0.3, 5, 5).apply(x);
  for (int i = 0; i < y.rows(); ++i) y(i, 0) += noise(gen), y(i, 1) += noise(gen);
  Eigen::VectorXd w(30);
  for (int i = 0; i < 30; ++i) w[i] = uw(gen);
  const Similarity2 t = umeyama<2>(x, y, w);
  auto cost = [&](const Similarity2& s) {
    return (w.array() * (s.apply(x) - y).rowwise().squaredNorm().array()).sum();
  };
  const double best = cost(t);
  std::normal_distribution<double> step(0, 1e-3);
  for (int k = 0; k < 500; ++k) {
    Eigen::Vector4d p = similarity_params(t);
    for (int j = 0; j < 4; ++j) p[j] += step(gen) * (j < 2 ? 1 : 100);
    EXPECT_GE(cost(similarity_from_params(p)), best - 1e-9);
  }
}

TEST(Umeyama, WeightsSelectThePointsThatCount) {
  std::mt19937 gen(4);
  const auto x = random_points<2>(10, gen);
  auto y = similarity(2, 0.1, 1, 2).apply(x);
  y.bottomRows(5) = random_points<2>(5, gen);  // outliers with zero weight
  Eigen::VectorXd w = Eigen::VectorXd::Zero(10);
  w.head(5).setConstant(3.0);  // not normalised: the solver does that
  const Similarity2 t = umeyama<2>(x, y, w);
  EXPECT_NEAR(t.scale, 2, 1e-12);
  EXPECT_LT((t.apply(x).topRows(5) - y.topRows(5)).norm(), 1e-9);
}

TEST(Umeyama, NeverReturnsAReflection) {
  std::mt19937 gen(5);
  auto x = random_points<2>(12, gen);
  auto y = x;
  y.col(0) = -y.col(0);  // a mirror image: det Z < 0
  const Similarity2 t = umeyama<2>(x, y);
  EXPECT_NEAR(t.rotation.determinant(), 1.0, 1e-12);
  EXPECT_GE(t.scale, 0.0);
  EXPECT_TRUE(t.translation.allFinite());

  auto c = random_points<3>(40, gen);
  auto d = c;
  d.col(2) = -d.col(2);
  const ColourTransform ct = umeyama<3>(c, d);
  EXPECT_NEAR(ct.rotation.determinant(), 1.0, 1e-12);
}

TEST(Umeyama, RecoversAColourTransformIn3D) {
  std::mt19937 gen(6);
  const auto x = random_points<3>(500, gen, 0.2);
  const ColourTransform truth = random_rotation3(gen, 0.9);
  const ColourTransform t = umeyama<3>(x, truth.apply(x));
  EXPECT_NEAR(t.scale, 0.9, 1e-12);
  EXPECT_LT((t.rotation - truth.rotation).norm(), 1e-10);
  EXPECT_LT((t.translation - truth.translation).norm(), 1e-10);
}

TEST(Umeyama, DegenerateInputIsRefusedClearly) {
  std::mt19937 gen(7);
  const auto x = random_points<2>(5, gen);
  const auto y = random_points<2>(5, gen);
  auto expect_refusal = [&](const Similarity2::Points& a, const Similarity2::Points& b, const Eigen::VectorXd& w,
                            const std::string& words) {
    try {
      umeyama<2>(a, b, w);
      ADD_FAILURE() << "accepted degenerate input: " << words;
    } catch (const DegenerateAlignment& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  expect_refusal(x, y, Eigen::VectorXd::Zero(5), "sum to zero");
  Eigen::VectorXd one = Eigen::VectorXd::Zero(5);
  one[2] = 1;
  expect_refusal(x, y, one, "at least two points");
  Eigen::VectorXd negative = Eigen::VectorXd::Ones(5);
  negative[1] = -1;
  expect_refusal(x, y, negative, "negative");
  Eigen::VectorXd nan = Eigen::VectorXd::Ones(5);
  nan[0] = std::nan("");
  expect_refusal(x, y, nan, "not finite");
  Similarity2::Points same(5, 2);
  same.rowwise() = Eigen::RowVector2d(3, 4);
  expect_refusal(same, y, Eigen::VectorXd(), "coincide");
  expect_refusal(x, y.topRows(4), Eigen::VectorXd(), "same number");
  expect_refusal(x, y, Eigen::VectorXd::Ones(3), "weights for");
  Similarity2::Points bad = x;
  bad(0, 0) = std::numeric_limits<double>::infinity();
  expect_refusal(bad, y, Eigen::VectorXd(), "not finite");
}

TEST(Umeyama, CollapsedTargetGivesZeroScaleNotNaN) {
  std::mt19937 gen(8);
  const auto x = random_points<2>(6, gen);
  Similarity2::Points y(6, 2);
  y.rowwise() = Eigen::RowVector2d(7, 8);
  const Similarity2 t = umeyama<2>(x, y);
  EXPECT_TRUE(t.rotation.allFinite());
  EXPECT_NEAR(t.scale, 0.0, 1e-12);
  EXPECT_LT((t.apply(x).rowwise() - Eigen::RowVector2d(7, 8)).norm(), 1e-9);
}

TEST(Similarity, ComposeInverseAndParameters) {
  const Similarity2 a = similarity(1.5, 0.4, 3, -2), b = similarity(0.7, -1.0, -10, 4);
  const Eigen::Vector2d p(5, 7);
  EXPECT_LT((a.compose(b).apply(p) - a.apply(b.apply(p))).norm(), 1e-12);
  EXPECT_LT((a.inverse().apply(a.apply(p)) - p).norm(), 1e-12);
  const Similarity2 r = similarity_from_params(similarity_params(a));
  EXPECT_NEAR(r.scale, a.scale, 1e-12);
  EXPECT_LT((r.rotation - a.rotation).norm(), 1e-12);
  EXPECT_LT((similarity_params(Similarity2())).norm(), 1e-15);
}
