// A shape is a set of 2-D landmarks, one row per point (x, y). Rows are stored
// contiguously (x0, y0, x1, y1, ...), so a shape maps onto the flat vector the
// paper calls the shape part of an appearance vector.
#pragma once

#include <Eigen/Core>

namespace aam {

using Shape = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

inline Eigen::Map<Eigen::VectorXd> flat(Shape& s) { return {s.data(), s.size()}; }
inline Eigen::Map<const Eigen::VectorXd> flat(const Shape& s) { return {s.data(), s.size()}; }

inline Shape shape_from_flat(const Eigen::Ref<const Eigen::VectorXd>& v) {
  Shape s(v.size() / 2, 2);
  flat(s) = v;
  return s;
}

// Mean point-to-point distance between two shapes of the same size.
double mean_point_distance(const Shape& a, const Shape& b);

}  // namespace aam
