// Similarity transforms and the weighted absolute-orientation solver of
// Umeyama (1991), used for Procrustes alignment, face placement (2-D) and
// colour matching (3-D, on RGB triples).
#pragma once

#include <Eigen/Core>
#include <stdexcept>
#include <string>

namespace aam {

template <int D>
struct SimilarityTransform {
  using Vector = Eigen::Matrix<double, D, 1>;
  using Matrix = Eigen::Matrix<double, D, D>;
  using Points = Eigen::Matrix<double, Eigen::Dynamic, D, Eigen::RowMajor>;

  Matrix rotation = Matrix::Identity();
  double scale = 1.0;
  Vector translation = Vector::Zero();

  Matrix linear() const { return scale * rotation; }
  Vector apply(const Vector& x) const { return linear() * x + translation; }
  Points apply(const Points& x) const {
    Points y;
    apply(x, y);
    return y;
  }
  // The same into `y` (reallocated only when its size changes); `y` must not be `x`.
  void apply(const Points& x, Points& y) const {
    y.noalias() = x * linear().transpose();
    y.rowwise() += translation.transpose();
  }
  SimilarityTransform inverse() const {
    SimilarityTransform inv;
    inv.rotation = rotation.transpose();
    inv.scale = 1.0 / scale;
    inv.translation = -(inv.linear() * translation);
    return inv;
  }
  // (this ∘ other)(x) = this(other(x)).
  SimilarityTransform compose(const SimilarityTransform& other) const {
    SimilarityTransform c;
    c.rotation = rotation * other.rotation;
    c.scale = scale * other.scale;
    c.translation = linear() * other.translation + translation;
    return c;
  }
};

using Similarity2 = SimilarityTransform<2>;
using ColourTransform = SimilarityTransform<3>;

// 2-D similarity in the linear parameterisation (a, b, tx, ty):
// x' = [1+a, -b; b, 1+a] x + t. Zero parameters are the identity.
Eigen::Vector4d similarity_params(const Similarity2& t);
Similarity2 similarity_from_params(const Eigen::Vector4d& p);

class DegenerateAlignment : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// How the scale of a similarity is estimated.
enum class ScaleEstimate {
  // Umeyama's least-squares scale trace(DS) / σ_x² (docs/method.md, section 3,
  // "Placement").
  LeastSquares,
  // Horn's symmetric scale σ_y / σ_x (1987): the same whichever set is
  // mapped onto which. Least squares shrinks the scale when the two sets
  // correspond only loosely (as the pixel colours of two different faces do);
  // the symmetric scale keeps the spread of the target set.
  Symmetric,
};

// The similarity T minimising Σ w_i ‖T(x_i) − y_i‖² (docs/method.md, section
// 3, "Placement").
// Weights are ≥ 0 and normalised internally; an empty weight vector means
// uniform weights. Throws DegenerateAlignment for a negative or non-finite
// weight, a zero total weight, fewer than two points with weight, or source
// points that all coincide; it never returns NaN.
template <int D>
SimilarityTransform<D> umeyama(const typename SimilarityTransform<D>::Points& x,
                               const typename SimilarityTransform<D>::Points& y,
                               const Eigen::VectorXd& weights = Eigen::VectorXd(),
                               ScaleEstimate scale = ScaleEstimate::LeastSquares);

extern template SimilarityTransform<2> umeyama<2>(const SimilarityTransform<2>::Points&,
                                                  const SimilarityTransform<2>::Points&,
                                                  const Eigen::VectorXd&, ScaleEstimate);
extern template SimilarityTransform<3> umeyama<3>(const SimilarityTransform<3>::Points&,
                                                  const SimilarityTransform<3>::Points&,
                                                  const Eigen::VectorXd&, ScaleEstimate);

}  // namespace aam
