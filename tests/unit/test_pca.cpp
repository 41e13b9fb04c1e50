// Principal component analysis.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <random>

#include "aam/pca.h"

using namespace aam;

namespace {

// n samples in d dimensions around `mean`, varying along 3 known orthonormal
// directions with standard deviations 3, 2, 1.
Eigen::MatrixXd low_rank_samples(int n, int d, Eigen::MatrixXd& directions, Eigen::VectorXd& mean, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> g(0, 1);
  Eigen::MatrixXd a(d, 3);
  for (int i = 0; i < a.size(); ++i) a.data()[i] = g(gen);
  directions = Eigen::HouseholderQR<Eigen::MatrixXd>(a).householderQ() * Eigen::MatrixXd::Identity(d, 3);
  mean = Eigen::VectorXd::LinSpaced(d, -1, 1);
  Eigen::MatrixXd x(n, d);
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d z(3 * g(gen), 2 * g(gen), 1 * g(gen));
    x.row(k) = (mean + directions * z).transpose();
  }
  return x;
}

double subspace_distance(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  // ‖(I − A Aᵀ) B‖ for orthonormal A and B.
  return (b - a * (a.transpose() * b)).norm();
}

}  // namespace

TEST(Pca, RecoversAKnownSubspaceWithFewSamples) {
  Eigen::MatrixXd dirs;
  Eigen::VectorXd mean;
  const Eigen::MatrixXd x = low_rank_samples(40, 300, dirs, mean, 1);  // Gram-matrix path
  const PcaResult r = pca(x, ModeSelection::count(3));
  ASSERT_EQ(r.basis.cols(), 3);
  EXPECT_LT(subspace_distance(r.basis, dirs), 1e-9);
  EXPECT_LT((r.basis.transpose() * r.basis - Eigen::Matrix3d::Identity()).norm(), 1e-10);
  EXPECT_NEAR(r.explained_fraction(), 1.0, 1e-9);
  EXPECT_LT((r.mean - x.colwise().mean().transpose()).norm(), 1e-12);
  // Variances are those of the samples along each direction.
  const Eigen::MatrixXd centred = x.rowwise() - r.mean.transpose();
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(r.variances[k], (centred * r.basis.col(k)).squaredNorm() / 39.0, 1e-9);
  EXPECT_GT(r.variances[0], r.variances[1]);
  EXPECT_GT(r.variances[1], r.variances[2]);
}

TEST(Pca, GramAndCovariancePathsAgree) {
  std::mt19937 gen(2);
  std::normal_distribution<double> g(0, 1);
  const int d = 12;
  Eigen::MatrixXd few(8, d), many(30, d);
  for (int i = 0; i < few.size(); ++i) few.data()[i] = g(gen);
  many.setZero();
  many.topRows(8) = few;
  // Same variance structure as `few`, padded with the mean to reach n > d.
  const Eigen::RowVectorXd m = few.colwise().mean();
  for (int k = 8; k < 30; ++k) many.row(k) = m;
  const PcaResult a = pca(few, ModeSelection::count(5));
  const PcaResult b = pca(many, ModeSelection::count(5));
  EXPECT_LT(subspace_distance(a.basis, b.basis), 1e-8);
  EXPECT_LT((a.variances * 7.0 / 29.0 - b.variances).norm(), 1e-9);
}

TEST(Pca, SelectsModesByCountOrVarianceFraction) {
  Eigen::MatrixXd dirs;
  Eigen::VectorXd mean;
  const Eigen::MatrixXd x = low_rank_samples(500, 20, dirs, mean, 3);
  const PcaResult all = pca(x, ModeSelection::fraction(1.0));
  EXPECT_EQ(all.basis.cols(), 3) << "directions without variance are not modes";
  const double total = all.total_variance;
  const PcaResult two = pca(x, ModeSelection::count(2));
  EXPECT_EQ(two.basis.cols(), 2);
  // Variances 9 : 4 : 1 — 64% of the variance needs one mode, 65% two.
  const double first = all.variances[0] / total;
  EXPECT_EQ(pca(x, ModeSelection::fraction(first - 0.01)).basis.cols(), 1);
  EXPECT_EQ(pca(x, ModeSelection::fraction(first + 0.01)).basis.cols(), 2);
  EXPECT_EQ(pca(x, ModeSelection{1, 0.99}).basis.cols(), 1) << "the count caps the fraction";
}

TEST(Pca, RefusesASingleSample) {
  EXPECT_THROW(pca(Eigen::MatrixXd::Ones(1, 4), ModeSelection::count(1)), std::invalid_argument);
}
