// A large dense matrix held as 16-bit integers with one scale per column, for
// the two products the swapper makes with a texture basis every frame: the
// tracked face's texture projected onto the source model (tracker.cpp) and
// the target's texture synthesised by the transfer (transfer.cpp). Those
// matrices are 3m × k, 15,573 × 50 to 74 for the shipped models, 3 to 5 MB as
// floats: beside a frame's other work they do not stay in the cache, and each
// product reads its matrix from memory. At half the bytes it takes about
// half the time (docs/results.md, "Formats").
//
// Each entry is stored as a multiple of its column's step, the column's
// largest magnitude / 32767: an error of at most half a step, 1/65534 of the
// column's largest entry. For a texture in [0, 1] that is far below an 8-bit
// level (the error bound of a product is available: product_error_bound).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace aam {

class QuantisedMatrix {
 public:
  QuantisedMatrix() = default;
  // Throws std::invalid_argument if `m` holds a value that is not finite.
  explicit QuantisedMatrix(const Eigen::Ref<const Eigen::MatrixXf>& m);

  Eigen::Index rows() const { return rows_; }
  Eigen::Index cols() const { return cols_; }
  bool empty() const { return values_.empty(); }

  // y += Q x: x has cols() values, y rows().
  void multiply_add(const float* x, float* y) const;
  // y = Qᵀ x: x has rows() values, y gets cols().
  void transpose_multiply(const float* x, float* y) const;

  // The entry as stored.
  float at(Eigen::Index row, Eigen::Index col) const {
    return static_cast<float>(values_[static_cast<size_t>(col * rows_ + row)]) * step_[static_cast<size_t>(col)];
  }
  // The largest difference between multiply_add's y and the exact Q x, from
  // rounding the entries: Σ_j |x_j| step_j / 2 (float round-off aside).
  double product_error_bound(const float* x) const;

 private:
  Eigen::Index rows_ = 0, cols_ = 0;
  std::vector<int16_t> values_;  // column-major
  std::vector<float> step_;      // per column
};

}  // namespace aam
