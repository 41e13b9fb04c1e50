#include "aam/similarity.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

namespace aam {

Eigen::Vector4d similarity_params(const Similarity2& t) {
  const Eigen::Matrix2d L = t.linear();
  return {L(0, 0) - 1.0, L(1, 0), t.translation.x(), t.translation.y()};
}

Similarity2 similarity_from_params(const Eigen::Vector4d& p) {
  Similarity2 t;
  const double a = 1.0 + p[0], b = p[1];
  t.scale = std::hypot(a, b);
  if (t.scale > 0) {
    t.rotation << a / t.scale, -b / t.scale, b / t.scale, a / t.scale;
  }
  t.translation = p.tail<2>();
  return t;
}

template <int D>
SimilarityTransform<D> umeyama(const typename SimilarityTransform<D>::Points& x,
                               const typename SimilarityTransform<D>::Points& y,
                               const Eigen::VectorXd& weights, ScaleEstimate scale) {
  using Vector = typename SimilarityTransform<D>::Vector;
  using Matrix = typename SimilarityTransform<D>::Matrix;
  const Eigen::Index n = x.rows();
  if (y.rows() != n) throw DegenerateAlignment("alignment needs the same number of source and target points");
  if (weights.size() != 0 && weights.size() != n)
    throw DegenerateAlignment("alignment has " + std::to_string(weights.size()) + " weights for " +
                              std::to_string(n) + " points");
  Eigen::VectorXd w = weights.size() ? weights : Eigen::VectorXd::Ones(n);
  int weighted = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!std::isfinite(w[i]) || w[i] < 0)
      throw DegenerateAlignment("alignment weight " + std::to_string(i) + " is negative or not finite");
    weighted += w[i] > 0;
  }
  const double total = w.sum();
  if (!(total > 0)) throw DegenerateAlignment("alignment weights sum to zero");
  if (weighted < 2) throw DegenerateAlignment("alignment needs at least two points with non-zero weight");
  if (!x.allFinite() || !y.allFinite()) throw DegenerateAlignment("alignment points are not finite");
  w /= total;

  const Vector mu_x = (x.transpose() * w);
  const Vector mu_y = (y.transpose() * w);
  const auto xc = (x.rowwise() - mu_x.transpose());
  const auto yc = (y.rowwise() - mu_y.transpose());
  const double sigma2_x = (xc.rowwise().squaredNorm().transpose() * w).value();
  const double extent = 1.0 + mu_x.squaredNorm();
  if (!(sigma2_x > 1e-20 * extent))
    throw DegenerateAlignment("alignment source points all coincide");

  // Z = Σ w_i (y_i − μ_y)(x_i − μ_x)ᵀ
  const Matrix Z = yc.transpose() * w.asDiagonal() * xc;
  Eigen::JacobiSVD<Matrix> svd(Z, Eigen::ComputeFullU | Eigen::ComputeFullV);
  // sign(det Z), taken from the orthogonal factors so that a rank-deficient Z
  // (det Z = 0) still gives a proper rotation.
  Vector s = Vector::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s[D - 1] = -1.0;

  SimilarityTransform<D> t;
  t.rotation = svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
  if (scale == ScaleEstimate::Symmetric)
    t.scale = std::sqrt((yc.rowwise().squaredNorm().transpose() * w).value() / sigma2_x);
  else
    t.scale = svd.singularValues().dot(s) / sigma2_x;
  t.translation = mu_y - t.scale * t.rotation * mu_x;
  return t;
}

template SimilarityTransform<2> umeyama<2>(const SimilarityTransform<2>::Points&,
                                           const SimilarityTransform<2>::Points&, const Eigen::VectorXd&, ScaleEstimate);
template SimilarityTransform<3> umeyama<3>(const SimilarityTransform<3>::Points&,
                                           const SimilarityTransform<3>::Points&, const Eigen::VectorXd&, ScaleEstimate);

}  // namespace aam
