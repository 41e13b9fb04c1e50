// Linear expression transfer (docs/method.md, section 2, "Linear transfer"):
// the closed form against the cost it minimises, its limits, and the refusal
// of models in other frames.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <limits>
#include <random>

#include "aam/model_builder.h"
#include "aam/transfer.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

// Two small models of different synthetic "people" in one frame, and a third
// in a frame of its own. Small texture frames keep the dense checks cheap.
struct SmallModels {
  std::shared_ptr<const Model> source, target, stranger;
  SmallModels() {
    TempDir dir;
    TrainingOptions o;
    o.texture_width = 20;
    o.shape_modes = ModeSelection::count(8);
    o.texture_modes = ModeSelection::count(10);
    o.combined_modes = ModeSelection::fraction(1.0);
    auto s = std::make_shared<Model>(
        build_model(scheme_by_name("ibug68"), testing_support::write_synthetic_dataset(dir.path() / "s", 24, 1), o));
    o.reference = s->reference_frame;
    o.shape_modes = ModeSelection::count(6);
    o.texture_modes = ModeSelection::count(7);
    auto t = std::make_shared<Model>(
        build_model(scheme_by_name("ibug68"), testing_support::write_synthetic_dataset(dir.path() / "t", 24, 2), o));
    o.reference.reset();
    auto x = std::make_shared<Model>(
        build_model(scheme_by_name("ibug68"), testing_support::write_synthetic_dataset(dir.path() / "x", 24, 3), o));
    source = s, target = t, stranger = x;
  }
};

const SmallModels& models() {
  static const SmallModels m;
  return m;
}

Eigen::VectorXd random_params(const Model& m, std::mt19937& gen) {
  std::normal_distribution<double> z(0, 1);
  Eigen::VectorXd p(m.appearance_modes());
  for (int k = 0; k < p.size(); ++k) p[k] = std::sqrt(m.combined.variances[k]) * z(gen);
  return p;
}

Eigen::VectorXd transferred(const TransferMatrix& t, const Eigen::VectorXd& rho) {
  Eigen::VectorXf y;
  t.transfer(rho, y);
  return y.cast<double>();
}

}  // namespace

TEST(Transfer, ClosedFormMinimisesTheCost) {
  const auto& m = models();
  const Eigen::MatrixXd Ys = m.source->appearance_basis(), Yt = m.target->appearance_basis();
  const Eigen::Index n = Ys.rows();
  const Eigen::MatrixXd Qt = Yt * Yt.transpose();  // dense: fine at this size
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  std::mt19937 gen(4);
  for (double alpha : {0.25, 0.6, 0.9}) {
    const double phi = 1.0 / alpha - 1.0;
    TransferMatrix t(m.source, m.target, alpha);
    // C(y) = ‖y − ŷ_s‖² + φ ‖(I − Q_t) y‖², minimised where (I + φ(I − Q_t)) y = ŷ_s.
    const Eigen::LDLT<Eigen::MatrixXd> normal(I + phi * (I - Qt));
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::VectorXd rho = random_params(*m.source, gen);
      const Eigen::VectorXd y_hat = Ys * rho;
      const Eigen::VectorXd y_star = transferred(t, rho);
      const Eigen::VectorXd y_dense = normal.solve(y_hat);
      EXPECT_LT((y_star - y_dense).norm(), 1e-4 * y_hat.norm()) << "alpha " << alpha;
      auto cost = [&](const Eigen::VectorXd& y) {
        return (y - y_hat).squaredNorm() + phi * ((I - Qt) * y).squaredNorm();
      };
      const double best = cost(y_star);
      std::normal_distribution<double> z(0, 1);
      for (int k = 0; k < 20; ++k) {
        Eigen::VectorXd d(n);
        for (Eigen::Index i = 0; i < n; ++i) d[i] = z(gen);
        d *= 1e-3 * y_hat.norm() / d.norm();
        EXPECT_GT(cost(y_star + d), best * (1 - 1e-7));
      }
    }
  }
}

TEST(Transfer, AlphaOneIsDirectTransferAndZeroIsProjection) {
  const auto& m = models();
  const Eigen::MatrixXd Ys = m.source->appearance_basis(), Yt = m.target->appearance_basis();
  std::mt19937 gen(5);
  const Eigen::VectorXd rho = random_params(*m.source, gen);
  const Eigen::VectorXd y_hat = Ys * rho;
  TransferMatrix t(m.source, m.target, 1.0);
  EXPECT_LT((transferred(t, rho) - y_hat).norm(), 1e-5 * y_hat.norm());
  t.set_alpha(0.0);
  const Eigen::VectorXd projection = Yt * (Yt.transpose() * y_hat);
  EXPECT_LT((transferred(t, rho) - projection).norm(), 1e-4 * y_hat.norm());
}

TEST(Transfer, ToItselfReproducesTheSourceForEveryAlpha) {
  const auto& m = models();
  std::mt19937 gen(6);
  const Eigen::VectorXd rho = random_params(*m.source, gen);
  const Eigen::VectorXd y_hat = m.source->appearance_basis() * rho;
  for (double alpha : {0.0, 0.3, 0.6, 1.0}) {
    TransferMatrix t(m.source, m.source, alpha);
    EXPECT_LT((transferred(t, rho) - y_hat).norm(), 1e-4 * y_hat.norm()) << "alpha " << alpha;
  }
}

TEST(Transfer, OutOfTargetEnergyScalesWithAlphaSquared) {
  const auto& m = models();
  const Eigen::MatrixXd Yt = m.target->appearance_basis();
  auto outside = [&](const Eigen::VectorXd& y) { return (y - Yt * (Yt.transpose() * y)).squaredNorm(); };
  std::mt19937 gen(7);
  const Eigen::VectorXd rho = random_params(*m.source, gen);
  const double source_outside = outside(m.source->appearance_basis() * rho);
  ASSERT_GT(source_outside, 0);
  for (double alpha : {0.0, 0.2, 0.6, 1.0}) {
    TransferMatrix t(m.source, m.target, alpha);
    EXPECT_NEAR(outside(transferred(t, rho)), alpha * alpha * source_outside, 1e-4 * source_outside + 1e-9)
        << "alpha " << alpha;
  }
}

TEST(Transfer, ChangingAlphaEqualsBuildingAfresh) {
  const auto& m = models();
  TransferMatrix a(m.source, m.target, 0.2);
  a.set_alpha(0.7);
  const TransferMatrix b(m.source, m.target, 0.7);
  EXPECT_LT((a.matrix() - b.matrix()).norm(), 1e-5 * b.matrix().norm());
  EXPECT_THROW(a.set_alpha(1.5), std::invalid_argument);
  EXPECT_THROW(a.set_alpha(-0.1), std::invalid_argument);
  EXPECT_DOUBLE_EQ(a.alpha(), 0.7) << "a refused alpha leaves the old one";
}

TEST(Transfer, SynthesisIsTheTargetMeanPlusTheTransferredVector) {
  const auto& m = models();
  std::mt19937 gen(8);
  const Eigen::VectorXd rho = random_params(*m.source, gen);
  TransferMatrix t(m.source, m.target, 0.6);
  Shape shape;
  Eigen::VectorXf texture;
  t.synthesise(rho, shape, texture);
  const Eigen::VectorXd y = m.target->appearance_mean() + transferred(t, rho);
  const int n2 = 2 * m.target->point_count();
  EXPECT_LT((flat(shape) - y.head(n2) / m.target->reference_frame.shape_weight).norm(), 1e-4);
  // The texture from the 16-bit texture rows: within their bound of the
  // exact product, and that bound far below an 8-bit level.
  const double bound = t.texture_error_bound(rho);
  EXPECT_LT(bound, 0.05 / 255);
  EXPECT_LE((texture.cast<double>() - y.tail(y.size() - n2)).cwiseAbs().maxCoeff(), bound + 1e-5);
  // Zero source parameters (the source's mean expression) give the target's mean face.
  t.synthesise(Eigen::VectorXd::Zero(m.source->appearance_modes()), shape, texture);
  EXPECT_LT((flat(shape) - m.target->shape.mean).norm(), 1e-5);
  EXPECT_THROW(t.synthesise(Eigen::VectorXd::Zero(3), shape, texture), std::invalid_argument);
}

// The shape weight w cannot change a transfer between models that keep every
// appearance mode, as the shipped ones do (--appearance-variance 1.0): Y_t
// then spans blockdiag(Φ_s, Φ_t) whatever rotation Φ_c the combined PCA of
// [w·p_s; p_t] gives, so Q_t treats shape and texture apart, and the w that
// scales the shape part of y* is divided out again (issue 14: w takes no
// mouth amplitude; docs/results.md, "Expression fidelity").
TEST(Transfer, TheShapeWeightCancelsWhenEveryAppearanceModeIsKept) {
  const auto& m = models();
  for (const Model* model : {m.source.get(), m.target.get()})
    ASSERT_EQ(model->appearance_modes(), model->shape.modes() + model->texture.modes());
  // The models as training with w four times as large would make them: the
  // combined PCA of [4w·p_s; p_t] (its covariance, D Φ_c Λ Φ_cᵀ D, known
  // exactly when every mode is kept).
  const auto reweighted = [](const Model& model, double factor) {
    auto copy = std::make_shared<Model>(model);
    Eigen::VectorXd d = Eigen::VectorXd::Ones(model.appearance_modes());
    d.head(model.shape.modes()).setConstant(factor);
    const Eigen::MatrixXd scaled = d.asDiagonal() * model.combined.basis;
    const Eigen::MatrixXd covariance = scaled * model.combined.variances.asDiagonal() * scaled.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(covariance);
    copy->combined.basis = eig.eigenvectors().rowwise().reverse();
    copy->combined.variances = eig.eigenvalues().reverse();
    copy->reference_frame.shape_weight *= factor;
    return copy;
  };
  const std::shared_ptr<const Model> source4 = reweighted(*m.source, 4), target4 = reweighted(*m.target, 4);
  ASSERT_GT((source4->combined.basis.cwiseAbs() - m.source->combined.basis.cwiseAbs()).norm(), 0.1)
      << "w moves the combined modes";
  std::mt19937 gen(11);
  std::normal_distribution<double> z(0, 1);
  Eigen::VectorXd ps(m.source->shape.modes()), pt(m.source->texture.modes());
  for (int k = 0; k < ps.size(); ++k) ps[k] = std::sqrt(m.source->shape.variances[k]) * z(gen);
  for (int k = 0; k < pt.size(); ++k) pt[k] = std::sqrt(m.source->texture.variances[k]) * z(gen);
  for (double alpha : {0.0, 0.6, 1.0}) {
    const TransferMatrix t(m.source, m.target, alpha), t4(source4, target4, alpha);
    Shape shape, shape4;
    Eigen::VectorXf texture, texture4;
    t.synthesise(m.source->appearance_params(ps, pt), shape, texture);
    t4.synthesise(source4->appearance_params(ps, pt), shape4, texture4);
    EXPECT_LT((flat(shape4) - flat(shape)).norm(), 1e-5 * flat(shape).norm()) << "alpha " << alpha;
    EXPECT_LT((texture4 - texture).cwiseAbs().maxCoeff(), 1e-4) << "alpha " << alpha;
  }
}

TEST(Transfer, ModelsOfAnotherFrameOrSchemeAreRefused) {
  const auto& m = models();
  try {
    TransferMatrix t(m.source, m.stranger, 0.6);
    FAIL() << "models of different frames were accepted";
  } catch (const IncompatibleModels& e) {
    EXPECT_NE(std::string(e.what()).find("different reference frames"), std::string::npos) << e.what();
  }
  auto other_scheme = std::make_shared<Model>(*m.target);
  other_scheme->reference_frame.scheme_name = "fgnet68";
  try {
    TransferMatrix t(m.source, other_scheme, 0.6);
    FAIL();
  } catch (const IncompatibleModels& e) {
    EXPECT_NE(std::string(e.what()).find("different landmark schemes"), std::string::npos) << e.what();
  }
  EXPECT_THROW(TransferMatrix(m.source, m.target, 2.0), std::invalid_argument);
}

TEST(QuantisedMatrix, ProductsAreWithinTheirBoundOfTheExactOnes) {
  std::mt19937 gen(12);
  std::normal_distribution<float> z(0, 1);
  Eigen::MatrixXf m(1001, 7);
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) m(i, j) = z(gen) * static_cast<float>(j + 1) * 0.01f;
  m.col(5).setZero();  // a zero column stays zero
  const QuantisedMatrix q(m);
  ASSERT_EQ(q.rows(), m.rows());
  ASSERT_EQ(q.cols(), m.cols());
  for (Eigen::Index j = 0; j < m.cols(); ++j) {
    const float step = m.col(j).cwiseAbs().maxCoeff() / 32767.0f;
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      // Half a step, and the float round-off of dividing and multiplying by it.
      ASSERT_LE(std::abs(q.at(i, j) - m(i, j)), 0.5f * step + 4 * std::numeric_limits<float>::epsilon() * std::abs(m(i, j)))
          << i << ", " << j;
  }
  EXPECT_EQ(q.at(3, 5), 0.0f);

  Eigen::VectorXf x(m.cols());
  for (Eigen::Index j = 0; j < x.size(); ++j) x[j] = z(gen);
  Eigen::VectorXf y = Eigen::VectorXf::Constant(m.rows(), 0.25f);
  q.multiply_add(x.data(), y.data());
  const Eigen::VectorXf exact = Eigen::VectorXf::Constant(m.rows(), 0.25f) + m * x;
  const double bound = q.product_error_bound(x.data());
  EXPECT_GT(bound, 0);
  EXPECT_LE((y - exact).cwiseAbs().maxCoeff(), bound + 1e-5);
  EXPECT_GT((y - exact).cwiseAbs().maxCoeff(), 0) << "stored as integers: not exact";

  Eigen::VectorXf v(m.rows()), w(m.cols());
  for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = z(gen);
  q.transpose_multiply(v.data(), w.data());
  const Eigen::VectorXf exact_t = m.transpose() * v;
  for (Eigen::Index j = 0; j < m.cols(); ++j) {
    const float step = m.col(j).cwiseAbs().maxCoeff() / 32767.0f;
    EXPECT_LE(std::abs(w[j] - exact_t[j]), 0.5 * step * v.cwiseAbs().sum() + 1e-4) << "column " << j;
  }
  EXPECT_EQ(w[5], 0.0f);

  m(7, 2) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(QuantisedMatrix{m}, std::invalid_argument);
}
